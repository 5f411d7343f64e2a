"""The command line and the lab as a new user meets them: every bad input refused in one line with nothing left
behind, every file checked before it counts, interrupted videos cleaned up, and a page for every train folder.
Each test failed before its fix."""

import importlib.util
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from helpers.commands import TINY, run_main

from falcon_core import ParameterError
from physics_minefield.lab import storage
from physics_minefield.lab.config import EnvConfig, ExperimentConfig
from physics_minefield.lab.executors import Execution
from physics_minefield.lab.experiments import run_experiment
from physics_minefield.lab.report import distribution, row
from physics_minefield.lab.results import finished_runs
from render.errors import RenderError
from render.video import VideoWriter

ROOT = Path(__file__).resolve().parents[2]
FAST = ["--trials", "3", "--evaluation-episodes", "0", *TINY]
VIDEO_FAST = ["--trials", "3", *TINY]
QUIET = Execution(progress=False)


def one_line_refusal(capsys, words: str) -> None:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0], err


def test_a_truncated_agent_archive_is_not_a_finished_run(tmp_path):
    config = ExperimentConfig(agent="da", trials=5, runs=2, evaluation_episodes=0, env=EnvConfig(size=6, n_mines=2))
    run_experiment(config, tmp_path, QUIET)
    agent = tmp_path / "agent-run1.npz"
    agent.write_bytes(agent.read_bytes()[:500])
    assert finished_runs(tmp_path, config) == [0]
    run_experiment(config, tmp_path, QUIET)  # the damaged run is run again, and its agent loads
    assert finished_runs(tmp_path, config) == [0, 1]


def test_the_source_hash_covers_sources_and_not_build_outputs(tmp_path, monkeypatch):
    """A rebuild (a reinstall with an extra) changes the compiled modules, not the sources: the same hash, so its
    results resume; an edit of a Cython declaration file changes it."""
    package = tmp_path / "made_here"
    package.mkdir()
    (package / "__init__.py").write_text("")
    (package / "_kernel.pxd").write_text("cdef int n\n")
    module = package / "_kernel.cpython-311-x86_64-linux-gnu.so"
    module.write_bytes(b"compiled once")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(storage, "SOURCE_PACKAGES", ("made_here",))
    before = storage.source.__wrapped__()["sha256"]
    module.write_bytes(b"compiled again")
    (package / "_kernel.c").write_text("/* generated again */")
    assert storage.source.__wrapped__()["sha256"] == before
    (package / "_kernel.pxd").write_text("cdef int m\n")
    assert storage.source.__wrapped__()["sha256"] != before


@pytest.mark.parametrize(
    "args, words",
    [
        (["train", "--sonar-filter", "3"], "sonar_filter=3 has no effect without sonar noise"),
        (["train", "--out", ""], "argument --out: '' is not allowed"),
        (["video", "--compare", "da,ae", "--tile", "2,2"], "--tile 2,2 has no effect with --compare"),
        (["video", "--tile", "3,3", "--episodes", "2"], "tiles would show 7 black"),
        (["noise-sweep", "--levels", "0.5,0.5", "--agents", "da"], "a level is given twice"),
        (["tune", "--storage", "bogus://x", "--space", "containment=0.9:0.99", "--n-trials", "1"], "storage="),
    ],
    ids=["filter-without-noise", "empty-out", "compare-tile", "black-tiles", "repeated-level", "bad-storage"],
)
def test_an_option_that_would_do_nothing_or_break_is_refused_before_anything_is_written(tmp_path, capsys, args, words):
    out = tmp_path / ("v.mp4" if args[0] == "video" else "out")
    command = [*args] if "--out" in args else [*args, "--out", str(out)]
    assert run_main([*command, *(VIDEO_FAST if args[0] == "video" else FAST)]) == 2
    one_line_refusal(capsys, words)
    assert not out.exists()


def test_px_is_named_as_the_option(tmp_path, capsys):
    assert run_main(["video", "--px", "10", "--out", str(tmp_path / "v.mp4"), *VIDEO_FAST]) == 2
    one_line_refusal(capsys, "argument --px: 10 is not allowed: expected an even number of pixels")


def test_explain_offers_no_option_that_changes_nothing(capsys):
    assert run_main(["explain", "--help"]) == 0
    assert "--mines" not in capsys.readouterr().out


@pytest.mark.parametrize(
    "text, words",
    [
        (b"rules = 5\n", "rules=5 is not allowed"),
        (b"trials = 5\n# \xff\xfe\n", "not UTF-8"),
        (b"noise = 0.5\n", "unknown configuration key 'noise'"),
        (b"[env]\nnoise = 0.5\n", "noise=0.5 is not allowed"),
        (b'[env]\nkind = "continuous"\nspeed_control = 1\n', "speed_control=1 is not allowed"),
        (b"[params]\nlearning_rate = true\n", "learning_rate=True is not allowed"),
        (b"[params]\ncomplement_state = [1.9]\n", "complement_state=[1.9] is not allowed"),
    ],
    ids=["rules-int", "not-utf8", "top-level-noise", "noise-number", "speed-int", "rate-bool", "index-float"],
)
def test_a_toml_value_of_the_wrong_type_is_refused_in_one_line(tmp_path, capsys, text, words):
    path = tmp_path / "c.toml"
    path.write_bytes(text)
    assert run_main(["train", "--config", str(path), "--out", str(tmp_path / "out"), *FAST]) == 2
    one_line_refusal(capsys, words)
    assert not (tmp_path / "out").exists()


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


@pytest.mark.slow
def test_a_train_folder_gets_a_page_with_its_runs_curve_rules_and_files(tmp_path, capsys):
    out = tmp_path / "out"
    assert run_main(["train", "--runs", "2", "--out", str(out), "--trials", "40", *TINY]) == 0
    report = (out / "report.md").read_text()
    assert "| 0 |" in report and "| 1 |" in report and "![learning curve](learning_curve.png)" in report
    assert "rules of run 0's agent" in report and (out / "rules" / "rules.md").exists()
    assert all(f"[{name}]({name})" in report for name in ("config.json", "summary.json", "agent-run1.npz"))
    (out / "report.md").unlink()
    (out / "index.html").unlink()
    assert run_main(["report", str(out)]) == 0  # a train folder's page is made again from its results
    page = (out / "index.html").read_text()
    assert "learning_curve.png" in page and "rules/rules.png" in page and "What to try next" in page


def test_a_report_calls_a_deep_baseline_s_size_weights():
    summary = {
        "config": {"agent": "ppo"},
        "late_success_per_run": [0.9],
        "late_nodes_per_run": [9733],
        "trials_to_90_per_run": [None],
        "greedy_per_run": [],
        "late": {"us_agent": {"mean": 800.0}},
    }
    assert "9733, 9733 weights" in row("PPO", "0", distribution([summary]))
    summary["config"]["agent"] = "da"
    assert "| 9733, 9733 |" in row("DA", "0", distribution([summary]))
    from physics_minefield.lab.studies.noise_sweep import _size_label

    assert _size_label(("da", "ppo@map", "scripted")) == "size: nodes, weights"  # the sweep's size axis too


@pytest.mark.slow
def test_the_demo_page_says_what_was_run_and_links_every_file(tmp_path):
    from physics_minefield.lab.demo import demo

    demo(tmp_path, trials=30, episodes=1, progress=False)
    page = (tmp_path / "index.html").read_text()
    assert "16 x 16 cells with 10 mines" in page and "How to read the pictures" in page
    assert "What to try next" in page and "minefield noise-sweep" in page
    for name in ("agent.npz", "trials.csv", "config.json", "episodes.mp4", "learning_curve.png"):
        assert f'href="{name}"' in page, name


@pytest.mark.slow
@pytest.mark.skipif(os.geteuid() != 0 or not shutil.which("mount"), reason="mounting a small file system needs root")
@pytest.mark.parametrize("suffix", [".mp4", ".webm", ".avi"])
def test_a_video_on_a_full_disk_fails_at_the_first_failed_write_and_names_the_reason(tmp_path, suffix):
    disk = tmp_path / "disk"
    disk.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=256k", "tmpfs", str(disk)]).returncode:
        pytest.skip("this machine does not let tests mount a tmpfs")
    try:
        frames = 2000
        written = 0
        with pytest.raises(RenderError, match="no space left on device"):
            with VideoWriter(disk / f"v{suffix}", 30) as writer:
                for _ in range(frames):
                    writer.write(np.random.default_rng(written).integers(0, 255, (128, 128, 3), dtype=np.uint8))
                    written += 1
        assert written < frames  # raised by a write, not after every frame was rendered (OpenCV's silent drops)
        assert list(disk.iterdir()) == []  # no partial file, hidden or not
    finally:
        subprocess.run(["umount", str(disk)])


@pytest.mark.slow
def test_a_webm_prints_nothing_of_the_encoder(tmp_path):
    code = (
        "import numpy as np; from render.video import VideoWriter\n"
        f"with VideoWriter({str(tmp_path / 'v.webm')!r}, 10) as w:\n"
        "    [w.write(np.zeros((64, 64, 3), np.uint8)) for _ in range(5)]\n"
    )
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert run.returncode == 0 and run.stderr == "" and run.stdout == ""


@pytest.mark.slow
def test_sigterm_during_a_video_removes_its_temporary_file_and_says_so(tmp_path):
    out = tmp_path / "v.mp4"
    command = [sys.executable, "-m", "physics_minefield.lab.cli", "video", "--trials", "200", "--episodes", "400"]
    process = subprocess.Popen([*command, "--out", str(out), "--quiet"], stderr=subprocess.PIPE, text=True, cwd=ROOT)
    deadline = time.time() + 120
    while time.time() < deadline and not list(tmp_path.glob(".v.*")):
        time.sleep(0.05)
    assert list(tmp_path.glob(".v.*")), "the video never started"
    process.send_signal(signal.SIGTERM)
    _, err = process.communicate(timeout=60)
    assert process.returncode == 143
    assert err.strip() == f"minefield: stopped; {out} was not written (nothing half-made is left)"
    assert list(tmp_path.iterdir()) == []


def test_a_quick_benchmark_writes_apart_from_the_committed_figures():
    spec = importlib.util.spec_from_file_location("benchmark_run", ROOT / "benchmarks" / "run.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert module.default_out(quick=False) == "benchmarks/results.json"
    assert Path(module.default_out(quick=True)).parent != Path("benchmarks")


@pytest.mark.slow
def test_the_hand_loop_example_without_arguments_prints_its_usage():
    run = subprocess.run([sys.executable, str(ROOT / "examples" / "hand_loop.py")], capture_output=True, text=True)
    assert run.returncode == 1 and run.stderr.startswith("usage: ") and "Traceback" not in run.stderr
