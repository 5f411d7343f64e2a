"""Tests of physics_minefield.lab.results: the results folder, its lock, resume and integrity."""

import json
import multiprocessing
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from helpers.commands import run_main

from falcon_core import ParameterError
from falcon_core.io import WriteError, atomic_write
from physics_minefield.lab.config import ExperimentConfig
from physics_minefield.lab.env_config import EnvConfig
from physics_minefield.lab.experiments import Execution, run_experiment
from physics_minefield.lab.results import ConfigMismatchError, FolderLock, finished_runs
from physics_minefield.lab.storage import source

CONFIG = ExperimentConfig(agent="da", trials=20, runs=2, evaluation_episodes=5, env=EnvConfig(size=6, n_mines=2))


QUIET = Execution(progress=False)


@pytest.fixture()
def finished(tmp_path):
    out = tmp_path / "runs-out"
    run_experiment(CONFIG, out, QUIET)
    return out


@pytest.mark.parametrize(
    "damage",
    ["empty table", "short table", "no evaluation", "broken evaluation", "empty agent"],
)
def test_an_incomplete_run_is_rerun_not_counted_as_finished(finished, damage):
    files = {
        "empty table": ("runs/run1.csv", ""),
        "short table": ("runs/run1.csv", None),
        "no evaluation": ("runs/eval1.json", "delete"),
        "broken evaluation": ("runs/eval1.json", "{"),
        "empty agent": ("agent-run1.npz", ""),
    }
    name, content = files[damage]
    path = finished / name
    if content == "delete":
        path.unlink()
    elif content is None:
        lines = path.read_text().splitlines()
        path.write_text("\n".join(lines[:5]) + "\n")
    else:
        path.write_text(content)
    assert finished_runs(finished, CONFIG) == [0]
    summary = run_experiment(CONFIG, finished, QUIET)  # died with ZeroDivisionError on an empty table
    assert finished_runs(finished, CONFIG) == [0, 1]
    assert len(summary["late_success_per_run"]) == 2
    assert len((finished / "runs" / "run1.csv").read_text().splitlines()) == CONFIG.trials + 1


def test_config_json_records_the_source_that_made_the_results(finished):
    stored = json.loads((finished / "config.json").read_text())
    assert stored["source"]["sha256"] == source()["sha256"]
    assert len(stored["source"]["sha256"]) == 64
    summary = json.loads((finished / "summary.json").read_text())
    assert summary["source"] == stored["source"]


@pytest.mark.parametrize("recorded", [{"sha256": "0" * 64, "git_commit": "abc123def456"}, None])
def test_resuming_into_results_made_by_other_code_is_refused_and_force_starts_over(finished, recorded):
    path = finished / "config.json"
    stored = json.loads(path.read_text())
    if recorded is None:
        del stored["source"]  # a folder made by version 0.2, which kept no provenance
    else:
        stored["source"] = recorded
    path.write_text(json.dumps(stored))
    with pytest.raises(ConfigMismatchError, match="made by other code") as refused:
        run_experiment(CONFIG, finished, QUIET)
    message = str(refused.value)
    assert "\n" not in message and source()["sha256"][:12] in message
    assert ("000000000000" in message) if recorded else ("not recorded" in message)
    assert finished_runs(finished, CONFIG) == [0, 1]  # nothing was touched
    run_experiment(CONFIG, finished, Execution(progress=False, force=True))
    assert json.loads(path.read_text())["source"]["sha256"] == source()["sha256"]


@pytest.mark.parametrize("content", ["{not json", '{"other": 1}', '{"config": {"agent": "da", "mystery": 1}}', ""])
def test_force_never_deletes_results_next_to_a_config_it_cannot_read(finished, content):
    (finished / "config.json").write_text(content)
    for force in (False, True):
        with pytest.raises(ParameterError, match="config.json cannot be read") as refused:
            run_experiment(CONFIG, finished, Execution(progress=False, force=force))
        assert str(finished / "config.json") in str(refused.value)
        assert finished_runs(finished, CONFIG) == [0, 1]
        assert (finished / "config.json").read_text() == content


def _race(folder: str, barrier, wins) -> None:
    try:
        with FolderLock(folder):
            wins.put(os.getpid())
            barrier.wait(timeout=20)  # hold the lock until the other starter has tried
    except ParameterError:
        barrier.wait(timeout=20)


@pytest.mark.slow
def test_two_starters_racing_for_the_lock_always_leave_exactly_one_winner(tmp_path):
    context = multiprocessing.get_context("fork")
    for attempt in range(40):
        folder = tmp_path / f"race{attempt}"
        folder.mkdir()
        barrier, wins = context.Barrier(2), context.Queue()
        starters = [context.Process(target=_race, args=(str(folder), barrier, wins)) for _ in range(2)]
        for starter in starters:
            starter.start()
        for starter in starters:
            starter.join(timeout=30)
            assert starter.exitcode == 0
        winners = []
        while not wins.empty():
            winners.append(wins.get())
        assert len(winners) == 1, f"attempt {attempt}: {len(winners)} holders"
        assert not (folder / FolderLock.NAME).exists()
        assert [p.name for p in folder.iterdir()] == []  # no temporary lock left behind


@pytest.mark.slow
def test_a_lock_held_by_a_live_process_names_the_lock_file_and_how_to_remove_it(tmp_path):
    holder = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        (tmp_path / FolderLock.NAME).write_text(f"{holder.pid}\n")
        with pytest.raises(ParameterError) as refused:
            with FolderLock(tmp_path):
                pass
        message = str(refused.value)
        assert str(tmp_path / FolderLock.NAME) in message and "remove the lock file" in message
    finally:
        holder.kill()
        holder.wait()


@pytest.mark.slow
def test_a_lock_naming_a_live_process_that_is_not_python_is_stale(tmp_path):
    sleeper = subprocess.Popen(["sleep", "60"])
    deadline = time.time() + 10
    while b"sleep" not in Path(f"/proc/{sleeper.pid}/cmdline").read_bytes() and time.time() < deadline:
        time.sleep(0.01)  # /proc shows an empty command line while the exec is under way
    try:
        (tmp_path / FolderLock.NAME).write_text(f"{sleeper.pid}\n")
        with FolderLock(tmp_path):  # blocked for ever before: a reused process id
            assert (tmp_path / FolderLock.NAME).read_text().strip() == str(os.getpid())
    finally:
        sleeper.kill()
        sleeper.wait()


def test_a_lock_that_cannot_be_probed_counts_as_held(tmp_path, monkeypatch):
    (tmp_path / FolderLock.NAME).write_text("12345\n")

    def refuse(pid, signal):
        raise PermissionError("not yours")

    monkeypatch.setattr(os, "kill", refuse)
    with pytest.raises(ParameterError, match="process 12345"):
        with FolderLock(tmp_path):
            pass


def test_a_failed_write_names_the_file_asked_for_and_leaves_nothing(tmp_path):
    def fail(handle):
        handle.write(b"partial")
        raise OSError(28, "No space left on device")

    target = tmp_path / "table.csv"
    with pytest.raises(WriteError, match=f"could not write {target}: No space left on device"):
        atomic_write(target, fail)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_a_second_writer_is_refused_and_a_stale_lock_is_taken_over(tmp_path):
    config = ExperimentConfig(agent="da", trials=5, env=EnvConfig(size=6, n_mines=2))
    out = tmp_path / "run"
    out.mkdir()
    with FolderLock(out):
        holder = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
        try:
            (out / FolderLock.NAME).write_text(f"{holder.pid}\n")
            with pytest.raises(ParameterError, match=f"process {holder.pid}"):
                run_experiment(config, out, Execution(progress=False))
        finally:
            holder.kill()
            holder.wait()
    (out / FolderLock.NAME).write_text("999999999\n")  # a process that does not exist
    run_experiment(config, out, Execution(progress=False))
    assert (out / "summary.json").exists() and not (out / FolderLock.NAME).exists()


def test_config_json_records_the_paper_layout_and_versions(tmp_path):
    config = ExperimentConfig(agent="da", trials=3, env=EnvConfig(size=6, n_mines=2), params={"preset": "paper"})
    run_experiment(config, tmp_path, Execution(progress=False))
    saved = json.loads((tmp_path / "config.json").read_text())
    assert saved["config"]["resolved_params"]["complement_state"] == [0, 1, 2, 3, 4]
    assert saved["versions"]["numpy"] == np.__version__
    assert os.path.exists(tmp_path / "agent-run0.npz")


@pytest.mark.slow
def test_a_run_that_started_from_other_agents_rules_is_not_resumed_as_if_they_were_the_same(tmp_path, capsys):
    """rules_from: the source agents' digest is recorded; changed agents make a resume refuse, naming why."""
    source = tmp_path / "source"
    assert run_main(["train", "--trials", "8", "--size", "8", "--mines", "3", "--quiet", "--out", str(source)]) == 0
    config = tmp_path / "from.toml"
    config.write_text(f'rules_from = "{source}"\n')
    args = ["train", "--config", str(config), "--trials", "8", "--size", "8", "--mines", "3", "--quiet"]
    out = tmp_path / "carried"
    assert run_main([*args, "--out", str(out)]) == 0
    assert json.loads((out / "config.json").read_text())["rules_from_sha256"]
    assert run_main([*args, "--out", str(out)]) == 0  # the same sources: resumed (nothing to do)
    capsys.readouterr()
    retrained = ["train", "--trials", "9", "--size", "8", "--mines", "3", "--quiet", "--force", "--out", str(source)]
    assert run_main(retrained) == 0
    assert run_main([*args, "--out", str(out)]) == 2
    assert "results started from other rules" in capsys.readouterr().err


def test_a_truncated_agent_archive_is_not_a_finished_run(tmp_path):
    config = ExperimentConfig(agent="da", trials=5, runs=2, evaluation_episodes=0, env=EnvConfig(size=6, n_mines=2))
    run_experiment(config, tmp_path, QUIET)
    agent = tmp_path / "agent-run1.npz"
    agent.write_bytes(agent.read_bytes()[:500])
    assert finished_runs(tmp_path, config) == [0]
    run_experiment(config, tmp_path, QUIET)  # the damaged run is run again, and its agent loads
    assert finished_runs(tmp_path, config) == [0, 1]
