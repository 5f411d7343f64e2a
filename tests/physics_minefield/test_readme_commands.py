"""Every command of the commands table (docs/reference/commands.md, linked from the README) runs, in order, at tiny
sizes (the options that set the size are added)."""

import os
import re
import shutil
from pathlib import Path

import pytest

from physics_minefield.lab.cli import main

ROOT = Path(__file__).resolve().parents[2]
COMMANDS = [
    line.split()[1:]
    for line in re.findall(
        r"^\| `(minefield [^`]*)` \|", (ROOT / "docs" / "reference" / "commands.md").read_text(), re.M
    )
]
TINY = {  # options added to each command so that it finishes in seconds
    "train": ["--trials", "12", "--runs", "1", "--size", "6", "--mines", "2", "--evaluation-episodes", "3"],
    "reproduce": ["--trials", "12", "--runs", "1", "--size", "6", "--mines", "2", "--evaluation-episodes", "3"],
    "ablation": ["--trials", "6", "--runs", "1", "--size", "6", "--mines", "2", "--evaluation-episodes", "2"],
    "noise-sweep": [
        "--trials",
        "8",
        "--runs",
        "1",
        "--size",
        "6",
        "--mines",
        "2",
        "--evaluation-episodes",
        "2",
    ],
    "continuous": ["--trials", "6", "--runs", "1", "--size", "6", "--mines", "2", "--evaluation-episodes", "2"],
    "video": ["--trials", "8", "--px", "64", "--size", "6", "--mines", "2"],
    "rules-study": ["--trials", "12", "--runs", "1", "--evaluation-episodes", "3"],
    "demo": ["--trials", "20", "--episodes", "1"],
    "snapshot": ["--px", "64"],
    "tune": [
        *("--trials", "20", "--runs", "1", "--size", "6", "--mines", "2", "--evaluation-episodes", "2"),
        *("--n-trials", "2", "--seed-groups", "1-1"),
    ],
    "report": [],
    "explain": [],
}


def test_the_readme_lists_every_command():
    assert {c[0] for c in COMMANDS} == set(TINY)


@pytest.mark.slow
def test_every_readme_command_runs(tmp_path, monkeypatch):
    shutil.copytree(ROOT / "examples", tmp_path / "examples")
    monkeypatch.chdir(tmp_path)
    for words in COMMANDS:
        args = [w for w in words if w != "..."]
        if "--baselines" in args:
            pytest.importorskip("stable_baselines3")
        quiet = [] if args[0] in ("explain", "snapshot", "report") else ["--quiet"]
        assert main([*args, *TINY[args[0]], *quiet]) == 0, " ".join(args)
    assert (tmp_path / "runs" / "da" / "summary.json").exists()
    assert (tmp_path / "episodes.mp4").stat().st_size > 0 and (tmp_path / "field.png").exists()
    assert (tmp_path / "explain" / "rules.md").exists() and (tmp_path / "runs" / "rules" / "rules.md").exists()
    assert os.path.exists(tmp_path / "minefield-demo" / "episodes.mp4")
    assert (tmp_path / "runs" / "tune" / "best.toml").exists() and (tmp_path / "runs" / "paper" / "index.html").exists()
