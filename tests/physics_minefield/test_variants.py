"""Variants written as a user would (examples/variants/) run through the lab's commands by ``--env FILE:Class``
and by registered id, with their code in the provenance: a changed variant is never silently reused."""

import ast
import hashlib
import json
import shutil
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from helpers.commands import run_main

from physics_minefield.lab.config import EnvConfig, ExperimentConfig
from physics_minefield.lab.factories import make_env

VARIANTS = Path(__file__).resolve().parents[2] / "examples" / "variants"
AUV = f"{VARIANTS / 'auv_current.py'}:TidalAUV"
BIAS = f"{VARIANTS / 'drifting_bias.py'}:BiasedSonarMinefield"
CORRIDOR = f"{VARIANTS / 'corridor.py'}:Corridor-v0"
WALLED = f"{VARIANTS / 'walled_sonar.py'}:WalledField"
DRIFTING = f"{VARIANTS / 'drifting_mines.py'}:DriftingMines"
SHORT = ["--trials", "30", "--runs", "2", "--evaluation-episodes", "5", "--quiet"]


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
        (AUV, "auv_current.py", "TidalAUV"),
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


def write_toml(folder: Path, config: ExperimentConfig) -> Path:
    import tomli_w

    data = config.to_dict()
    data.pop("resolved_params")
    data["env"] = {k: v for k, v in data["env"].items() if v is not None}
    data.pop("rules")
    path = folder / "c.toml"
    path.write_bytes(tomli_w.dumps(data).encode())
    return path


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

    config = ExperimentConfig(env=EnvConfig(kind="test_variants:GustyMinefield"), trials=60, evaluation_episodes=0)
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
    args = ["train", "--env", "test_variants:Tally", "--trials", "300", "--evaluation-episodes", "0", "--quiet"]
    assert run_main([*args, "--preset", "paper", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["success_signal"] is False and summary["late"]["success"]["mean"] == 0.0
    assert summary["late"]["return"]["mean"] > summary["blocks"][0]["return"]["mean"]  # it learns to take action 1
    assert (out / "learning_curve.png").stat().st_size > 0 and "`test_variants:Tally`" in (
        out / "report.md"
    ).read_text()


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
