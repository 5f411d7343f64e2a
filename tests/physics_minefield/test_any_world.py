"""A user's world as the lab runs it: rewards of any range, unbounded and nested observations, wrappers, a failed
run that blocks nothing, provenance of every file a variant uses, records of what the world received, noise
on any world that takes it, and the names and state a world offers."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import physics_minefield  # noqa: F401  (registers the ids)
from falcon_core import ParameterError, TDFalcon
from falcon_core.errors import RewardRangeError
from physics_minefield.lab import agent_for, environments
from physics_minefield.lab.cli import main
from physics_minefield.lab.config import EnvConfig, ExperimentConfig

ROOT = Path(__file__).resolve().parents[2]
AUV = ROOT / "examples" / "variants" / "auv_current.py"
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


def run_main(args: list[str]) -> int:
    return main([str(a) for a in args])


@pytest.mark.slow
def test_a_reward_outside_0_1_is_refused_in_one_line_and_leaves_no_folder(tmp_path, capsys):
    world = write(tmp_path, "walk.py", STEP_COST)
    out = tmp_path / "out"
    assert run_main(["train", "--env", f"{world}:Walk", *QUICK, "--out", out]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "reward=-0.01" in err and "--reward-range" in err
    assert not out.exists()  # nothing that blocks the rerun
    assert run_main(["train", "--env", f"{world}:Walk", "--reward-range", "-0.01,0.99", *QUICK, "--out", out]) == 0
    record = json.loads((out / "config.json").read_text())["config"]
    assert record["env"]["reward_range"] == [-0.01, 0.99]
    assert record["resolved_params"]["reward_range"] == [-0.01, 0.99]
    returns = [float(row["return"]) for row in csv_rows(out / "trials.csv")]
    assert min(returns) < 0.0  # in the world's own units, not the agent's [0, 1]
    agent = TDFalcon.load(out / "agent-run0.npz")
    assert agent.params.reward_range == (-0.01, 0.99)  # the map travels with the agent


def csv_rows(path: Path) -> list[dict]:
    import csv

    with open(path, newline="") as handle:
        return list(csv.DictReader(handle))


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


def test_the_shipped_auv_with_an_energy_cost_trains_in_its_own_units(tmp_path):
    out = tmp_path / "auv"
    args = ["train", "--env", f"{AUV}:TidalAUV", "--env-arg", "energy=0.01", "--trials", "4"]
    assert run_main([*args, "--evaluation-episodes", "1", "--quiet", "--out", out]) == 0
    record = json.loads((out / "config.json").read_text())["config"]
    assert record["resolved_params"]["reward_range"] == [-0.01, 0.99]  # the range the example declares
    assert any(float(row["return"]) < 0.0 for row in csv_rows(out / "trials.csv"))


def test_a_failed_run_s_leftover_configuration_does_not_block_the_fixed_rerun(tmp_path):
    world = write(tmp_path, "walk.py", STEP_COST)
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("mine")  # a folder the user made: kept
    assert run_main(["train", "--env", f"{world}:Walk", *QUICK, "--out", out]) == 2
    assert (out / "notes.txt").exists() and not (out / "config.json").exists()
    stale = {"config": {"agent": "da", "env": {"kind": "discrete"}}, "source": {"sha256": "other code"}}
    (out / "config.json").write_text(json.dumps(stale))  # left by a run that failed before any result
    assert run_main(["train", "--env", f"{world}:Walk", "--env-arg", "cost=0", *QUICK, "--out", out]) == 0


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
    assert run_main(["train", "--env", "CartPole-v1", *QUICK, "--out", out]) == 0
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
    assert run_main(args) == 0
    variant = json.loads((out / "config.json").read_text())["variant"]
    assert sorted(Path(f).name for f in variant["files"]) == ["ferry.py", "wide.py"]
    base.write_text(base.read_text().replace("float(done)", "0.5 * float(done)"))  # the base's reward changes
    environments.entry.cache_clear()
    environments.facts.cache_clear()
    capsys.readouterr()
    for name in [n for n in sys.modules if n == "ferry" or n.startswith("minefield_variant_")]:
        del sys.modules[name]  # as a new process would see the files
    assert run_main(args) == 2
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
    assert run_main([*args, *QUICK, "--out", out]) == 0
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
    assert run_main([*args, "--runs", "1", "--quiet", "--out", tmp_path / "sweep"]) == 2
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
    from physics_minefield.lab.names import action_names, feature_names

    world = write(tmp_path, "named.py", NAMED)
    env = EnvConfig(kind=f"{world}:Named").environment()
    assert feature_names(env) == ("left wall", "right wall") and action_names(env) == ("stay", "go")
    out = tmp_path / "out"
    assert run_main(["train", "--env", f"{world}:Named", *QUICK, "--out", out]) == 0
    assert run_main(["explain", out / "agent-run0.npz", "--out", tmp_path / "explained"]) == 0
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
    assert run_main(["env-args", "--env", f"{AUV}:TidalAUV", "--env-arg", "energy=0.01"]) == 0
    text = capsys.readouterr().out
    assert "* energy = 0.01" in text and "tide = 0.3" in text and "controller = 'differential'" in text
    assert "reward range: [-0.01, 0.99] (declared by the environment" in text and "horizon: 30" in text
    assert run_main(["env-args", "--env", "CartPole-v1"]) == 0
    assert "scaled by the bounds" in capsys.readouterr().out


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
    assert run_main(["train", "--agent", "ae", "--rules", rules, *QUICK, "--out", out]) == 2
    err = capsys.readouterr().err
    assert "complement_state" in err and "--param complement_state=all" in err and not out.exists()
    args = ["train", "--agent", "ae", "--rules", rules, "--param", "complement_state=all", *QUICK, "--out", out]
    assert run_main(args) == 0
