"""Tests of physics_minefield.lab.experiments: one run, the executors and run_many."""

import json
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from helpers.commands import TINY, run_main

from falcon_core import ParameterError
from physics_minefield.errors import MinefieldError
from physics_minefield.lab.config import ExperimentConfig
from physics_minefield.lab.env_config import EnvConfig
from physics_minefield.lab.experiments import ClusterError, Execution, Executor, execute_run, run_experiment
from physics_minefield.lab.results import BLOCK_COLUMNS, ConfigMismatchError
from physics_minefield.lab.stats import blocks, interval, normalized_steps, summarize
from physics_minefield.lab.storage import read_csv
from physics_minefield.lab.trials import TRIAL_COLUMNS, run_trials


@pytest.mark.slow
def test_short_da_run_improves_clearly():
    """Fixed seed, 500 trials: the last 100 trials succeed far more often than the first 100."""
    records, agent = run_trials(ExperimentConfig(agent="da", trials=500, seed=0), 0)
    first, last = summarize(records[:100])["success"], summarize(records[-100:])["success"]
    assert last >= first + 0.2
    assert agent.n_nodes > 5


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1])
def test_robust_preset_beats_the_paper_preset(seed):
    """Trials 501-1000 on fixed seeds: the robust preset succeeds clearly more often than the paper one."""
    rates = {}
    for preset in ("paper", "robust"):
        records, _ = run_trials(ExperimentConfig(agent="da", trials=1000, seed=seed, params={"preset": preset}), 0)
        rates[preset] = summarize(records[500:])["success"]
    assert rates["robust"] >= rates["paper"] + 0.08


def trial(outcome, steps, shortest, nodes=3, us=10.0):
    return {
        "outcome": outcome,
        "steps": steps,
        "shortest_distance": shortest,
        "nodes": nodes,
        "us_cycle": us,
        "us_agent": us / 2,
    }


def test_block_arithmetic_on_a_hand_made_table():
    table = [trial("success", 6, 3), trial("mine", 2, 5), trial("success", 4, 4), trial("timeout", 30, 7, nodes=9)]
    # normalized steps is a ratio of sums over successes: (6 + 4) / (3 + 4), not the mean of 2 and 1
    assert normalized_steps(table) == pytest.approx(10 / 7)
    s = summarize(table)
    assert (s["success"], s["mine"], s["timeout"], s["nodes"]) == (0.5, 0.25, 0.25, 9)
    assert s["us_cycle"] == pytest.approx(10.0)
    parts = blocks(table, 3)
    assert [(b["first_trial"], b["last_trial"]) for b in parts] == [(1, 3), (4, 4)]
    assert parts[0]["success"] == pytest.approx(2 / 3)
    stats = interval([0.8, 0.9, 1.0])
    assert stats["mean"] == pytest.approx(0.9) and stats["ci95"] == pytest.approx(4.303 * 0.1 / 3**0.5, rel=1e-4)


@pytest.mark.slow
def test_continuous_world_runs_and_summarises(tmp_path):
    """Straight-line shortest distances are fractional; the summaries must take them as read from CSV."""
    config = ExperimentConfig(agent="da", trials=20, runs=1, env=EnvConfig(kind="continuous", size=8, n_mines=3))
    summary = run_experiment(config, tmp_path, Execution(progress=False))
    trials = read_csv(tmp_path / "trials.csv")
    assert any("." in t["shortest_distance"] for t in trials) and summary["blocks"]


SMALL = ExperimentConfig(agent="da", trials=30, runs=2, seed=3, block=10, env=EnvConfig(size=8, n_mines=4))


@pytest.mark.slow
def test_files_have_the_documented_columns(tmp_path):
    summary = run_experiment(SMALL, tmp_path, Execution(progress=False))
    trials = read_csv(tmp_path / "trials.csv")
    assert tuple(trials[0]) == TRIAL_COLUMNS and len(trials) == 60
    assert tuple(read_csv(tmp_path / "blocks.csv")[0]) == BLOCK_COLUMNS
    config = json.loads((tmp_path / "config.json").read_text())
    assert config["config"] == SMALL.to_dict() and config["versions"]["numpy"]
    on_disk = json.loads((tmp_path / "summary.json").read_text())
    assert on_disk["late_success_per_run"] == summary["late_success_per_run"]
    assert (tmp_path / "agent-run0.npz").exists() and (tmp_path / "agent-run1.npz").exists()


@pytest.mark.slow
def test_resume_skips_finished_runs(tmp_path, capsys):
    run_experiment(SMALL.replace(runs=1), tmp_path, Execution(progress=False))
    first = (tmp_path / "runs" / "run0.csv").read_bytes()
    stamp = (tmp_path / "runs" / "run0.csv").stat().st_mtime_ns
    run_experiment(SMALL, tmp_path, Execution(progress=True))
    assert "runs [0] finished before, skipped" in capsys.readouterr().err
    assert (tmp_path / "runs" / "run0.csv").stat().st_mtime_ns == stamp
    assert (tmp_path / "runs" / "run0.csv").read_bytes() == first
    assert len(read_csv(tmp_path / "trials.csv")) == 60


@pytest.mark.slow
def test_another_configuration_is_refused_unless_forced(tmp_path):
    run_experiment(SMALL.replace(runs=1), tmp_path, Execution(progress=False))
    with pytest.raises(ConfigMismatchError, match="different configuration"):
        run_experiment(SMALL.replace(runs=1, trials=20), tmp_path, Execution(progress=False))
    run_experiment(SMALL.replace(runs=1, trials=20), tmp_path, Execution(force=True, progress=False))
    assert len(read_csv(tmp_path / "trials.csv")) == 20


@pytest.mark.slow
def test_config_records_the_resolved_preset_and_resume_sees_a_changed_one(tmp_path):
    run_experiment(SMALL.replace(runs=1), tmp_path, Execution(progress=False))
    saved = json.loads((tmp_path / "config.json").read_text())
    resolved = saved["config"]["resolved_params"]
    assert resolved["preset"] == "grid" and resolved["verify_margin"] is None and "rho" in resolved
    resolved["verify_margin"] = 0.5  # as if the preset had other values when these runs were made
    (tmp_path / "config.json").write_text(json.dumps(saved))
    with pytest.raises(ConfigMismatchError):
        run_experiment(SMALL.replace(runs=1), tmp_path, Execution(progress=False))


@pytest.mark.slow
def test_results_from_before_a_new_default_field_still_resume(tmp_path):
    run_experiment(SMALL.replace(runs=1), tmp_path, Execution(progress=False))
    saved = json.loads((tmp_path / "config.json").read_text())
    del saved["config"]["env"]["bearing"]  # as written before the field existed
    del saved["config"]["env"]["sonar_filter"]
    del saved["config"]["resolved_params"]["timeout"]  # and before the parameter existed
    (tmp_path / "config.json").write_text(json.dumps(saved))
    run_experiment(SMALL.replace(runs=1), tmp_path, Execution(progress=False))
    saved["config"]["env"]["size"] = 9
    (tmp_path / "config.json").write_text(json.dumps(saved))
    with pytest.raises(ConfigMismatchError):
        run_experiment(SMALL.replace(runs=1), tmp_path, Execution(progress=False))


@pytest.mark.slow
def test_process_pool_and_dask_equal_serial(tmp_path):
    serial = run_experiment(SMALL, tmp_path / "serial", Execution(progress=False))
    pool = run_experiment(SMALL, tmp_path / "pool", Execution(workers=2, progress=False))
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None
    ) as cluster:
        dask = run_experiment(SMALL, tmp_path / "dask", Execution(dask=cluster.scheduler_address, progress=False))

    def outcomes(folder):
        return [(t["run"], t["trial"], t["outcome"], t["steps"], t["nodes"]) for t in read_csv(folder / "trials.csv")]

    assert outcomes(tmp_path / "serial") == outcomes(tmp_path / "pool") == outcomes(tmp_path / "dask")
    assert serial["late_success_per_run"] == pool["late_success_per_run"] == dask["late_success_per_run"]


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"agent": "a2c"}, "agent"),
        ({"trials": 0}, "trials"),
        ({"triasl": 5}, "unknown configuration key"),
        ({"env": {"mine": 3}}, "unknown env key"),
        ({"params": {"rhoo": 1}}, "unknown parameter"),
        ({"agent": "bp", "params": {"preset": "paper"}}, "unknown parameter"),
        ({"env": {"size": 2}}, "size"),
    ],
    ids=["agent", "trials", "typo", "env-typo", "param-typo", "bp-preset", "size"],
)
def test_bad_configurations_name_the_problem(data, message):
    with pytest.raises((ParameterError, MinefieldError), match=message):
        ExperimentConfig.from_dict(data)


def test_a_configuration_is_checked_without_building_any_physics(monkeypatch):
    """EnvConfig makes the environment only to let it check its arguments: no pymunk space is built."""
    import physics_minefield.world as world_module

    built = []
    real = world_module.pymunk.Space
    monkeypatch.setattr(world_module.pymunk, "Space", lambda *a, **k: built.append(1) or real(*a, **k))
    EnvConfig(size=8, n_mines=3)
    EnvConfig(kind="continuous", controller="moves", speed=2.0)
    assert built == []
    with pytest.raises(MinefieldError, match="size"):
        EnvConfig(size=2)
    from physics_minefield import MinefieldEnv

    MinefieldEnv().reset(seed=0)
    assert built == [1]  # the first reset builds it


def test_a_configuration_resolves_its_parameters_once(monkeypatch):
    """The agent is built with, and config.json records, the values resolved when the configuration was made."""
    import physics_minefield.lab.config as config_module
    from physics_minefield.lab.agents import make_agent, make_env

    calls = []
    real = config_module.resolved_params
    monkeypatch.setattr(config_module, "resolved_params", lambda *a: calls.append(a) or real(*a))
    config = ExperimentConfig(params={"preset": "paper"}, env=EnvConfig(size=8, n_mines=3))
    assert len(calls) == 1
    agent = make_agent(config, 0, make_env(config))
    assert config.to_dict()["resolved_params"]["rho"] == [0.25, 0.2, 0.5] == list(agent.params.rho)
    assert len(calls) == 1


@pytest.mark.slow
def test_an_unreachable_dask_scheduler_leaves_nothing_behind(tmp_path):
    pytest.importorskip("distributed")
    out = tmp_path / "run"
    config = ExperimentConfig(agent="da", trials=5, env=EnvConfig(size=6, n_mines=2))
    with pytest.raises(ParameterError, match="cannot reach a Dask scheduler"):
        run_experiment(config, out, Execution(dask="tcp://127.0.0.1:1", progress=False))
    assert not (out / "config.json").exists()


def children(pid: int) -> list[int]:
    found = []
    for status in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = status.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            found.append(int(status.parent.name))
    return found


def alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.slow
def test_interrupting_a_two_worker_run_keeps_finished_runs_and_leaves_no_worker(tmp_path):
    """Ctrl-C: queued runs cancelled at once, finished runs on disk, workers gone, exit 130; a rerun completes."""
    out = tmp_path / "run"
    command = [sys.executable, "-m", "physics_minefield.lab.cli", "train", "--trials", "1500", "--runs", "6"]
    command += ["--workers", "2", "--size", "8", "--mines", "3", "--out", str(out), "--quiet"]
    # Ctrl-C as a shell delivers it: the default disposition (a process that inherits SIGINT ignored from its
    # parent never raises KeyboardInterrupt, whatever this package does)
    process = subprocess.Popen(
        command, stderr=subprocess.PIPE, text=True, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL)
    )
    deadline = time.time() + 120
    while time.time() < deadline and len(list((out / "runs").glob("run*.csv"))) < 2:
        time.sleep(0.05)
    workers = children(process.pid)
    assert workers, "no worker processes were started"
    process.send_signal(signal.SIGINT)
    start = time.time()
    _, err = process.communicate(timeout=60)
    assert time.time() - start < 10
    assert process.returncode == 130
    assert "stopped; the runs that had finished are kept" in err and "Traceback" not in err
    kept = sorted(int(p.stem[3:]) for p in (out / "runs").glob("run*.csv"))
    assert 2 <= len(kept) < 6
    assert all((out / f"agent-run{r}.npz").exists() for r in kept)
    time.sleep(1.0)
    assert not [pid for pid in workers if alive(pid)]
    assert subprocess.run(command, capture_output=True, text=True, timeout=300).returncode == 0
    assert len(list((out / "runs").glob("run*.csv"))) == 6


@pytest.mark.slow
def test_a_worker_exits_when_its_parent_dies():
    code = textwrap.dedent(
        """
        import os, time
        from physics_minefield.lab.experiments import _watch_parent
        parent = os.getppid()
        _watch_parent(parent)
        os.kill(parent, 9)
        time.sleep(30)
        print("still here")
        """
    )
    launcher = subprocess.Popen(
        [
            sys.executable,
            "-c",
            f"import subprocess, sys; subprocess.Popen([sys.executable, '-c', {code!r}]); import time; time.sleep(30)",
        ],
    )
    start = time.time()
    launcher.wait(timeout=20)
    assert time.time() - start < 10


def test_a_dask_address_that_is_not_one_is_refused_in_one_line(tmp_path, capsys):
    pytest.importorskip("distributed")
    assert run_main(["train", "--dask", "not-an-address", "--trials", "5", "--out", str(tmp_path / "d"), *TINY]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "tcp://HOST:8786" in err[0]
    assert not (tmp_path / "d").exists()


class _LostFuture:
    """A Dask future whose scheduler went away (what a killed scheduler leaves the client with)."""

    status = "cancelled"

    def done(self) -> bool:
        return True

    def result(self) -> None:
        raise RuntimeError("FutureCancelledError")


def test_a_cluster_lost_mid_run_is_one_error_not_a_traceback(monkeypatch):
    distributed = pytest.importorskip("distributed")
    executor = Executor(Execution(dask="tcp://127.0.0.1:1", progress=False))
    executor.client = type("Client", (), {"submit": lambda self, *a, **k: _LostFuture(), "cancel": lambda *a: None})()
    monkeypatch.setattr(distributed, "as_completed", lambda futures: iter(futures))
    with pytest.raises(ClusterError, match="the cluster stopped answering.*run the same command again"):
        list(executor.map(execute_run, [("x", ({}, 0))]))


FAST = ["--trials", "3", "--evaluation-episodes", "0", *TINY]


def one_line_refusal(capsys, words: str) -> None:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0], err


def test_a_missing_source_of_rules_leaves_no_folder(tmp_path, capsys):
    path = tmp_path / "c.toml"
    path.write_text(f'rules_from = "{tmp_path / "nowhere"}"\n')
    assert run_main(["train", "--config", str(path), "--out", str(tmp_path / "out"), *FAST]) == 2
    one_line_refusal(capsys, "holds no agent-run0.npz")
    assert not (tmp_path / "out").exists()


def test_a_baseline_without_its_extra_leaves_no_folder(tmp_path, capsys, monkeypatch):
    from physics_minefield.lab import baselines

    def missing() -> None:
        raise ParameterError(baselines.INSTALL)

    monkeypatch.setattr(baselines, "require_baselines", missing)
    assert run_main(["train", "--agent", "ppo", "--out", str(tmp_path / "out"), *FAST]) == 2
    one_line_refusal(capsys, "'baselines' extra")
    assert not (tmp_path / "out").exists()
