"""The command line as a new user meets it: bad input refused in one line, options that would do nothing
refused, files named as asked, agents of the other world refused. Each test failed before its fix."""

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
from helpers.commands import TINY, run_main

from physics_minefield.errors import MinefieldError
from physics_minefield.lab.executors import ClusterError, Execution, Executor
from physics_minefield.lab.run import execute_run
from physics_minefield.noise import parse_noise


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    """A DA agent and a steering agent trained a few trials by the lab, with their recorded worlds."""
    root = tmp_path_factory.mktemp("saved")
    for name, world in (("grid", []), ("steer", ["--env", "continuous"])):
        args = ["train", "--trials", "20", "--evaluation-episodes", "0", "--out", str(root / name), *TINY, *world]
        assert run_main(args) == 0
    return root


def test_a_descending_seed_group_range_is_refused(capsys):
    assert run_main(["train", "--seed-groups", "1,5-2", "--out", "x", *TINY]) == 2
    assert "'5-2' runs downward" in capsys.readouterr().err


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


def test_a_noise_sweep_level_error_names_a_readable_range(tmp_path, capsys):
    args = ["noise-sweep", "--levels", "0,inf", "--runs", "1", "--trials", "5", "--out", str(tmp_path / "s"), *TINY]
    assert run_main(args) == 2
    err = capsys.readouterr().err
    assert "None" not in err and "finite values >= 0.0" in err


def test_test_episodes_is_refused_where_it_has_no_effect(tmp_path, capsys):
    args = ["noise-sweep", "--test-episodes", "50", "--runs", "1", "--trials", "5", "--out", str(tmp_path / "s")]
    assert run_main(args + TINY) == 2
    assert "test_episodes=50 is not allowed with protocol='train-noisy'" in capsys.readouterr().err


@pytest.mark.slow
@pytest.mark.parametrize(
    "option", [["--trials", "50"], ["--preset", "noisy"], ["--rho", "0.3,0.2,0.5"], ["--epsilon-start", "0.1"]]
)
def test_options_of_training_are_refused_with_a_saved_agent(saved, tmp_path, capsys, option):
    agent = str(saved / "grid" / "agent-run0.npz")
    assert run_main(["video", "--agent", agent, "--episodes", "1", "--out", str(tmp_path / "v.mp4"), *option]) == 2
    assert f"{option[0]} has no effect with a saved agent" in capsys.readouterr().err
    assert not (tmp_path / "v.mp4").exists()


def test_a_saved_agent_is_recorded_in_its_own_world_and_refused_in_the_other(saved, tmp_path, capsys):
    steering = str(saved / "steer" / "agent-run0.npz")
    assert run_main(["video", "--agent", steering, "--episodes", "1", "--quiet", "--out", str(tmp_path / "a.mp4")]) == 0
    assert (tmp_path / "a.mp4").stat().st_size > 0  # recorded in the continuous world it records
    grid = str(saved / "grid" / "agent-run0.npz")
    args = ["video", "--agent", grid, "--env", "continuous", "--episodes", "1", "--out", str(tmp_path / "b.mp4")]
    assert run_main(args) == 2
    assert "chooses among discrete moves" in capsys.readouterr().err
    assert run_main(["explain", steering, "--env", "discrete", "--out", str(tmp_path / "e")]) == 2
    assert "was trained in the continuous world" in capsys.readouterr().err


@pytest.mark.slow
def test_explain_reads_the_field_size_from_the_agent_and_refuses_what_changes_nothing(saved, tmp_path, capsys):
    grid = str(saved / "grid" / "agent-run0.npz")
    assert run_main(["explain", grid, "--out", str(tmp_path / "ok")]) == 0  # trained on 6 cells: read as such
    assert run_main(["explain", grid, "--size", "8", "--out", str(tmp_path / "e")]) == 2
    assert "6 cells a side" in capsys.readouterr().err
    assert run_main(["explain", grid, "--mines", "3", "--out", str(tmp_path / "e")]) == 2  # not an option of explain
    assert "unrecognized arguments: --mines" in capsys.readouterr().err


@pytest.mark.parametrize("target", ["/proc/x.mp4", "/proc/x.png"])
def test_an_unwritable_target_is_named_as_asked(target, capsys):
    command = ["snapshot", "--out", target] if target.endswith(".png") else ["video", "--out", target]
    if command[0] == "video":
        command += ["--trials", "5", "--episodes", "1", "--quiet"]
    assert run_main(command) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"could not write {target}" in err[0] and "/proc/." not in err[0]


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


@pytest.mark.slow
def test_a_full_disk_loses_no_run_file_silently(tmp_path, capsys):
    """A file-size limit stands in for a full disk: every write past it fails, as ENOSPC would."""
    import resource
    import signal
    import subprocess
    import sys

    code = (
        "import resource, signal, sys\n"
        "signal.signal(signal.SIGXFSZ, signal.SIG_IGN)\n"
        "resource.setrlimit(resource.RLIMIT_FSIZE, (20000, 20000))\n"
        "from physics_minefield.lab.cli import main\n"
        "sys.exit(main(sys.argv[1:]))\n"
    )
    del resource, signal
    out = tmp_path / "full"
    args = ["train", "--trials", "1000", "--evaluation-episodes", "0", "--out", str(out), *TINY]
    run = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, timeout=300)
    assert run.returncode == 2
    err = run.stderr.strip().splitlines()
    assert len(err) == 1 and "could not write" in err[0] and str(out) in err[0]
    leftovers = [p.name for p in out.rglob("*") if p.is_file() and p.name.startswith(".") and "lock" not in p.name]
    assert leftovers == []
    if (out / "runs").exists():
        assert not list((out / "runs").glob("run*.csv"))  # nothing partial under a finished name
    config = json.loads((out / "config.json").read_text())
    assert config["config"]["trials"] == 1000
    assert os.path.getsize(out / "config.json") > 0


def test_every_continuous_world_field_is_an_option(tmp_path):
    """Fields reachable only through TOML before: generated from EnvConfig, parsed by their own types."""
    out = tmp_path / "c"
    args = ["train", "--env", "continuous", "--speed", "2", "--substeps", "16", "--decision-seconds", "0.5"]
    args += ["--speed-control", "true", "--sonar-range", "8", "--target-radius", "0.6", "--min-speed", "0.5"]
    assert run_main([*args, "--trials", "3", "--evaluation-episodes", "0", "--out", str(out), *TINY]) == 0
    env = json.loads((out / "config.json").read_text())["config"]["env"]
    assert (env["speed"], env["substeps"], env["decision_seconds"], env["speed_control"]) == (2.0, 16, 0.5, True)
    assert (env["sonar_range"], env["target_radius"], env["min_speed"]) == (8.0, 0.6, 0.5)
    assert run_main(["train", "--speed-control", "maybe", "--out", str(tmp_path / "x"), *TINY]) == 2


@pytest.mark.slow
def test_explain_tells_what_learning_did_to_each_inserted_rule(tmp_path, capsys):
    rules = Path(__file__).resolve().parents[2] / "examples" / "minefield_rules.toml"
    out = tmp_path / "from-rules"
    args = ["train", "--rules", str(rules), "--trials", "60", "--evaluation-episodes", "0", "--quiet"]
    assert run_main([*args, "--out", str(out)]) == 0
    capsys.readouterr()
    assert run_main(["explain", str(out / "agent-run0.npz"), "--out", str(tmp_path / "e")]) == 0
    head = capsys.readouterr().out.splitlines()[0]
    counts = dict((w, int(n)) for n, w in re.findall(r"(\d+) (unchanged|refined|abandoned)", head))
    assert head.startswith("inserted rules:") and sum(counts.values()) == 9  # the nine rules of the file
    report = (tmp_path / "e" / "rules.md").read_text()
    assert "## The 9 inserted rules" in report and report.count("| refined |") == counts["refined"]


@pytest.mark.slow
def test_explain_tells_which_inserted_rules_are_still_held(tmp_path, capsys):
    rules = Path(__file__).resolve().parents[2] / "examples" / "minefield_rules.toml"
    out = tmp_path / "held"
    args = ["train", "--rules", str(rules), "--preset", "knowledge", "--trials", "60", "--evaluation-episodes", "0"]
    assert run_main([*args, "--quiet", "--out", str(out)]) == 0
    from falcon_core import load_agent

    held = load_agent(out / "agent-run0.npz").art.held[:9]
    assert run_main(["explain", str(out / "agent-run0.npz"), "--out", str(tmp_path / "e")]) == 0
    report = (tmp_path / "e" / "rules.md").read_text()
    rows = [line for line in report.splitlines() if re.match(r"\| \d+ \| \d+ \| \w+ \| (held|released) \|", line)]
    assert len(rows) == 9 and [row.split(" | ")[3] == "held" for row in rows] == held.tolist()


def test_every_tuner_setting_is_an_option_with_the_settings_default():
    """The tune command's search options are generated from TuneSettings: each field, its default, --no-prune."""
    import dataclasses

    from physics_minefield.lab.cli import parser
    from physics_minefield.lab.tune import TuneSettings

    defaults = parser().parse_args(["tune", "--out", "x"])
    fields = {f.name: f.default for f in dataclasses.fields(TuneSettings)}
    assert {name: getattr(defaults, name) for name in fields} == fields
    given = parser().parse_args(["tune", "--out", "x", "--no-prune", "--n-trials", "7", "--held-out-runs", "3"])
    settings = TuneSettings(**{name: getattr(given, name) for name in fields})
    assert (settings.prune, settings.n_trials, settings.held_out_runs, settings.study_name) == (
        False,
        7,
        3,
        "minefield-tune",
    )


@pytest.mark.slow
def test_the_command_line_starts_without_scipy_matplotlib_or_torch():
    """``minefield --help`` loads only what the options need: the statistics, the plots and the baselines are
    imported where a command uses them."""
    code = (
        "import sys, contextlib, io\n"
        "from physics_minefield.lab.cli import main\n"
        "with contextlib.redirect_stdout(io.StringIO()):\n"
        "    try:\n        main(['--help'])\n    except SystemExit:\n        pass\n"
        "print(sorted(m for m in ('scipy', 'matplotlib', 'torch', 'optuna', 'cv2') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
