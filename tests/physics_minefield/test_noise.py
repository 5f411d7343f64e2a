"""Sensor noise: level 0 is the clean sensor, each model has the configured statistics, draws are seeded."""

import gymnasium as gym
import numpy as np
import pytest

import physics_minefield  # noqa: F401 - registers the environments
from physics_minefield import MinefieldContinuousEnv, MinefieldEnv
from physics_minefield.errors import MinefieldError
from physics_minefield.lab.config import ExperimentConfig
from physics_minefield.lab.experiments import Execution
from physics_minefield.lab.storage import read_csv
from physics_minefield.lab.studies.noise_sweep import SWEEP_COLUMNS, noise_sweep
from physics_minefield.noise import bearing_shift, noisy_distances, parse_noise


def observations(noise: str, seed: int, steps: int = 300) -> np.ndarray:
    env = MinefieldEnv(noise=noise)
    rng = np.random.default_rng(0)
    obs, info = env.reset(seed=seed)
    out = [obs]
    for _ in range(steps):
        obs, _, terminated, truncated, info = env.step(int(rng.choice(np.flatnonzero(info["action_mask"]))))
        out.append(obs)
        if terminated or truncated:
            obs, info = env.reset()
    return np.array(out)


@pytest.mark.parametrize("model", ["sonar_gauss", "sonar_mult", "sonar_dropout", "sonar_echo", "bearing_flip"])
def test_level_zero_is_identical_to_no_noise(model):
    np.testing.assert_array_equal(observations(f"{model}=0", 4), observations("", 4))


def test_noise_is_reproducible_from_the_seed_and_differs_across_seeds():
    a, b = observations("sonar_gauss=0.5,bearing_flip=0.2", 9), observations("sonar_gauss=0.5,bearing_flip=0.2", 9)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, observations("sonar_gauss=0.5,bearing_flip=0.2", 10))
    assert not np.array_equal(a, observations("", 9))


N = 200_000


def test_gaussian_distance_noise_has_the_configured_mean_and_spread():
    rng = np.random.default_rng(0)
    d = np.array(noisy_distances(parse_noise("sonar_gauss=0.5"), [8.0] * N, rng))
    assert abs(d.mean() - 8.0) < 0.01 and abs(d.std() - 0.5) < 0.01


def test_multiplicative_noise_is_lognormal_around_the_distance():
    rng = np.random.default_rng(1)
    d = np.array(noisy_distances(parse_noise("sonar_mult=0.2"), [5.0] * N, rng))
    assert abs(np.median(d) - 5.0) < 0.02 and abs(np.log(d).std() - 0.2) < 0.005


def test_dropout_and_echo_rates():
    rng = np.random.default_rng(2)
    d = np.array(noisy_distances(parse_noise("sonar_dropout=0.1"), [3.0] * N, rng))
    assert abs(np.isinf(d).mean() - 0.1) < 0.005
    e = np.array(noisy_distances(parse_noise("sonar_echo=0.3"), [4.0] * N, rng))
    nearer = e < 4.0
    assert abs(nearer.mean() - 0.3) < 0.005 and abs(e[nearer].mean() - 2.0) < 0.02


def test_bearing_flips_by_one_octant_either_way():
    rng = np.random.default_rng(3)
    models = parse_noise("bearing_flip=0.25")
    out = np.array([(4 + bearing_shift(models, rng)) % 8 for _ in range(40_000)])
    assert abs((out != 4).mean() - 0.25) < 0.01
    assert set(np.unique(out)) == {3, 4, 5} and abs((out == 3).mean() - (out == 5).mean()) < 0.01


def test_dropout_reads_as_nothing_in_range():
    env = MinefieldEnv(noise="sonar_dropout=1")
    obs, _ = env.reset(seed=0)
    np.testing.assert_array_equal(obs[:5], 0.0)


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ("sonar_blur=1", "not known"),
        ("sonar_gauss", "no level"),
        ("sonar_dropout=1.5", "level"),
        ("sonar_gauss=-1", "level"),
        ("bearing_flip=x", "number"),
    ],
    ids=["unknown", "no-level", "p-above-one", "negative", "not-a-number"],
)
def test_bad_noise_specs(spec, message):
    with pytest.raises(MinefieldError, match=message):
        MinefieldEnv(noise=spec)


@pytest.mark.slow
@pytest.mark.parametrize("protocol", ["train-noisy", "train-clean-test-noisy"])
def test_sweep_writes_a_row_per_agent_level_and_run_and_resumes(tmp_path, protocol, capsys):
    base = ExperimentConfig(trials=15, runs=2, seed=0)
    spec = dict(agents=("da", "bp"), model="sonar_gauss", levels=(0.0, 1.0), protocol=protocol)
    if protocol != "train-noisy":
        spec["test_episodes"] = 5
    rows = noise_sweep(tmp_path, base, **spec, execution=Execution(progress=False))
    table = read_csv(tmp_path / "sweep.csv")
    assert tuple(table[0]) == SWEEP_COLUMNS and len(table) == len(rows) == 2 * 2 * 2
    assert {(r["agent"], float(r["level"]), int(r["run"])) for r in table} == {
        (a, lv, r) for a in ("da", "bp") for lv in (0.0, 1.0) for r in (0, 1)
    }
    assert (tmp_path / "sweep_success.png").exists() and (tmp_path / "sweep_nodes.png").exists()
    before = {p: p.stat().st_mtime_ns for p in tmp_path.rglob("*.csv") if "runs" in p.parts or "test" in p.parts}
    noise_sweep(tmp_path, base, **spec, execution=Execution(progress=True))
    assert "finished before, skipped" in capsys.readouterr().err
    assert all(p.stat().st_mtime_ns == t for p, t in before.items())


def test_the_sweep_takes_a_tdfalcon_preset_as_an_agent_and_refuses_bad_ones(tmp_path):
    """``da:noisy`` is DA under the ``noisy`` preset, written beside plain DA with its own label."""
    import json

    from falcon_core import ParameterError

    base = ExperimentConfig(trials=10, runs=1, seed=0, evaluation_episodes=0)
    rows = noise_sweep(tmp_path, base, agents=("da", "da:noisy"), levels=(0.5,), execution=Execution(progress=False))
    assert sorted(r["agent"] for r in rows) == ["da", "da:noisy"]
    config = json.loads((tmp_path / "da-noisy-0.5" / "config.json").read_text())["config"]
    assert config["params"] == {"preset": "noisy"} and config["env"]["noise"] == "sonar_gauss=0.5"
    for bad, protocol in (
        ("bp:noisy", None),
        ("da:nosuch", None),
        ("xyz", None),
        ("scripted", "train-clean-test-noisy"),
    ):
        with pytest.raises(ParameterError, match="preset|agents"):
            noise_sweep(
                tmp_path / bad,
                base,
                agents=(bad,),
                levels=(0.0,),
                **({"protocol": protocol} if protocol else {}),
                execution=Execution(progress=False),
            )
        assert not (tmp_path / bad).exists()


@pytest.mark.slow
def test_the_scripted_rule_runs_in_the_sweep_and_loses_success_to_noise(tmp_path):
    """The rule never moves toward a reading of 1: clean it rarely meets a mine, at sigma 2 it often does."""
    base = ExperimentConfig(trials=300, runs=1, seed=0, evaluation_episodes=0)
    rows = noise_sweep(tmp_path, base, agents=("scripted",), levels=(0.0, 2.0), execution=Execution(progress=False))
    success = {float(r["level"]): float(r["success"]) for r in rows}
    assert success[0.0] > 0.95 and success[2.0] < success[0.0] - 0.1


def fields(env, seed: int, episodes: int = 20) -> list:
    """The layouts of consecutive episodes after reset(seed=seed), played with random valid moves."""
    rng = np.random.default_rng(0)
    out = []
    _, info = env.reset(seed=seed)
    for _ in range(episodes):
        out.append(env.layout)
        while True:
            mask = info.get("action_mask")
            if isinstance(env.action_space, gym.spaces.Discrete):
                action = int(rng.choice(np.flatnonzero(mask)))
            else:
                action = rng.uniform(-1, 1, env.action_space.shape).astype(np.float32)
            _, _, terminated, truncated, info = env.step(action)
            if terminated or truncated:
                break
        _, info = env.reset()
    return out


@pytest.mark.parametrize("noise", ["sonar_gauss=0.5", "sonar_dropout=0.3,bearing_flip=0.2", "sonar_echo=0.5"])
@pytest.mark.parametrize("kind", [MinefieldEnv, MinefieldContinuousEnv], ids=["discrete", "continuous"])
def test_noise_levels_see_the_same_fields_as_the_clean_run(kind, noise):
    """Noise draws from a generator of its own, so comparisons across levels are paired."""
    assert fields(kind(noise=noise), seed=7) == fields(kind(), seed=7)


def test_continuous_dropout_reads_zero():
    env = MinefieldContinuousEnv(noise="sonar_dropout=1")
    obs, _ = env.reset(seed=0)
    np.testing.assert_array_equal(obs[:5], 0.0)


@pytest.mark.parametrize("bearing", ["fine", "continuous"])
def test_bearing_flip_acts_on_the_fine_and_continuous_bearings(bearing):
    clean, noisy = (
        MinefieldContinuousEnv(bearing=bearing),
        MinefieldContinuousEnv(bearing=bearing, noise="bearing_flip=1"),
    )
    changed = 0
    for seed in range(20):
        changed += not np.array_equal(clean.reset(seed=seed)[0][5:], noisy.reset(seed=seed)[0][5:])
    assert changed >= 18  # a flip always moves the reading (a few may land back on an equal encoding)


@pytest.mark.parametrize(
    "spec, message",
    [
        ("sonar_gauss=0.5,sonar_gauss=1", "given twice"),
        ("sonar_gauss=inf", "expected a finite level >= 0.0"),
        ("sonar_dropout=2", r"expected a level in \[0.0, 1.0\]"),
    ],
)
def test_noise_specs_that_cannot_mean_one_thing_are_refused(spec, message):
    with pytest.raises(MinefieldError, match=message):
        parse_noise(spec)
