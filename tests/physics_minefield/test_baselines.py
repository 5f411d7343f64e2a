"""The modern baselines through the same study code as the ART agents, and the scripted rule."""

import json
import os

import pytest

from physics_minefield.lab.baselines import ScriptedAgent
from physics_minefield.lab.cli import main
from physics_minefield.lab.config import EnvConfig, ExperimentConfig
from physics_minefield.lab.evaluation import greedy_evaluation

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
    if REQUIRED:
        assert baselines_installed()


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
