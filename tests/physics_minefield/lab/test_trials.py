"""Tests of physics_minefield.lab.trials: the trials of a run, its seeds and seed groups."""

import numpy as np
import pytest

from falcon_core import TDFalcon
from physics_minefield.lab.config import ExperimentConfig
from physics_minefield.lab.env_config import EnvConfig
from physics_minefield.lab.experiments import Execution, run_experiment
from physics_minefield.lab.trials import evaluation_seed, greedy_evaluation, run_seeds

SMALL = ExperimentConfig(agent="da", trials=25, runs=3, env=EnvConfig(size=8, n_mines=3), evaluation_episodes=10)


def test_seed_groups_give_disjoint_seeds_and_group_0_keeps_the_old_ones():
    seeds = {g: {s for r in range(50) for s in run_seeds(0, r, g)} for g in range(4)}
    assert all(len(seeds[g]) == 100 for g in seeds)  # no collision inside a group
    for a in range(4):
        for b in range(a + 1, 4):
            assert not seeds[a] & seeds[b]
    old = np.random.SeedSequence([0, 7]).generate_state(2)
    assert run_seeds(0, 7) == run_seeds(0, 7, 0) == (int(old[0]), int(old[1]))
    evaluation = {evaluation_seed(SMALL.replace(seed_group=g), r) for g in range(4) for r in range(50)}
    assert len(evaluation) == 200 and not evaluation & set().union(*seeds.values())


@pytest.mark.slow
def test_a_seed_group_gives_the_same_results_on_every_executor(tmp_path):
    config = SMALL.replace(seed_group=2)
    serial = run_experiment(config, tmp_path / "serial", Execution(progress=False))
    pool = run_experiment(config, tmp_path / "pool", Execution(workers=2, progress=False))
    assert serial["late_success_per_run"] == pool["late_success_per_run"]
    assert [e["success"] for e in serial["greedy_per_run"]] == [e["success"] for e in pool["greedy_per_run"]]
    assert (tmp_path / "serial" / "trials.csv").read_text().count("\n") == 3 * 25 + 1
    other = run_experiment(SMALL, tmp_path / "group0", Execution(progress=False))
    assert (
        other["late_success_per_run"] != serial["late_success_per_run"]
        or other["late_nodes_per_run"] != (serial["late_nodes_per_run"])
    )


@pytest.mark.slow
@pytest.mark.parametrize("backend", ["compiled", "numpy"])
def test_the_greedy_evaluation_never_explores_and_leaves_the_agent_unchanged(backend):
    agent = TDFalcon(13, n_actions=5, seed=0, backend=backend)
    config = ExperimentConfig(env=EnvConfig(size=8, n_mines=3))
    from physics_minefield.lab.trials import run_trials

    _, agent = run_trials(config.replace(trials=60), 0, agent=agent)
    assert agent.epsilon > 0.4  # training left exploration on: the evaluation must switch it off itself
    weights = [np.array(agent.art.weights(k)) for k in range(3)]
    state, wins = agent.rng.bit_generator.state, agent.wins.copy()
    result = greedy_evaluation(agent, config, 40, seed=3)
    assert result["explored"] == 0 and result["episodes"] == 40
    assert all(np.array_equal(w, agent.art.weights(k)) for k, w in enumerate(weights))
    assert agent.rng.bit_generator.state == state
    assert np.array_equal(agent.wins, wins)  # the evaluation's decisions are not counted as training's
