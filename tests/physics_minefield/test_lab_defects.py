"""Defects of the lab and the command line found by using them as a new user would."""

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from helpers.commands import TINY, run_main

from falcon_core import ParameterError, TDFalcon
from physics_minefield.lab.config import EnvConfig, ExperimentConfig
from physics_minefield.lab.executors import Execution
from physics_minefield.lab.experiments import run_experiment
from physics_minefield.lab.recording import play_episode, snapshot
from physics_minefield.lab.results import FolderLock
from render.scene import Ray, Scene, interpolate


@pytest.mark.parametrize("agent", ["bp", "ae"])
def test_an_agent_that_cannot_drive_the_continuous_world_is_refused_before_anything_is_written(tmp_path, agent, capsys):
    out = tmp_path / "run"
    assert run_main(["train", "--env", "continuous", "--agent", agent, "--out", str(out), *TINY]) == 2
    assert "not allowed" in capsys.readouterr().err
    assert not out.exists()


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


@pytest.mark.slow
def test_an_unreachable_dask_scheduler_leaves_nothing_behind(tmp_path):
    pytest.importorskip("distributed")
    out = tmp_path / "run"
    config = ExperimentConfig(agent="da", trials=5, env=EnvConfig(size=6, n_mines=2))
    with pytest.raises(ParameterError, match="cannot reach a Dask scheduler"):
        run_experiment(config, out, Execution(dask="tcp://127.0.0.1:1", progress=False))
    assert not (out / "config.json").exists()


@pytest.mark.slow
def test_interrupting_a_two_worker_run_keeps_finished_runs_and_leaves_no_worker(tmp_path):
    """Ctrl-C: queued runs cancelled at once, finished runs on disk, workers gone, exit 130; a rerun completes."""
    out = tmp_path / "run"
    command = [sys.executable, "-m", "physics_minefield.lab.cli", "train", "--trials", "1500", "--runs", "12"]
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
    assert 2 <= len(kept) < 12
    assert all((out / f"agent-run{r}.npz").exists() for r in kept)
    time.sleep(1.0)
    assert not [pid for pid in workers if alive(pid)]
    assert subprocess.run(command, capture_output=True, text=True, timeout=300).returncode == 0
    assert len(list((out / "runs").glob("run*.csv"))) == 12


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
def test_a_worker_exits_when_its_parent_dies():
    code = textwrap.dedent(
        """
        import os, time
        from physics_minefield.lab.executors import _watch_parent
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


def test_every_subcommand_help_states_its_real_defaults(capsys):
    expected = {
        "train": "(default 1)",
        "reproduce": "(default 10)",
        "ablation": "(default 10)",
        "noise-sweep": "(default 5)",
    }
    for command, runs in expected.items():
        assert run_main([command, "--help"]) == 0
        text = capsys.readouterr().out
        assert runs in text.split("--runs", 1)[1].split("\n--")[0]
    assert run_main(["demo", "--help"]) == 0 and "main job" in capsys.readouterr().out
    assert run_main(["snapshot", "--help"]) == 0
    text = capsys.readouterr().out
    assert "--preset" not in text and "--trials" not in text and "--workers" not in text
    assert run_main(["noise-sweep", "--help"]) == 0 and "--noise " not in capsys.readouterr().out
    assert run_main(["video", "--help"]) == 0 and "--train-trials" not in capsys.readouterr().out
    assert run_main(["--help"]) == 0 and "``" not in capsys.readouterr().out
    assert run_main(["--version"]) == 0 and capsys.readouterr().out.startswith("minefield ")


@pytest.mark.parametrize("option", ["--preset", "--rho", "--param"])
@pytest.mark.parametrize("command", ["reproduce", "ablation", "noise-sweep"])
def test_studies_do_not_offer_agent_parameters_they_would_overwrite(command, option, capsys):
    assert run_main([command, option, "x", "--out", "o"]) == 2
    assert "unrecognized arguments" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("toml", "message"),
    [("trials = 5\nenv = 3\n", "env=3"), ("trials = 5\nparams = 3\n", "params=3")],
    ids=["env", "params"],
)
def test_a_toml_with_a_number_for_a_table_gives_one_line(tmp_path, capsys, toml, message):
    config = tmp_path / "c.toml"
    config.write_text(toml)
    assert run_main(["train", "--config", str(config), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1


def test_a_huge_frame_is_refused_before_training(tmp_path, capsys):
    start = time.time()
    assert run_main(["video", "--px", "100000", "--out", str(tmp_path / "v.mp4"), *TINY]) == 2
    assert "--px: 100000 is not allowed" in capsys.readouterr().err and time.time() - start < 5


def test_video_names_the_choices_of_an_unknown_agent_and_never_suggests_pickle(tmp_path, capsys):
    assert run_main(["video", "--agent", "xyz", "--trials", "5", "--out", str(tmp_path / "v.mp4"), *TINY]) == 2
    assert "expected da, ae, bp" in capsys.readouterr().err
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"not an archive")
    assert run_main(["video", "--agent", str(junk), "--out", str(tmp_path / "v.mp4"), *TINY]) == 2
    err = capsys.readouterr().err
    assert "not an agent archive" in err and "pickle" not in err


def test_demo_with_a_bad_seed_leaves_no_folder(tmp_path, capsys):
    out = tmp_path / "demo"
    assert run_main(["demo", "--seed", "-1", "--out", str(out)]) == 2
    assert not out.exists()


def test_demo_without_video_removes_an_earlier_video(tmp_path):
    out = tmp_path / "demo"
    out.mkdir()
    (out / "episodes.mp4").write_bytes(b"old")
    assert run_main(["demo", "--trials", "20", "--no-video", "--quiet", "--out", str(out)]) == 0
    assert not (out / "episodes.mp4").exists() and (out / "learning_curve.png").exists()


def test_snapshot_and_video_both_refuse_a_missing_folder(tmp_path, capsys):
    assert run_main(["snapshot", "--out", str(tmp_path / "missing" / "f.png")]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert run_main(["video", "--trials", "3", "--out", str(tmp_path / "missing" / "v.mp4"), *TINY]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert not (tmp_path / "missing").exists()


@pytest.mark.slow
def test_plots_leave_the_callers_matplotlib_backend_alone(tmp_path):
    code = textwrap.dedent(
        f"""
        import matplotlib
        matplotlib.use("svg")
        from render.plots import plot_bands
        plot_bands({{"x": ([0, 1], [0.0, 1.0], [0.0, 0.0])}}, {str(tmp_path / "p.png")!r}, "x", "y", "t")
        print(matplotlib.get_backend())
        """
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "svg" and (tmp_path / "p.png").exists()


def test_recording_works_with_an_environment_from_gymnasium_make(tmp_path):
    env = gym.make("Minefield-v0")
    agent = TDFalcon(13, n_actions=5, seed=0)
    scenes, info = play_episode(agent, env, seed=3, trial=1)
    assert len(scenes) == info["steps"] + 1
    assert Path(snapshot(env, tmp_path / "f.png", seed=1, size=128)).exists()


def test_rays_stay_attached_to_the_moving_vehicle():
    """Between two decisions every ray starts at the vehicle; its length blends the two readings'."""
    a = Scene(8, (), 0.35, (7.0, 7.0), (1.0, 1.0), 0.15, 0.0, rays=(Ray((1.0, 1.0), (4.0, 1.0), 1 / 3),))
    b = Scene(8, (), 0.35, (7.0, 7.0), (2.0, 1.0), 0.15, 0.0, rays=(Ray((2.0, 1.0), (3.0, 1.0), 1.0),))
    middle = interpolate(a, b, 0.5)
    ray = middle.rays[0]
    assert ray.start == middle.vehicle == (1.5, 1.0)
    assert np.isclose(ray.end[0] - ray.start[0], 2.0) and np.isclose(ray.end[1], 1.0)
    assert ray.reading == 1 / 3  # the colour stays the decision's reading


def test_config_json_records_the_paper_layout_and_versions(tmp_path):
    config = ExperimentConfig(agent="da", trials=3, env=EnvConfig(size=6, n_mines=2), params={"preset": "paper"})
    run_experiment(config, tmp_path, Execution(progress=False))
    saved = json.loads((tmp_path / "config.json").read_text())
    assert saved["config"]["resolved_params"]["complement_state"] == [0, 1, 2, 3, 4]
    assert saved["versions"]["numpy"] == np.__version__
    assert os.path.exists(tmp_path / "agent-run0.npz")


RULES = Path(__file__).resolve().parents[2] / "examples" / "minefield_rules.toml"


@pytest.mark.slow
def test_train_from_the_shipped_rules_and_explain_the_agent(tmp_path, capsys):
    out = tmp_path / "run"
    assert (
        run_main(
            [
                "train",
                "--rules",
                str(RULES),
                "--trials",
                "20",
                "--evaluation-episodes",
                "5",
                "--out",
                str(out),
                "--quiet",
            ]
        )
        == 0
    )
    saved = json.loads((out / "config.json").read_text())["config"]
    assert len(saved["rules"]) == 9
    agent = TDFalcon.load(out / "agent-run0.npz")
    assert agent.n_nodes >= 9
    capsys.readouterr()
    assert run_main(["explain", str(out / "agent-run0.npz"), "--out", str(tmp_path / "explained")]) == 0
    printed = capsys.readouterr().out
    assert "most used" in printed and "THEN" in printed
    report = (tmp_path / "explained" / "rules.md").read_text()
    every_rule, inserted = report.split("## The 9 inserted rules")
    assert sum(line.startswith("| ") and "IF" in line for line in every_rule.splitlines()) == agent.n_nodes
    assert sum(line.startswith("| ") and "IF" in line for line in inserted.splitlines()) == 9
    assert (tmp_path / "explained" / "rules.png").stat().st_size > 1000


def test_a_rules_file_with_a_bad_rule_is_refused_before_anything_is_written(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text(RULES.read_text() + '\n[[rule]]\nif = { "sonar[nowhere]" = [0.0, 1.0] }\nthen = "forward"\n')
    out = tmp_path / "run"
    assert run_main(["train", "--rules", str(bad), "--trials", "5", "--out", str(out), "--quiet"]) == 2
    assert "rule 10: unknown feature 'sonar[nowhere]'" in capsys.readouterr().err
    assert not out.exists()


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
