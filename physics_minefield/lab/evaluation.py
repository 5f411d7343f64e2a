"""Greedy evaluation: a trained agent plays fresh fields with exploration and learning off."""

from __future__ import annotations

import time

import numpy as np

from falcon_core import Agent
from physics_minefield.lab.config import ExperimentConfig
from physics_minefield.lab.factories import make_env, to_env_action
from physics_minefield.lab.stats import normalized_steps
from physics_minefield.lab.trials import EVALUATION_SALT, run_entropy

OUTCOMES = ("success", "mine", "timeout", "wall")


def evaluation_seed(config: ExperimentConfig, run: int) -> int:
    """The seed of the fresh fields a run is evaluated on (never one of its training fields' streams)."""
    entropy = [*run_entropy(config.seed, run, config.seed_group), EVALUATION_SALT]
    return int(np.random.SeedSequence(entropy).generate_state(1)[0])


def greedy_evaluation(agent: Agent, config: ExperimentConfig, episodes: int, seed: int) -> dict:
    """Rates of each outcome, normalized steps and microseconds per decision over ``episodes`` fresh fields.

    The agent is left as it was: it does not learn, and its random state (used for ties) and its
    count of decisions won per node are restored.
    """
    env = make_env(config)
    saved = agent.rng.bit_generator.state
    wins = agent.wins.copy() if hasattr(agent, "wins") else None
    records, explored, decision_ns, decisions = [], 0, 0, 0
    clock = time.perf_counter_ns
    obs, info = env.reset(seed=seed)
    try:
        for episode in range(episodes):
            if episode:
                obs, info = env.reset()
            while True:
                t0 = clock()
                action = agent.act(obs, info.get("action_mask"), explore=False)
                decision_ns += clock() - t0
                decisions += 1
                explored += bool(agent.last_decision.explored)
                obs, _, terminated, truncated, info = env.step(to_env_action(env, action))
                if terminated or truncated:
                    break
            records.append(
                {"outcome": info["outcome"], "steps": info["steps"], "shortest_distance": info["shortest_distance"]}
            )
    finally:
        agent.rng.bit_generator.state = saved
        if wins is not None:
            agent.restore_wins(wins)
    outcomes = [r["outcome"] for r in records]
    return {
        "episodes": episodes,
        **{k: outcomes.count(k) / episodes for k in OUTCOMES},
        "normalized_steps": normalized_steps(records),
        "us_decision": decision_ns / 1000 / max(decisions, 1),
        "explored": explored,
    }
