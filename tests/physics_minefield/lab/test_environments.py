"""Tests of physics_minefield.lab.environments: any Gymnasium world, and the variants of the minefield."""

from __future__ import annotations

import ast
import hashlib
import json
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from helpers.commands import run_main

import physics_minefield  # noqa: F401  (registers the ids)
from falcon_core import ParameterError, TDFalcon
from falcon_core.errors import RewardRangeError
from physics_minefield.lab import agent_for, environments
from physics_minefield.lab.agents import make_env
from physics_minefield.lab.cli import main
from physics_minefield.lab.config import ExperimentConfig
from physics_minefield.lab.env_config import EnvConfig

QUICK = ["--trials", "6", "--evaluation-episodes", "2", "--quiet"]


STEP_COST = '''
import gymnasium as gym
import numpy as np


class Walk(gym.Env):
    """Three cells to walk; every step costs 0.01 of reward, the far end pays 1."""

    def __init__(self, cost: float = 0.01):
        self.cost = cost
        self.observation_space = gym.spaces.Box(0.0, 1.0, (2,), np.float32)
        self.action_space = gym.spaces.Discrete(2)

    def reset(self, seed=None, options=None):
        super().reset(seed=seed)
        self.x, self.t = 0, 0
        return np.array([0.0, 1.0], np.float32), {}

    def step(self, action):
        self.x, self.t = max(0, self.x + (1 if action else -1)), self.t + 1
        done = self.x >= 3
        obs = np.array([self.x / 3, 1.0], np.float32)
        return obs, (1.0 if done else 0.0) - self.cost, done, self.t >= 12, {"is_success": done}
'''


def write(folder: Path, name: str, text: str) -> Path:
    path = folder / name
    path.write_text(textwrap.dedent(text))
    return path


def run_paths(args: list) -> int:
    """The exit code of ``minefield ARGS``, paths among them."""
    return main([str(a) for a in args])


def csv_rows(path: Path) -> list[dict]:
    import csv

    with open(path, newline="") as handle:
        return list(csv.DictReader(handle))


@pytest.mark.slow
def test_a_reward_outside_0_1_is_refused_in_one_line_and_leaves_no_folder(tmp_path, capsys):
    world = write(tmp_path, "walk.py", STEP_COST)
    out = tmp_path / "out"
    assert run_paths(["train", "--env", f"{world}:Walk", *QUICK, "--out", out]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "reward=-0.01" in err and "--reward-range" in err
    assert not out.exists()  # nothing that blocks the rerun
    assert run_paths(["train", "--env", f"{world}:Walk", "--reward-range", "-0.01,0.99", *QUICK, "--out", out]) == 0
    record = json.loads((out / "config.json").read_text())["config"]
    assert record["env"]["reward_range"] == [-0.01, 0.99]
    assert record["resolved_params"]["reward_range"] == [-0.01, 0.99]
    returns = [float(row["return"]) for row in csv_rows(out / "trials.csv")]
    # in the world's own units: every step costs 0.01 (a return of the agent's mapped rewards would be 0 or 1)
    assert all(r < 1.0 and r not in (0.0, 1.0) for r in returns)
    agent = TDFalcon.load(out / "agent-run0.npz")
    assert agent.params.reward_range == (-0.01, 0.99)  # the map travels with the agent


def test_the_agent_maps_a_declared_range_and_refuses_a_reward_outside_it():
    state = np.array([0.2, 0.4])
    agent = TDFalcon(2, n_actions=2, seed=0, reward_range=(-1.0, 0.0), initial_q=0.5)
    assert agent.learn(state, 0, -1.0, state, True) == pytest.approx(0.0)  # the range's low end is Q 0
    assert agent.learn(state, 1, 0.0, state, True) == pytest.approx(1.0)
    with pytest.raises(RewardRangeError, match=r"reward=0.5 .* \[-1, 0\], the declared reward_range"):
        agent.learn(state, 0, 0.5, state, True)
    discounted = TDFalcon(2, n_actions=2, seed=0, reward_range=(0.0, 1.0), reward_mapping="discounted")
    assert discounted.learn(state, 0, 1.0, state, True) == pytest.approx(1.0 - discounted.params.discount)
    with pytest.raises(ParameterError, match="reward_range"):
        TDFalcon(2, n_actions=2, reward_range=(1.0, 1.0))


ROOT = Path(__file__).resolve().parents[3]


AUV = ROOT / "examples" / "variants" / "auv_current.py"


def test_the_shipped_auv_with_an_energy_cost_trains_in_its_own_units(tmp_path):
    out = tmp_path / "auv"
    args = ["train", "--env", f"{AUV}:TidalAUV", "--env-arg", "energy=0.01", "--trials", "4"]
    assert run_paths([*args, "--evaluation-episodes", "1", "--quiet", "--out", out]) == 0
    record = json.loads((out / "config.json").read_text())["config"]
    assert record["resolved_params"]["reward_range"] == [-0.01, 0.99]  # the range the example declares
    assert any(float(row["return"]) < 0.0 for row in csv_rows(out / "trials.csv"))


def test_a_failed_run_s_leftover_configuration_does_not_block_the_fixed_rerun(tmp_path):
    world = write(tmp_path, "walk.py", STEP_COST)
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("mine")  # a folder the user made: kept
    assert run_paths(["train", "--env", f"{world}:Walk", *QUICK, "--out", out]) == 2
    assert (out / "notes.txt").exists() and not (out / "config.json").exists()
    stale = {"config": {"agent": "da", "env": {"kind": "discrete"}}, "source": {"sha256": "other code"}}
    (out / "config.json").write_text(json.dumps(stale))  # left by a run that failed before any result
    assert run_paths(["train", "--env", f"{world}:Walk", "--env-arg", "cost=0", *QUICK, "--out", out]) == 0


@pytest.mark.slow
def test_an_unbounded_observation_is_scaled_by_bounds_measured_once_and_recorded(tmp_path):
    env = EnvConfig(kind="CartPole-v1")
    bounds = np.array(env.obs_bounds)
    assert bounds.shape == (4, 2) and np.all(np.isfinite(bounds)) and np.all(bounds[:, 0] < bounds[:, 1])
    assert bounds[0].tolist() == pytest.approx([-4.8, 4.8])  # a bounded entry keeps the space's bounds
    environments.measured_bounds.cache_clear()
    assert EnvConfig(kind="CartPole-v1").obs_bounds == env.obs_bounds  # seeded: the same in every process
    given = EnvConfig(kind="CartPole-v1", obs_bounds=[-3.0, 3.0])
    assert np.array(given.obs_bounds)[[1, 3]].tolist() == [[-3.0, 3.0], [-3.0, 3.0]]
    with pytest.raises(ParameterError, match="obs_bounds"):
        EnvConfig(kind="CartPole-v1", obs_bounds=[[0, 1], [0, 1]])
    out = tmp_path / "cartpole"
    assert run_paths(["train", "--env", "CartPole-v1", *QUICK, "--out", out]) == 0
    recorded = json.loads((out / "config.json").read_text())["config"]["env"]
    assert recorded == {"kind": "CartPole-v1", "kwargs": {}, "reward_range": None, "obs_bounds": env.obs_bounds,
                        "imports": []}  # fmt: skip
    agent = TDFalcon.load(out / "agent-run0.npz")
    assert agent.context["env"]["obs_bounds"] == env.obs_bounds  # a replay scales alike


def test_agent_for_reads_the_spaces_of_the_wrapped_environment_it_is_given():
    def squash(obs):
        return np.clip(obs / 5.0, -1.0, 1.0).astype(np.float32)

    wrapped = gym.wrappers.TransformObservation(
        gym.make("CartPole-v1"), squash, gym.spaces.Box(-1.0, 1.0, (4,), np.float32)
    )
    agent = agent_for(wrapped, seed=0)
    assert agent.configuration.env.obs_bounds is None  # bounded by the wrapper: nothing measured
    agent.learn(total_timesteps=300)
    assert agent.n_nodes >= 1
    unbounded = agent_for(gym.make("CartPole-v1"), seed=0)  # measured on a copy of the object given
    assert unbounded.configuration.env.obs_bounds is not None
    walker = agent_for(gym.make("Acrobot-v1"), seed=0, reward_range=(-1, 0))
    assert walker.configuration.resolved["reward_range"] == [-1.0, 0.0]
    walker.learn(total_timesteps=200)  # Acrobot's -1 a step, mapped


class Nested(gym.Env):
    """A Dict observation of a Box and a Discrete: seven values flattened (the Box's 2, the Discrete's 5 one-hot)."""

    observation_space = gym.spaces.Dict({"place": gym.spaces.Box(0.0, 2.0, (2,)), "room": gym.spaces.Discrete(5)})
    action_space = gym.spaces.Discrete(2)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return {"place": np.array([0.0, 2.0], np.float32), "room": 3}, {}

    def step(self, action):
        self.t += 1
        return {"place": np.array([1.0, 1.0], np.float32), "room": int(action)}, 0.0, self.t >= 4, False, {}


def test_a_dict_observation_is_flattened_in_gymnasium_s_order():
    agent = agent_for(Nested(), seed=0)
    assert agent.state_dim == 7
    seen = agent._observed({"place": np.array([0.0, 2.0], np.float32), "room": 3})
    assert seen.tolist() == [0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0]
    agent.learn(total_timesteps=20)


FERRY = """
import gymnasium as gym
import numpy as np


class Ferry(gym.Env):
    def __init__(self, width: int = 3):
        self.width = width
        self.observation_space = gym.spaces.Box(0.0, 1.0, (2,), np.float32)
        self.action_space = gym.spaces.Discrete(2)

    def reset(self, seed=None, options=None):
        super().reset(seed=seed)
        self.x, self.t = 0, 0
        return np.array([0.0, 0.5], np.float32), {}

    def step(self, action):
        self.x, self.t = self.x + int(action), self.t + 1
        done = self.x >= self.width
        return np.array([min(self.x / self.width, 1.0), 0.5], np.float32), float(done), done, self.t >= 10, {}
"""


WIDE = """
from ferry import Ferry  # the file beside it, with no PYTHONPATH


class WideFerry(Ferry):
    def __init__(self, width: int = 5):
        super().__init__(width)
"""


def test_a_module_a_variant_imports_is_hashed_and_the_variant_s_folder_is_importable(tmp_path, capsys):
    folder = tmp_path / "variants"
    folder.mkdir()
    base, wide = write(folder, "ferry.py", FERRY), write(folder, "wide.py", WIDE)
    out = tmp_path / "out"
    args = ["train", "--env", f"{wide}:WideFerry", *QUICK, "--out", out]
    assert run_paths(args) == 0
    variant = json.loads((out / "config.json").read_text())["variant"]
    assert sorted(Path(f).name for f in variant["files"]) == ["ferry.py", "wide.py"]
    base.write_text(base.read_text().replace("float(done)", "0.5 * float(done)"))  # the base's reward changes
    environments.entry.cache_clear()
    environments.facts.cache_clear()
    capsys.readouterr()
    for name in [n for n in sys.modules if n == "ferry" or n.startswith("minefield_variant_")]:
        del sys.modules[name]  # as a new process would see the files
    assert run_paths(args) == 2
    assert "other environment code" in capsys.readouterr().err


@pytest.mark.slow
def test_a_relative_env_path_is_stored_resolved_and_replays_from_another_folder(tmp_path):
    folder = tmp_path / "variants"
    folder.mkdir()
    write(folder, "ferry.py", FERRY)
    out = tmp_path / "out"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    command = [sys.executable, "-m", "physics_minefield.lab.cli"]
    trained = subprocess.run(
        [*command, "train", "--env", "ferry.py:Ferry", *QUICK, "--out", str(out)],
        cwd=folder,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert trained.returncode == 0, trained.stderr
    kind = json.loads((out / "config.json").read_text())["config"]["env"]["kind"]
    assert kind == f"{folder / 'ferry.py'}:Ferry"
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    replay = subprocess.run(
        [*command, "explain", str(out / "agent-run0.npz"), "--out", "explained"],
        cwd=elsewhere,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert replay.returncode == 0, replay.stderr
    assert (elsewhere / "explained" / "rules.md").is_file()


def test_a_world_that_is_not_stock_records_only_the_arguments_it_received(tmp_path):
    walled = ROOT / "examples" / "variants" / "walled_sonar.py"
    env = EnvConfig(kind=f"{walled}:WalledField", n_mines=20)  # --mines on a world that takes n_mines
    assert env.to_dict()["kwargs"] == {"n_mines": 20} and "size" not in env.to_dict()
    world = write(tmp_path, "ferry.py", FERRY)
    with pytest.raises(ParameterError, match="Ferry takes no argument 'noise'"):
        EnvConfig(kind=f"{world}:Ferry", noise="sonar_gauss=0.5")
    with pytest.raises(ParameterError, match="given twice"):
        EnvConfig(kind=f"{walled}:WalledField", n_mines=20, kwargs={"n_mines": 5})
    assert EnvConfig(kind=f"{world}:Ferry", kwargs={"width": 4}).to_dict() == {
        "kind": f"{world}:Ferry",
        "kwargs": {"width": 4},
        "reward_range": None,
        "obs_bounds": None,
        "imports": [],
    }


MODELS_MODULE = '''
import numpy as np

from physics_minefield.noise import Kind, register_noise


def shrink(distances, level, rng):
    """Every ray reads nearer by a share ``level`` of its distance."""
    return distances * (1.0 - level)


register_noise("sonar_shrink_test", Kind(0.0, 0.9, "sonar", shrink), replace=True)
'''


@pytest.mark.slow
def test_import_loads_a_user_s_noise_model_for_the_stock_grid_here_and_in_workers(tmp_path):
    models = write(tmp_path, "my_models.py", MODELS_MODULE)
    out = tmp_path / "out"
    args = ["train", "--import", models, "--noise", "sonar_shrink_test=0.5", "--runs", "2", "--workers", "2"]
    assert run_paths([*args, *QUICK, "--out", out]) == 0
    record = json.loads((out / "config.json").read_text())
    assert record["config"]["env"]["imports"] == [str(models)]
    assert [Path(f).name for f in record["variant"]["files"]] == ["my_models.py"]  # hashed as the world's code


def test_register_noise_replaces_when_asked_and_refuses_a_wrong_arity():
    from physics_minefield.errors import MinefieldError
    from physics_minefield.noise import MODELS, Kind, register_noise

    def first(d, level, rng):
        return d

    def second(d, level, rng):
        return d * 0.5

    register_noise("sonar_edit_test", Kind(0.0, 1.0, "sonar", first), replace=True)
    with pytest.raises(MinefieldError, match="registered already"):
        register_noise("sonar_edit_test", Kind(0.0, 1.0, "sonar", second))
    register_noise("sonar_edit_test", Kind(0.0, 1.0, "sonar", second), replace=True)
    assert MODELS["sonar_edit_test"].apply is second
    with pytest.raises(MinefieldError, match="state fourth"):
        register_noise("sonar_arity_test", Kind(0.0, 1.0, "sonar", first, stateful=True))
    with pytest.raises(MinefieldError, match="package's own"):
        register_noise("sonar_gauss", Kind(0.0, 1.0, "sonar", first), replace=True)


def test_a_noise_sweep_on_a_world_without_noise_is_refused_naming_the_world(tmp_path, capsys):
    world = write(tmp_path, "ferry.py", FERRY)
    args = ["noise-sweep", "--env", f"{world}:Ferry", "--agents", "da", "--levels", "0,1", "--trials", "2"]
    assert run_paths([*args, "--runs", "1", "--quiet", "--out", tmp_path / "sweep"]) == 2
    err = capsys.readouterr().err
    assert "takes no noise argument" in err and "ferry.py" in err and "{'noise'" not in err


NAMED = """
import gymnasium as gym
import numpy as np


class Named(gym.Env):
    feature_names = ("left wall", "right wall")

    def __init__(self):
        self.observation_space = gym.spaces.Box(0.0, 1.0, (2,), np.float32)
        self.action_space = gym.spaces.Discrete(2)

    def action_names(self):
        return ("stay", "go")

    def reset(self, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return np.array([0.2, 0.8], np.float32), {}

    def step(self, action):
        self.t += 1
        return np.array([0.2, 0.8], np.float32), float(action), self.t >= 3, False, {}
"""


def test_a_world_names_its_inputs_and_actions_for_explain(tmp_path):
    from physics_minefield.lab.agents import action_names, feature_names

    world = write(tmp_path, "named.py", NAMED)
    env = EnvConfig(kind=f"{world}:Named").environment()
    assert feature_names(env) == ("left wall", "right wall") and action_names(env) == ("stay", "go")
    out = tmp_path / "out"
    assert run_paths(["train", "--env", f"{world}:Named", *QUICK, "--out", out]) == 0
    assert run_paths(["explain", out / "agent-run0.npz", "--out", tmp_path / "explained"]) == 0
    rules = (tmp_path / "explained" / "rules.md").read_text()
    assert "left wall" in rules and ("stay" in rules or "go" in rules) and "x[0]" not in rules


def test_a_reward_reads_the_world_s_documented_state_in_both_worlds():
    for env_id in ("Minefield-v0", "MinefieldContinuous-v1"):
        env = gym.make(env_id).unwrapped
        env.reset(seed=3)
        assert env.position == tuple(float(v) for v in env.layout.vehicle)
        assert env.target == tuple(float(v) for v in env.layout.target)
        assert env.distance_to_target > 0 and isinstance(env.heading_radians, float)
        assert env.outcome is None


def test_env_args_prints_the_arguments_and_what_the_agents_read(tmp_path, capsys):
    assert run_paths(["env-args", "--env", f"{AUV}:TidalAUV", "--env-arg", "energy=0.01"]) == 0
    text = capsys.readouterr().out
    assert "* energy = 0.01" in text and "tide = 0.3" in text and "controller = 'differential'" in text
    assert "reward range: [-0.01, 0.99] (declared by the environment" in text and "horizon: 30" in text
    assert run_paths(["env-args", "--env", "CartPole-v1"]) == 0
    assert "scaled by the bounds" in capsys.readouterr().out


def test_env_args_reports_an_argument_not_an_attribute_of_another_kind_under_its_name(tmp_path, capsys):
    # a world that keeps its obstacles' array as ``self.boxes`` beside its ``boxes: int`` argument
    source = STEP_COST.replace(
        "def __init__(self, cost: float = 0.01):\n        self.cost = cost",
        "def __init__(self, cost: float = 0.01, boxes: int = 4):\n        self.cost = cost\n"
        "        self.boxes = np.zeros((boxes, 4))",
    )
    world = write(tmp_path, "boxes.py", source)
    assert run_paths(["env-args", "--env", f"{world}:Walk"]) == 0
    text = capsys.readouterr().out
    assert "    boxes = 4" in text and "array" not in text and "    cost = 0.01" in text


def test_an_experiment_configuration_round_trips_through_its_record(tmp_path):
    world = write(tmp_path, "walk.py", STEP_COST)
    config = ExperimentConfig(env=EnvConfig(kind=f"{world}:Walk", reward_range=(-0.01, 0.99)), trials=3)
    again = ExperimentConfig.from_dict(json.loads(json.dumps(config.to_dict())))
    assert again.to_dict() == config.to_dict()


@pytest.mark.parametrize("given", ["Minefield-v0", None])
def test_agent_for_refuses_what_is_not_an_environment_in_one_line(given):
    with pytest.raises(ParameterError, match=r"env=.* is not allowed: expected a gymnasium.Env object"):
        agent_for(given)


def test_action_enumeration_with_rules_says_what_to_pass_before_anything_is_written(tmp_path, capsys):
    rules = ROOT / "examples" / "minefield_rules.toml"
    out = tmp_path / "out"
    assert run_paths(["train", "--agent", "ae", "--rules", rules, *QUICK, "--out", out]) == 2
    err = capsys.readouterr().err
    assert "complement_state" in err and "--param complement_state=all" in err and not out.exists()
    args = ["train", "--agent", "ae", "--rules", rules, "--param", "complement_state=all", *QUICK, "--out", out]
    assert run_paths(args) == 0


VARIANTS = Path(__file__).resolve().parents[3] / "examples" / "variants"


def private_names(path: Path) -> set[str]:
    """Underscore names a file uses that it does not define itself (dunder names aside)."""
    tree = ast.parse(path.read_text())
    defined, used = set(), set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.ClassDef)):
            defined.add(node.name)
        elif isinstance(node, ast.ImportFrom):
            used |= {alias.name for alias in node.names}
            used.add(node.module or "")
        elif isinstance(node, ast.Attribute):
            (defined if isinstance(node.ctx, ast.Store) else used).add(node.attr)
        elif isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store):
            defined.add(node.id)
    private = {n for part in used for n in part.split(".") if n.startswith("_") and not n.startswith("__")}
    return private - defined


@pytest.mark.parametrize(
    "name", ["auv_current.py", "drifting_bias.py", "corridor.py", "walled_sonar.py", "drifting_mines.py"]
)
def test_each_variant_is_short_and_uses_no_private_name_of_the_package(name):
    path = VARIANTS / name
    assert len(path.read_text().splitlines()) <= 60
    assert private_names(path) == set()


def test_the_private_name_check_finds_one(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text(
        "from physics_minefield.base import MinefieldBase\nclass V(MinefieldBase):\n    pass\n"
        "def f(env):\n    return env._sense()\n"
    )
    assert private_names(bad) == {"_sense"}


AUV_variants = f"{VARIANTS / 'auv_current.py'}:TidalAUV"


BIAS = f"{VARIANTS / 'drifting_bias.py'}:BiasedSonarMinefield"


WALLED = f"{VARIANTS / 'walled_sonar.py'}:WalledField"


DRIFTING = f"{VARIANTS / 'drifting_mines.py'}:DriftingMines"


SHORT = ["--trials", "30", "--runs", "2", "--evaluation-episodes", "5", "--quiet"]


def sha256(path: Path) -> str:
    digest = hashlib.sha256()
    digest.update(f"{path.name}\0".encode())
    digest.update(path.read_bytes())
    digest.update(b"\0")
    return digest.hexdigest()


@pytest.mark.slow
@pytest.mark.parametrize(
    "kind,file,cls",
    [
        (AUV_variants, "auv_current.py", "TidalAUV"),
        (BIAS, "drifting_bias.py", "BiasedSonarMinefield"),
        (WALLED, "walled_sonar.py", "WalledField"),
        (DRIFTING, "drifting_mines.py", "DriftingMines"),
    ],
)
def test_a_minefield_variant_runs_through_train_video_explain_and_report(tmp_path, kind, file, cls):
    out = tmp_path / "train"
    assert run_main(["train", "--env", kind, *SHORT, "--workers", "2", "--out", str(out)]) == 0
    record = json.loads((out / "config.json").read_text())
    assert record["config"]["env"]["kind"] == kind
    assert record["variant"]["class"].endswith(f":{cls}") and record["variant"]["sha256"] == sha256(VARIANTS / file)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["variant"] == record["variant"] and len(summary["late_success_per_run"]) == 2
    agent = out / "agent-run0.npz"
    assert (
        run_main(
            [
                "video",
                "--agent",
                str(agent),
                "--episodes",
                "1",
                "--px",
                "128",
                "--quiet",
                "--out",
                str(tmp_path / "v.mp4"),
            ]
        )
        == 0
    )
    assert (tmp_path / "v.mp4").stat().st_size > 0
    assert run_main(["explain", str(agent), "--out", str(tmp_path / "rules")]) == 0
    assert "sonar[" in (tmp_path / "rules" / "rules.md").read_text()  # the rays by name (or angle, for nine)
    assert run_main(["report", str(out)]) == 0 and (out / "index.html").exists()
    sweep, model = tmp_path / "sweep", "sonar_bias" if kind == BIAS else "sonar_gauss"
    tiny = ["--trials", "10", "--runs", "1", "--evaluation-episodes", "2", "--quiet"]
    args = ["noise-sweep", "--env", kind, "--noise-model", model, "--levels", "0,1", "--agents", "da", *tiny]
    assert run_main([*args, "--out", str(sweep)]) == 0
    swept = [json.loads(path.read_text())["variant"]["sha256"] for path in sweep.rglob("config.json")]
    assert swept and set(swept) == {record["variant"]["sha256"]}  # every arm ran the variant
    tuned = tmp_path / "tune"
    args = ["tune", "--env", kind, "--space", "learning_rate=0.3:0.7", "--n-trials", "2", "--seed-groups", "0,1"]
    assert run_main([*args, *tiny, "--out", str(tuned)]) == 0
    assert kind in (tuned / "best.toml").read_text()


CORRIDOR = f"{VARIANTS / 'corridor.py'}:Corridor-v0"


@pytest.mark.slow
def test_a_variant_noise_model_is_swept_and_the_agent_tuned(tmp_path):
    sweep = tmp_path / "sweep"
    args = [
        "noise-sweep",
        "--env",
        BIAS,
        "--noise-model",
        "sonar_bias",
        "--levels",
        "0,1",
        "--agents",
        "da",
        "--trials",
        "20",
        "--runs",
        "2",
        "--quiet",
        "--out",
        str(sweep),
    ]
    assert run_main(args) == 0
    rows = (sweep / "sweep.csv").read_text().splitlines()
    assert len(rows) == 1 + 2 * 2  # two levels, two runs
    tuned = tmp_path / "tune"
    args = [
        "tune",
        "--env",
        CORRIDOR,
        "--space",
        "env.kwargs.length=3,4",
        "--space",
        "learning_rate=0.3:0.7",
        "--n-trials",
        "2",
        "--trials",
        "20",
        "--runs",
        "1",
        "--seed-groups",
        "0,1",
        "--quiet",
        "--out",
        str(tuned),
    ]
    assert run_main(args) == 0
    best = (tuned / "best.toml").read_text()
    assert CORRIDOR in best and "[env.kwargs]" in best  # a replay of best.toml gets the same world


def write_toml(folder: Path, config: ExperimentConfig) -> Path:
    import tomli_w

    data = config.to_dict()
    data.pop("resolved_params")
    data["env"] = {k: v for k, v in data["env"].items() if v is not None}
    data.pop("rules")
    path = folder / "c.toml"
    path.write_bytes(tomli_w.dumps(data).encode())
    return path


def test_an_environment_from_scratch_has_its_observations_scaled_and_success_read(tmp_path):
    config = ExperimentConfig(
        env=EnvConfig(kind=CORRIDOR, kwargs={"length": 3}),
        params={"preset": "paper"},
        trials=200,
        evaluation_episodes=0,
    )
    env = make_env(config)
    assert env.observation_space == gym.spaces.Box(0.0, 1.0, (2,), np.float32)
    obs, _ = env.reset(seed=0)
    assert obs[0] == 0.0  # the corridor's -1 at the start, scaled from its bounds
    out = tmp_path / "c"
    assert run_main(["train", "--config", str(write_toml(tmp_path, config)), "--quiet", "--out", str(out)]) == 0
    trials = (out / "trials.csv").read_text().splitlines()
    assert trials[0].endswith(",return") and any(",success," in row for row in trials[1:])


def test_changed_variant_code_is_refused_and_force_reruns(tmp_path, capsys):
    copy = tmp_path / "mine.py"
    shutil.copy(VARIANTS / "corridor.py", copy)
    out, kind = tmp_path / "out", f"{copy}:Corridor"
    args = ["train", "--env", kind, "--trials", "10", "--evaluation-episodes", "0", "--quiet", "--out", str(out)]
    assert run_main(args) == 0
    first = json.loads((out / "config.json").read_text())["variant"]["sha256"]
    copy.write_text(copy.read_text().replace("float(done)", "2.0 * float(done)"))  # another reward
    from physics_minefield.lab import environments

    environments.entry.cache_clear()
    environments.facts.cache_clear()
    capsys.readouterr()
    assert run_main(args) == 2
    assert "other environment code" in capsys.readouterr().err
    assert run_main([*args, "--force"]) == 0
    assert json.loads((out / "config.json").read_text())["variant"]["sha256"] != first


@pytest.mark.parametrize(
    "env,message",
    [
        ({"kind": "no_such_module:Env"}, "cannot import 'no_such_module'"),
        ({"kind": "gymnasium:NoSuchId-v9"}, "registers no Gymnasium id"),
        ({"kind": CORRIDOR, "size": 20}, "Corridor takes no argument 'size'"),
        ({"kind": CORRIDOR, "kwargs": {"width": 3}}, "does not take the arguments"),
        ({"kind": "discrete", "kwargs": {"size": 8}}, "give it as --size"),
    ],
)
def test_an_environment_that_cannot_run_is_refused_in_one_line(env, message):
    from falcon_core import ParameterError

    with pytest.raises(ParameterError, match=message):
        EnvConfig(**env)


def test_a_variant_s_current_and_reward_act_and_still_water_is_the_stock_world():
    import sys

    sys.path.insert(0, str(VARIANTS))
    try:
        from auv_current import TidalAUV
    finally:
        sys.path.remove(str(VARIANTS))
    from physics_minefield import MinefieldContinuousEnv

    still = TidalAUV(tide=0.0, energy=0.05)
    stock = MinefieldContinuousEnv(controller="differential")
    tidal = TidalAUV()
    paths, rewards = [], []
    for env in (still, stock, tidal):
        env.reset(seed=4)
        steps = [env.step([0.6, 0.5]) for _ in range(3)]
        paths.append([step[4]["position"] for step in steps])
        rewards.append([step[1] for step in steps])
    assert paths[0] == paths[1] and paths[2] != paths[1]
    assert rewards[0] == [-0.05] * 3 and rewards[1] == [0.0] * 3


@pytest.mark.parametrize("spec", ["vortex=0.4", "uniform=0.2:-0.1", "shear=0.3"])
def test_a_shipped_current_carries_the_vehicle(spec):
    from physics_minefield import MinefieldContinuousEnv

    positions = []
    for current in ("", spec):
        env = MinefieldContinuousEnv(controller="bicycle", current=current)
        env.reset(seed=2)
        positions.append(env.step([0.0, 0.0])[4]["position"])
    assert positions[0] != positions[1]
    with pytest.raises(ValueError, match="current="):
        MinefieldContinuousEnv(current="vortex=9")


def test_stateful_noise_starts_afresh_each_episode_and_follows_its_seed():
    from physics_minefield import MinefieldEnv

    env = MinefieldEnv(noise="sonar_drift=0.5")
    first = [env.reset(seed=3)[0], env.step(2)[0]]
    assert env.noise_state["sonar_drift"]["bias"].shape == (5,)
    again = [env.reset(seed=3)[0], env.step(2)[0]]
    assert all(np.array_equal(a, b) for a, b in zip(first, again))
    clean = MinefieldEnv().reset(seed=3)[0]
    assert not np.array_equal(first[0][:5], clean[:5])
    with pytest.raises(ValueError, match="likelihood"):
        MinefieldEnv(noise="sonar_ar1=0.5", sonar_filter="map")


class GustyMinefield(gym.Wrapper):
    """A variant with a random stream of its own: a gust sometimes replaces the action by a random one."""

    def __init__(self, gust: float = 0.3) -> None:
        from physics_minefield import MinefieldEnv

        super().__init__(MinefieldEnv(size=6, n_mines=2))
        self.gust = gust
        self.unwrapped.gusts = np.random.default_rng(0)  # the variant's stream, an attribute of the environment

    def step(self, action):
        if self.unwrapped.gusts.random() < self.gust:
            action = int(self.unwrapped.gusts.integers(5))
        return self.env.step(action)


def test_a_variant_s_own_random_stream_is_kept_by_a_checkpoint():
    from physics_minefield.lab.trials import RunCheckpoint, play_stage

    config = ExperimentConfig(env=EnvConfig(kind=f"{__name__}:GustyMinefield"), trials=60, evaluation_episodes=0)
    whole, _, _ = play_stage(config, 0)
    first, agent, env = play_stage(config, 0, stop=25)
    rest, _, _ = play_stage(config, 0, resume=RunCheckpoint.of(agent, env, 25))
    assert [r["outcome"] for r in first + rest] == [r["outcome"] for r in whole]
    assert [r["steps"] for r in first + rest] == [r["steps"] for r in whole]


@pytest.mark.slow
def test_a_named_harder_task_runs_by_its_id_with_the_world_s_values(tmp_path):
    from physics_minefield.lab.config import resolved_params

    assert resolved_params("da", {}, EnvConfig(kind="MinefieldNoisy-v0"))["preset"] == "noisy"  # its noise, read
    moves = resolved_params("da", {}, EnvConfig(kind="MinefieldVortex-v0"))
    assert moves["containment"] == 0.99 and moves["lookup_containment"]  # the continuous world's five moves
    out = tmp_path / "vortex"
    args = ["train", "--env", "MinefieldVortex-v0", "--trials", "10", "--evaluation-episodes", "2", "--quiet"]
    assert run_main([*args, "--out", str(out)]) == 0
    assert json.loads((out / "config.json").read_text())["config"]["env"]["kind"] == "MinefieldVortex-v0"
    assert EnvConfig(kind="MinefieldVortex-v0", size=8).to_dict()["kwargs"] == {"size": 8}  # an argument it takes


class Tally(gym.Env):
    """An environment with no success signal: five steps, a reward of 1 for action 1, nothing for action 0."""

    observation_space = gym.spaces.Box(0.0, 5.0, (1,), np.float32)
    action_space = gym.spaces.Discrete(2)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return np.zeros(1, np.float32), {}

    def step(self, action):
        self.t += 1
        return np.array([self.t], np.float32), float(action), False, self.t >= 5, {}


def test_without_a_success_signal_the_return_is_the_measure(tmp_path):
    out = tmp_path / "tally"
    args = ["train", "--env", f"{__name__}:Tally", "--trials", "300", "--evaluation-episodes", "0", "--quiet"]
    assert run_main([*args, "--preset", "paper", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["success_signal"] is False and summary["late"]["success"]["mean"] == 0.0
    assert summary["late"]["return"]["mean"] > summary["blocks"][0]["return"]["mean"]  # it learns to take action 1
    assert (out / "learning_curve.png").stat().st_size > 0 and f"`{__name__}:Tally`" in (out / "report.md").read_text()


def test_a_noise_model_declared_after_the_filter_disturbs_its_report_not_its_readings():
    from physics_minefield import MinefieldEnv
    from physics_minefield.noise import MODELS, Kind, register_noise

    if "sonar_stuck" not in MODELS:  # a fault between the filter and the agent: the ray ahead reads adjacent
        register_noise(
            "sonar_stuck",
            Kind(0.0, 1.0, "sonar", lambda d, p, rng: np.where(np.arange(d.size) == 2, 1.0, d), after_filter=True),
        )
    behind = MinefieldEnv(noise="sonar_gauss=0.5,sonar_stuck=1", sonar_filter="map")  # the map reads the Gaussian
    plain = MinefieldEnv(noise="sonar_gauss=0.5", sonar_filter="map")
    stuck, clean = behind.reset(seed=2)[0], plain.reset(seed=2)[0]
    assert stuck[2] == 1.0 and np.array_equal(np.delete(stuck, 2), np.delete(clean, 2))
