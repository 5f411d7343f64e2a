"""Tests of physics_minefield.lab.tune: the Optuna search and its held-out measurement."""

import json

import pytest

from falcon_core import ParameterError
from physics_minefield.lab.cli import main
from physics_minefield.lab.config import ExperimentConfig
from physics_minefield.lab.env_config import EnvConfig
from physics_minefield.lab.experiments import Execution
from physics_minefield.lab.trials import RunCheckpoint, play_stage, run_trials
from physics_minefield.lab.tune import Objective, TuneSettings, parse_dimension, space_from_toml, tune, with_values


def _key(records: list[dict]) -> list[tuple]:
    return [(r["trial"], r["outcome"], r["steps"], r["nodes"], r["epsilon"]) for r in records]


@pytest.mark.parametrize("agent, noise", [("da", ""), ("ae", "sonar_gauss=0.5"), ("bp", "")])
def test_a_run_played_in_stages_equals_the_run_played_at_once(agent, noise):
    config = ExperimentConfig(agent=agent, trials=90, env=EnvConfig(size=8, n_mines=4, noise=noise))
    whole, _ = run_trials(config, 3)
    played, checkpoint = [], None
    for stop in (25, 60, 90):
        records, trained, env = play_stage(config, 3, resume=checkpoint, stop=stop)
        played += records
        checkpoint = RunCheckpoint.of(trained, env, stop)
    assert _key(played) == _key(whole)


optuna = pytest.importorskip("optuna")


BASE = ExperimentConfig(agent="da", trials=60, runs=2, evaluation_episodes=5, env=EnvConfig(size=6, n_mines=2))


QUIET = Execution(progress=False)


@pytest.mark.slow
def test_a_tiny_study_writes_its_storage_resumes_it_and_measures_the_best_on_another_group(tmp_path):
    space = [parse_dimension("containment=0.85:0.99"), parse_dimension("beta[0]=0.2:1.0")]
    settings = TuneSettings(n_trials=2, report_every=25)
    text = tune(tmp_path, BASE, space, settings, groups=(1,), execution=QUIET)
    storage = f"sqlite:///{tmp_path / 'study.db'}"
    first = optuna.load_study(study_name=settings.study_name, storage=storage).trials
    assert len(first) == 2
    for trial in first:
        if trial.state == optuna.trial.TrialState.COMPLETE:
            assert sorted(trial.intermediate_values) == [25, 50, 60]  # the learning curve, stage by stage
    assert "Best sample" in text and (tmp_path / "best.toml").exists() and (tmp_path / "index.html").exists()

    tune(tmp_path, BASE, space, TuneSettings(n_trials=3, report_every=25), groups=(1,), execution=QUIET)
    again = optuna.load_study(study_name=settings.study_name, storage=storage).trials
    assert len(again) == 3
    assert [(t.number, t.params, t.value) for t in again[:2]] == [(t.number, t.params, t.value) for t in first]

    best = optuna.load_study(study_name=settings.study_name, storage=storage).best_trial
    held_out = json.loads((tmp_path / "tuned" / "group-1" / "summary.json").read_text())
    assert held_out["config"]["seed_group"] == 1
    assert held_out["config"]["params"]["containment"] == pytest.approx(best.params["containment"])
    group_0 = json.loads((tmp_path / "tuned" / "group-0" / "summary.json").read_text())
    assert group_0["late"]["success"]["mean"] == pytest.approx(best.value)  # the study's figure, reproduced
    # the saved best configuration is what `minefield train --config` runs, and it gives the same group-0 figure
    out = tmp_path / "train"
    assert main(["train", "--config", str(tmp_path / "best.toml"), "--out", str(out), "--quiet"]) == 0
    trained = json.loads((out / "summary.json").read_text())
    assert trained["late"]["success"]["mean"] == pytest.approx(best.value)


@pytest.mark.slow
def test_a_study_refuses_to_continue_with_another_configuration(tmp_path):
    space = [parse_dimension("containment=0.85:0.99")]
    tune(tmp_path, BASE, space, TuneSettings(n_trials=1, report_every=25), groups=(1,), execution=QUIET)
    with pytest.raises(ParameterError, match="begun with another configuration"):
        tune(tmp_path, BASE.replace(trials=80), space, TuneSettings(n_trials=2), groups=(1,), execution=QUIET)


@pytest.mark.parametrize(
    "text, expected",
    [
        ("containment=0.9:0.99", dict(low=0.9, high=0.99, log=False, choices=())),
        ("learning_rate=0.01:1:log", dict(low=0.01, high=1, log=True, choices=())),
        ("explore_lattice=3,5,7", dict(low=None, high=None, log=False, choices=(3, 5, 7))),
        ("bound=upper,both", dict(low=None, high=None, log=False, choices=("upper", "both"))),
        ("lookup_containment=true,False", dict(low=None, high=None, log=False, choices=(True, False))),
    ],
)
def test_space_dimensions_parse(text, expected):
    dimension = parse_dimension(text)
    assert {k: getattr(dimension, k) for k in expected} == expected


@pytest.mark.parametrize("text", ["containment", "containment=0.99:0.9", "x=a:b", "rate=0:1:log", "x=None,1"])
def test_bad_space_dimensions_are_refused(text):
    with pytest.raises(ParameterError, match="space"):
        parse_dimension(text)


def test_a_space_file_reads_ranges_and_choices(tmp_path):
    path = tmp_path / "space.toml"
    path.write_text(
        '[space]\ncontainment = {low = 0.9, high = 0.99}\n"rho[0]" = {low = 0.2, high = 0.5}\n'
        'bound = {choices = ["upper", "both"]}\n'
    )
    names = [d.name for d in space_from_toml(path)]
    assert names == ["containment", "rho[0]", "bound"]
    config = with_values(
        BASE.replace(env=EnvConfig(size=6, n_mines=2, noise="sonar_gauss=0.5")), {"rho[0]": 0.4, "env.sonar_filter": 3}
    )
    assert config.params["rho"][0] == 0.4 and config.params["rho"][1:] == (0.2, 0.75)
    assert config.env.sonar_filter == 3


def test_an_out_of_range_end_is_refused_before_anything_runs(tmp_path):
    with pytest.raises(ParameterError, match="containment"):
        tune(tmp_path / "x", BASE, [parse_dimension("containment=0.5:1.5")], execution=QUIET)
    assert not (tmp_path / "x").exists()


@pytest.mark.parametrize(
    "text, figures, value",
    [
        ("late", {"late": 0.9}, 0.9),
        ("early-0.001*nodes", {"early": 0.5, "nodes": 40}, 0.46),
        ("greedy+0.5*late", {"greedy": 0.8, "late": 0.6}, 1.1),
    ],
)
def test_objectives_are_weighted_sums(text, figures, value):
    assert Objective.parse(text).value(figures) == pytest.approx(value)


@pytest.mark.parametrize("text", ["", "lat", "late*2", "late+-nodes", "0.5*"])
def test_bad_objectives_are_refused(text):
    with pytest.raises(ParameterError, match="objective"):
        Objective.parse(text)
