"""The trial loop of the paper's Table 1: sense, act, learn, per step; one record per trial."""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from falcon_core import BPQLearner, TDFalcon
from physics_minefield.lab.config import ExperimentConfig
from physics_minefield.lab.factories import make_agent, make_env, to_env_action

TRIAL_COLUMNS = ("run", "trial", "outcome", "steps", "shortest_distance", "nodes", "epsilon", "us_cycle", "us_agent")


GROUP_SALT = 0x5EED  # mixed into the seeds of every seed group but group 0
EVALUATION_SALT = 7919  # mixed into the seeds of the fresh fields of a greedy evaluation


def run_entropy(seed: int, run: int, group: int = 0) -> list[int]:
    """The entropy every random stream of a run derives from; group 0 keeps the seeds of version 0.1."""
    return [seed, run] if group == 0 else [seed, run, GROUP_SALT, group]


def run_seeds(seed: int, run: int, group: int = 0) -> tuple[int, int]:
    """The environment seed and the agent seed of run ``run`` of seed group ``group``."""
    env_seed, agent_seed = np.random.SeedSequence(run_entropy(seed, run, group)).generate_state(2)
    return int(env_seed), int(agent_seed)


def run_trials(
    config: ExperimentConfig,
    run: int,
    progress: Callable[[int], None] | None = None,
    agent: TDFalcon | BPQLearner | None = None,
) -> tuple[list[dict], TDFalcon | BPQLearner]:
    """Train one agent for ``config.trials`` trials and return the per-trial records and the agent."""
    env_seed, agent_seed = run_seeds(config.seed, run, config.seed_group)
    env = make_env(config)
    if agent is None:
        agent = make_agent(config, agent_seed, env)
        if config.rules:
            agent.insert_rules(config.parsed_rules())
    clock = time.perf_counter_ns
    records = []
    sarsa = getattr(getattr(agent, "params", None), "td_rule", "q") == "sarsa"
    obs, info = env.reset(seed=env_seed)
    for trial in range(config.trials):
        if trial:
            obs, info = env.reset()
        t0 = clock()
        action = agent.act(obs, info.get("action_mask"))
        agent_ns = cycle_ns = clock() - t0
        while True:
            t1 = clock()
            next_obs, reward, terminated, truncated, next_info = env.step(to_env_action(env, action))
            t2 = clock()
            done = terminated or truncated
            next_mask = None if done else next_info.get("action_mask")
            if sarsa:  # the next action is chosen first: its Q is the target
                next_action = None if done else agent.act(next_obs, next_mask)
                agent.learn(obs, action, reward, next_obs, done, next_mask, next_action)
            else:
                agent.learn(obs, action, reward, next_obs, done, next_mask)
                next_action = None if done else agent.act(next_obs, next_mask)
            t3 = clock()
            agent_ns += t3 - t2
            cycle_ns += t3 - t1
            obs, info, action = next_obs, next_info, next_action
            if done:
                break
        steps = next_info["steps"]
        records.append(
            {
                "run": run,
                "trial": trial + 1,
                "outcome": next_info["outcome"],
                "steps": steps,
                "shortest_distance": next_info["shortest_distance"],
                "nodes": agent.n_nodes,
                "epsilon": round(agent.epsilon, 6),
                "us_cycle": round(cycle_ns / 1000 / max(steps, 1), 3),
                "us_agent": round(agent_ns / 1000 / max(steps, 1), 3),
            }
        )
        agent.exploration.step()
        if progress is not None:
            progress(1)
    return records, agent
