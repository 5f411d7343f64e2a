"""Greedy evaluation: a trained agent plays fresh fields with exploration and learning off."""

from __future__ import annotations

import numpy as np

from falcon_core import Agent
from physics_minefield.lab import world_errors
from physics_minefield.lab.config import ExperimentConfig
from physics_minefield.lab.factories import make_env
from physics_minefield.lab.rollout import play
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
    obs, info = world_errors.reset(env, seed=seed)
    try:
        for index in range(episodes):
            if index:
                obs, info = world_errors.reset(env)
            episode = play(agent, env, obs, info, learn=False, explore=False)
            decision_ns += episode.agent_ns
            decisions += episode.decisions
            explored += episode.explored
            records.append(
                {
                    "outcome": episode.outcome,
                    "steps": episode.info.get("steps", episode.decisions),
                    "shortest_distance": episode.info.get("shortest_distance", ""),
                    "return": episode.reward,
                }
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
        "return": float(np.mean([r["return"] for r in records])) if records else 0.0,  # in the world's own units
        "explored": explored,
    }
