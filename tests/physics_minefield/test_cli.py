"""The minefield command: an end-to-end run in a subprocess, and one-line errors with exit code 2."""

import json
import os
import subprocess
import sys

import pytest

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
        (["train", "--param", "rhoo=0.3"], "unknown parameter 'rhoo'"),
        (["train", "--size", "2"], "size=2"),
        (["train", "--param", "verify_margin=0.2.5"], "verify_margin='0.2.5' is not allowed: expected a value of type"),
        (["train", "--param", "lookup_containment=yes"], "lookup_containment='yes' is not allowed"),
    ],
    ids=["trials", "param-typo", "size", "param-not-a-number", "param-not-a-boolean"],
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
