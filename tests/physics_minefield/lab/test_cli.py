"""Tests of physics_minefield.lab.cli: the minefield command, its options, refusals and the README's commands."""

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from helpers.commands import TINY, run_main

from physics_minefield.lab.cli import main


@pytest.mark.slow
def test_train_end_to_end_in_a_subprocess(tmp_path):
    out = tmp_path / "run"
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "physics_minefield.lab.cli",
            "train",
            "--agent",
            "ae",
            "--trials",
            "25",
            "--runs",
            "2",
            "--size",
            "8",
            "--mines",
            "3",
            "--out",
            str(out),
            "--quiet",
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 0, result.stderr
    assert "late success" in result.stdout
    summary = json.loads((out / "summary.json").read_text())
    assert summary["config"]["agent"] == "ae" and len(summary["late_success_per_run"]) == 2


@pytest.mark.slow
def test_toml_config_and_overrides(tmp_path):
    config = tmp_path / "exp.toml"
    config.write_text(
        'agent = "da"\ntrials = 40\n[env]\nsize = 8\nn_mines = 2\n[params]\npreset = "paper"\n'
        'complement_state = "all"\n'
    )
    out = tmp_path / "run"
    assert (
        main(["train", "--config", str(config), "--trials", "12", "--rho", "0.3,0.2,0.5", "--out", str(out), "--quiet"])
        == 0
    )
    saved = json.loads((out / "config.json").read_text())["config"]
    assert saved["trials"] == 12 and saved["env"]["size"] == 8
    assert saved["params"]["preset"] == "paper" and saved["params"]["rho"] == [0.3, 0.2, 0.5]


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["train", "--agent", "ae", "--trials", "0"], "--trials: '0' is not allowed"),
        (["train", "--seed-groups", "0"], "N counts groups (at least 1); group 0 alone is 1 or 0-0"),
        (["train", "--param", "rhoo=0.3"], "unknown parameter 'rhoo'"),
        (["train", "--size", "2"], "size=2"),
        (["train", "--param", "verify_margin=0.2.5"], "verify_margin='0.2.5' is not allowed: expected a value of type"),
        (["train", "--param", "lookup_containment=yes"], "lookup_containment='yes' is not allowed"),
    ],
    ids=["trials", "no-seed-groups", "param-typo", "size", "param-not-a-number", "param-not-a-boolean"],
)
def test_bad_input_gives_one_line_and_exit_2(tmp_path, capsys, args, message):
    out = tmp_path / "run"
    try:
        code = main([*args, "--out", str(out), "--quiet"])
    except SystemExit as exit_info:  # refused by the argument parser
        code = exit_info.code
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert message in err and err.startswith("minefield") and "error:" in err and len(err.splitlines()) == 1
    assert not (out / "summary.json").exists()


def test_unknown_agent_exits_2(tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["train", "--agent", "a2c", "--out", str(tmp_path)])
    assert exit_info.value.code == 2 and "a2c" in capsys.readouterr().err


def test_typo_in_toml_exits_2(tmp_path, capsys):
    config = tmp_path / "bad.toml"
    config.write_text("triasl = 3\n")
    assert main(["train", "--config", str(config), "--out", str(tmp_path / "x"), "--quiet"]) == 2
    assert "unknown configuration key 'triasl'" in capsys.readouterr().err
    assert not (tmp_path / "x" / "config.json").exists()


@pytest.mark.skipif(os.geteuid() == 0, reason="root can write anywhere")
def test_unwritable_folder_exits_2_when_not_root(tmp_path, capsys):
    locked = tmp_path / "locked"
    locked.mkdir(mode=0o500)
    assert main(["train", "--trials", "2", "--out", str(locked / "run"), "--quiet"]) == 2
    assert "cannot write" in capsys.readouterr().err


def test_out_that_is_a_file_exits_2(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    assert main(["train", "--trials", "2", "--out", str(blocker / "run"), "--quiet"]) == 2
    assert "cannot write" in capsys.readouterr().err


@pytest.mark.slow
def test_the_continuous_study_takes_options_of_the_continuous_world(tmp_path):
    """--bearing belongs to the continuous world only; the study's world is continuous without --env."""
    out = tmp_path / "cont"
    args = ["continuous", "--trials", "2", "--runs", "1", "--evaluation-episodes", "0", "--bearing", "fine"]
    assert main([*args, "--size", "6", "--mines", "1", "--out", str(out)]) == 0
    saved = json.loads(next(out.glob("*/config.json")).read_text())["config"]
    assert saved["env"]["kind"] == "continuous" and saved["env"]["bearing"] == "fine"


ROOT = Path(__file__).resolve().parents[3]


COMMANDS = [
    line.split()[1:]
    for line in re.findall(
        r"^\| `(minefield [^`]*)` \|", (ROOT / "docs" / "reference" / "commands.md").read_text(), re.M
    )
]


README_TINY = {  # options added to each command so that it finishes in seconds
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
    assert {c[0] for c in COMMANDS} == set(README_TINY)


@pytest.mark.slow
def test_every_readme_command_runs(tmp_path, monkeypatch):
    shutil.copytree(ROOT / "examples", tmp_path / "examples")
    monkeypatch.chdir(tmp_path)
    for words in COMMANDS:
        args = [w for w in words if w != "..."]
        if "--baselines" in args:
            pytest.importorskip("stable_baselines3")
        quiet = [] if args[0] in ("explain", "snapshot", "report") else ["--quiet"]
        assert main([*args, *README_TINY[args[0]], *quiet]) == 0, " ".join(args)
    assert (tmp_path / "runs" / "da" / "summary.json").exists()
    assert (tmp_path / "episodes.mp4").stat().st_size > 0 and (tmp_path / "field.png").exists()
    assert (tmp_path / "explain" / "rules.md").exists() and (tmp_path / "runs" / "rules" / "rules.md").exists()
    assert os.path.exists(tmp_path / "minefield-demo" / "episodes.mp4")
    assert (tmp_path / "runs" / "tune" / "best.toml").exists() and (tmp_path / "runs" / "paper" / "index.html").exists()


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


def test_a_descending_seed_group_range_is_refused(capsys):
    assert run_main(["train", "--seed-groups", "1,5-2", "--out", "x", *TINY]) == 2
    assert "'5-2' runs downward" in capsys.readouterr().err


@pytest.mark.slow
@pytest.mark.parametrize(
    "option", [["--trials", "50"], ["--preset", "noisy"], ["--rho", "0.3,0.2,0.5"], ["--epsilon-start", "0.1"]]
)
def test_options_of_training_are_refused_with_a_saved_agent(saved, tmp_path, capsys, option):
    agent = str(saved / "grid" / "agent-run0.npz")
    assert run_main(["video", "--agent", agent, "--episodes", "1", "--out", str(tmp_path / "v.mp4"), *option]) == 2
    assert f"{option[0]} has no effect with a saved agent" in capsys.readouterr().err
    assert not (tmp_path / "v.mp4").exists()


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


FAST = ["--trials", "3", "--evaluation-episodes", "0", *TINY]


VIDEO_FAST = ["--trials", "3", *TINY]


def one_line_refusal(capsys, words: str) -> None:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0], err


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


def test_train_builds_its_configuration_once_and_makes_no_environment_it_does_not_read(tmp_path, monkeypatch):
    """``train --runs 2`` resolves its configuration once (the run report reuses it) and makes the environments
    its runs play (a training and an evaluation field a run), the one that reads the world's spaces, and the one
    its report reads the rules' names from; nothing else."""
    import physics_minefield.lab.config as config_module
    from physics_minefield.env import MinefieldEnv
    from physics_minefield.lab import environments

    environments.facts.cache_clear()  # the world's spaces are read once a process: here, in this command
    built = {"configs": 0, "envs": 0}
    real_config, real_env = config_module.ExperimentConfig.__post_init__, MinefieldEnv.__init__

    def config_made(self):
        built["configs"] += 1
        real_config(self)

    def env_made(self, *args, **kwargs):
        built["envs"] += 1
        real_env(self, *args, **kwargs)

    monkeypatch.setattr(config_module.ExperimentConfig, "__post_init__", config_made)
    monkeypatch.setattr(MinefieldEnv, "__init__", env_made)
    args = ["train", "--runs", "2", "--trials", "5", "--evaluation-episodes", "2", "--out", str(tmp_path / "r")]
    assert run_main([*args, *TINY]) == 0
    assert built == {"configs": 1, "envs": 2 * 2 + 1 + 1}
