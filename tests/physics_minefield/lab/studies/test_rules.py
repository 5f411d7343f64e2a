"""Tests of physics_minefield.lab.studies.rules: the rules study."""

import json
from pathlib import Path

import pytest
from helpers.commands import run_main

RULES = Path(__file__).resolve().parents[4] / "examples" / "minefield_rules.toml"


def test_the_rules_study_runs_its_arms_and_the_round_trip(tmp_path):
    assert (
        run_main(
            [
                "rules-study",
                "--rules",
                str(RULES),
                "--trials",
                "30",
                "--runs",
                "1",
                "--evaluation-episodes",
                "10",
                "--size",
                "8",
                "--mines",
                "3",
                "--out",
                str(tmp_path),
                "--quiet",
            ]
        )
        == 0
    )
    text = (tmp_path / "rules.md").read_text()
    assert "DA + rules, epsilon from 0.1" in text and "Round trip" in text


@pytest.mark.slow
def test_the_rules_study_carries_each_agents_rules_to_other_tasks(tmp_path):
    """--transfer: run r of each task starts from exactly the rules of the DA arm's run r."""
    args = ["rules-study", "--rules", str(RULES), "--trials", "12", "--runs", "2", "--evaluation-episodes", "2"]
    assert run_main([*args, "--size", "8", "--mines", "3", "--transfer", "--out", str(tmp_path), "--quiet"]) == 0
    text = (tmp_path / "rules.md").read_text()
    assert "## Transfer" in text
    for task in ("24 x 24 field, 20 mines", "continuous world, five moves"):
        assert f"| {task}, from scratch | 2 |" in text and f"| {task}, from the DA agents' rules | 2 |" in text
    from falcon_core import load_agent
    from physics_minefield.lab.studies.reproduce import folder_name

    for run in range(2):
        source = load_agent(tmp_path / folder_name("DA") / f"agent-run{run}.npz")
        carried = load_agent(
            tmp_path / folder_name("24 x 24 field, 20 mines, from the DA agents' rules") / f"agent-run{run}.npz"
        )
        assert [n for n, _ in carried.rule_fates()] == list(range(source.n_nodes))  # every rule, in order
        scratch = tmp_path / folder_name("24 x 24 field, 20 mines, from scratch")
        config = json.loads((scratch / "config.json").read_text())
        assert config["config"]["env"]["size"] == 24 and config["config"]["rules_from"] == ""
