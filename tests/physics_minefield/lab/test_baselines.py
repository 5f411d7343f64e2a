"""Tests of physics_minefield.lab.baselines: the deep-RL baselines and the scripted rule."""

import json
import os

import numpy as np
import pytest

from physics_minefield.lab.baselines import ScriptedAgent
from physics_minefield.lab.cli import main
from physics_minefield.lab.config import ExperimentConfig
from physics_minefield.lab.env_config import EnvConfig
from physics_minefield.lab.trials import greedy_evaluation

REQUIRED = os.environ.get("FALCON_REQUIRE_BASELINES") == "1"


def baselines_installed() -> bool:
    try:
        import sb3_contrib  # noqa: F401
        import stable_baselines3  # noqa: F401
    except ImportError:
        return False
    return True


def test_the_baselines_extra_is_installed_where_it_is_required():
    """CI sets FALCON_REQUIRE_BASELINES=1 and installs the extra, so the PPO test below cannot be skipped there."""
    if not REQUIRED:
        pytest.skip("FALCON_REQUIRE_BASELINES is not set to 1: the 'baselines' extra is not required here")
    assert baselines_installed(), "FALCON_REQUIRE_BASELINES=1 but stable_baselines3 or sb3_contrib does not import"


@pytest.mark.slow
@pytest.mark.skipif(not baselines_installed() and not REQUIRED, reason="the 'baselines' extra is not installed")
def test_a_tiny_ppo_baseline_runs_through_the_study_code_and_writes_its_rows(tmp_path):
    out = tmp_path / "study"
    code = main(
        [
            "reproduce",
            "--agents",
            "DA robust",
            "--baselines",
            "--trials",
            "12",
            "--runs",
            "1",
            "--size",
            "6",
            "--mines",
            "2",
            "--max-steps",
            "20",
            "--evaluation-episodes",
            "5",
            "--out",
            str(out),
            "--quiet",
        ]
    )
    assert code == 0
    text = (out / "summary.md").read_text()
    for label in ("PPO", "DQN", "MaskablePPO", "scripted rule"):
        assert f"| {label} |" in text
    summary = json.loads((out / "ppo" / "summary.json").read_text())
    assert len(summary["greedy_per_run"]) == 1 and summary["late_nodes_per_run"][0] > 1000  # policy parameters
    trials = (out / "ppo" / "trials.csv").read_text().splitlines()
    assert len(trials) == 1 + 12


def test_without_the_extra_the_baselines_say_how_to_install_and_exit_2(tmp_path, capsys, monkeypatch):
    import builtins

    real = builtins.__import__

    def no_sb3(name, *args, **kwargs):
        if name.startswith(("stable_baselines3", "sb3_contrib")):
            raise ImportError(name)
        return real(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_sb3)
    assert main(["reproduce", "--baselines", "--trials", "5", "--out", str(tmp_path / "x"), "--quiet"]) == 2
    assert "pip install '.[baselines]'" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_the_scripted_rule_reaches_the_target_on_nearly_every_field():
    """Follow the bearing, skip masked moves, never step toward a reading of 1: an upper reference."""
    result = greedy_evaluation(ScriptedAgent(13), ExperimentConfig(agent="scripted", env=EnvConfig()), 300, 5)
    assert result["success"] >= 0.97 and result["explored"] == 0


def test_the_scripted_rule_steers_along_the_ray_of_the_move_it_picks():
    """Under steering the rule answers move m as the turn of (m - 2) x 45 degrees: [0, 1] scale m / 4."""
    state = np.zeros(13)
    state[5 + 2] = 1.0  # the target at +90 degrees (octant 2)
    assert ScriptedAgent(13).act(state) == 4
    np.testing.assert_allclose(ScriptedAgent(13, steering=True).act(state), [1.0])
    state[4] = 1.0  # a mine adjacent on the +90 ray: the rule turns +45 instead
    np.testing.assert_allclose(ScriptedAgent(13, steering=True).act(state), [0.75])


def test_the_scripted_rule_drives_the_continuous_world_with_the_steering_action(tmp_path):
    """The rule in MinefieldContinuous-v0, trained by the lab's loop and measured greedily: it reaches most targets."""
    out = tmp_path / "rule"
    args = ["train", "--agent", "scripted", "--env", "continuous", "--trials", "60", "--evaluation-episodes", "60"]
    assert main([*args, "--out", str(out), "--quiet"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["config"]["env"]["kind"] == "continuous" and summary["config"]["agent"] == "scripted"
    assert summary["greedy"]["success"]["mean"] >= 0.7  # 88% over 900 fields when measured apart


def test_the_scripted_rule_reads_every_bearing_of_the_continuous_world():
    """The target at k x 45 degrees in the octant, fine (16 sectors) and (sin, cos) encodings: the same move."""
    sonar = [0.2, 1.0, 0.3, 0.2, 0.2]  # a mine adjacent on the -45 degree ray
    for k in range(8):
        angle = k * np.pi / 4
        octant, fine = np.eye(8)[k], np.eye(16)[2 * k]
        sin_cos = [(1 + np.sin(angle)) / 2, (1 + np.cos(angle)) / 2]
        moves = {
            ScriptedAgent(len(sonar) + len(bearing), bearing=name).act(np.array(sonar + list(bearing)))
            for name, bearing in (("octant", octant), ("fine", fine), ("continuous", sin_cos))
        }
        assert len(moves) == 1 and moves != {1}


@pytest.mark.slow
@pytest.mark.skipif(not baselines_installed() and not REQUIRED, reason="the 'baselines' extra is not installed")
def test_ppo_trains_on_continuous_steering_and_leaves_no_log_folder_behind(tmp_path, monkeypatch):
    """PPO with the Box action of MinefieldContinuous-v0; Stable-Baselines3 would make a log folder per run in
    the temp folder unless given a logger of its own."""
    import tempfile

    temp = tmp_path / "temp"
    temp.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(temp))
    out = tmp_path / "ppo"
    args = ["train", "--agent", "ppo", "--env", "continuous", "--trials", "6", "--size", "6", "--mines", "2"]
    assert main([*args, "--evaluation-episodes", "3", "--out", str(out), "--quiet"]) == 0
    assert len((out / "trials.csv").read_text().splitlines()) == 1 + 6
    assert list(temp.iterdir()) == []


@pytest.mark.slow
@pytest.mark.skipif(not baselines_installed() and not REQUIRED, reason="the 'baselines' extra is not installed")
def test_recurrent_ppo_carries_its_memory_within_an_episode_and_starts_each_episode_afresh(tmp_path):
    """The learned-memory anchor (an LSTM policy): the lab trains it, and its greedy episodes thread the LSTM state
    from step to step and clear it when an episode starts (the episode loop's begin_episode)."""
    from physics_minefield.lab.baselines import train_deep
    from physics_minefield.lab.config import ExperimentConfig
    from physics_minefield.lab.env_config import EnvConfig
    from physics_minefield.lab.trials import greedy_evaluation

    config = ExperimentConfig(agent="recurrent-ppo", trials=3, evaluation_episodes=2, env=EnvConfig(size=6, n_mines=2))
    records, agent = train_deep(config, 0, 0)
    assert len(records) == 3 and agent.recurrent
    seen = []
    original = agent.model.predict

    def predict(observation, state=None, episode_start=None, deterministic=False):
        seen.append((state is None, bool(episode_start[0])))
        return original(observation, state=state, episode_start=episode_start, deterministic=deterministic)

    agent.model.predict = predict
    greedy_evaluation(agent, config, 2, seed=0)
    starts = [i for i, (_, start) in enumerate(seen) if start]
    assert len(starts) == 2 and starts[0] == 0  # one fresh start per episode
    assert all(empty for empty, start in seen if start) and not any(empty for empty, start in seen if not start)


@pytest.mark.slow
@pytest.mark.skipif(not baselines_installed() and not REQUIRED, reason="the 'baselines' extra is not installed")
def test_a_deep_baseline_on_a_vector_of_environments_keeps_its_episode_budget_and_is_reproducible():
    """``n_envs=3``: three seeded copies step together; exactly the budget's episodes are recorded, each with its
    own return and steps, and the same seed gives the same records."""
    from physics_minefield.lab.baselines import train_deep

    env = EnvConfig(size=6, n_mines=2, max_steps=12)
    config = ExperimentConfig(agent="ppo", trials=20, evaluation_episodes=0, env=env, params={"n_envs": 3})
    records, _ = train_deep(config, 0, 7)
    again, _ = train_deep(config, 0, 7)
    assert [r["trial"] for r in records] == list(range(1, 21))
    assert [(r["outcome"], r["steps"]) for r in records] == [(r["outcome"], r["steps"]) for r in again]
    assert all(1 <= r["steps"] <= 12 for r in records)
    single, _ = train_deep(ExperimentConfig(agent="ppo", trials=20, evaluation_episodes=0, env=env), 0, 7)
    assert [r["steps"] for r in single] != [r["steps"] for r in records]  # three fields at once, not one


@pytest.mark.parametrize(
    ("agent", "params", "words"),
    [
        ("ppo", {"n_envs": 0}, "n_envs=0"),
        ("ppo", {"n_envs": 2, "learning_rate": 0.1}, "the deep baselines take only n_envs"),
        ("scripted", {"n_envs": 2}, "the rule takes none"),
    ],
)
def test_the_baselines_take_only_the_number_of_environments(agent, params, words):
    from falcon_core import ParameterError

    with pytest.raises(ParameterError, match=words):
        ExperimentConfig(agent=agent, params=params)


@pytest.mark.slow
@pytest.mark.skipif(not baselines_installed() and not REQUIRED, reason="the 'baselines' extra is not installed")
def test_the_number_of_environments_reaches_a_deep_baseline_from_the_command_line_and_is_recorded(tmp_path):
    out = tmp_path / "ppo"
    args = ["train", "--agent", "ppo", "--param", "n_envs=2", "--trials", "4", "--size", "6", "--mines", "2"]
    assert main([*args, "--evaluation-episodes", "0", "--out", str(out), "--quiet"]) == 0
    assert json.loads((out / "config.json").read_text())["config"]["params"] == {"n_envs": 2}
    assert len((out / "trials.csv").read_text().splitlines()) == 1 + 4
