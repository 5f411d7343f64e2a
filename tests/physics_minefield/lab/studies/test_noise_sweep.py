"""Tests of physics_minefield.lab.studies.noise_sweep: the noise sweep."""

from helpers.commands import TINY, run_main


def test_a_noise_sweep_level_error_names_a_readable_range(tmp_path, capsys):
    args = ["noise-sweep", "--levels", "0,inf", "--runs", "1", "--trials", "5", "--out", str(tmp_path / "s"), *TINY]
    assert run_main(args) == 2
    err = capsys.readouterr().err
    assert "None" not in err and "finite values >= 0.0" in err


def test_test_episodes_is_refused_where_it_has_no_effect(tmp_path, capsys):
    args = ["noise-sweep", "--test-episodes", "50", "--runs", "1", "--trials", "5", "--out", str(tmp_path / "s")]
    assert run_main(args + TINY) == 2
    assert "test_episodes=50 is not allowed with protocol='train-noisy'" in capsys.readouterr().err
