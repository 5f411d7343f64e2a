"""Runs of trials: one agent trained on fresh fields, one record per trial, in one piece or in stages; and
its greedy evaluation afterwards, on fresh fields with exploration and learning off."""

from __future__ import annotations

import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import gymnasium as gym
import numpy as np

from falcon_core import Agent, BPQLearner, TDFalcon, load_agent
from falcon_core.io import AgentFileError
from physics_minefield.lab import world_errors
from physics_minefield.lab.agents import make_agent, make_env
from physics_minefield.lab.config import ExperimentConfig
from physics_minefield.lab.rollout import Episode, play
from physics_minefield.lab.stats import normalized_steps

TRIAL_COLUMNS = (
    "run",
    "trial",
    "outcome",
    "steps",
    "shortest_distance",
    "nodes",
    "epsilon",
    "us_cycle",
    "us_agent",
    "return",
)


def trial_record(run: int, trial: int, episode: Episode, nodes: int, epsilon: float) -> dict:
    """The record of one trial (the columns of ``TRIAL_COLUMNS``): outcome, length, size, cost per step, return
    (an environment that tells no shortest distance leaves it empty)."""
    steps = int(episode.info.get("steps", episode.decisions))
    return {
        "run": run,
        "trial": trial,
        "outcome": episode.outcome,
        "steps": steps,
        "shortest_distance": episode.info.get("shortest_distance", ""),
        "nodes": nodes,
        "epsilon": round(epsilon, 6),
        "us_cycle": round(episode.cycle_ns / 1000 / max(steps, 1), 3),
        "us_agent": round(episode.agent_ns / 1000 / max(steps, 1), 3),
        "return": round(episode.reward, 6),
    }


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
    records, agent, _ = play_stage(config, run, progress, agent)
    return records, agent


def play_stage(
    config: ExperimentConfig,
    run: int,
    progress: Callable[[int], None] | None = None,
    agent: TDFalcon | BPQLearner | None = None,
    resume: RunCheckpoint | None = None,
    stop: int | None = None,
) -> tuple[list[dict], TDFalcon | BPQLearner, gym.Env]:
    """Play a run from its start (or from ``resume``) up to trial ``stop`` (default: the end).

    Returns the records, the agent and the environment, from which ``RunCheckpoint.of`` saves where
    the run stopped: a run played in stages gives the same records and agent as one played at once.
    """
    env_seed, agent_seed = run_seeds(config.seed, run, config.seed_group)
    env = make_env(config)
    obs, info = world_errors.reset(env, seed=env_seed)
    start = 0
    if resume is not None:
        agent, start = resume.restore(env), resume.trial
    elif agent is None:
        agent = make_agent(config, agent_seed, env)
        if config.rules_from:
            agent.insert_rules(transferred_rules(config.rules_from, run))
    records = []
    for trial in range(start, config.trials if stop is None else min(stop, config.trials)):
        if trial:
            obs, info = world_errors.reset(env)
        episode = play(agent, env, obs, info)
        records.append(trial_record(run, trial + 1, episode, agent.n_nodes, agent.epsilon))
        agent.exploration.step()
        if progress is not None:
            progress(1)
    return records, agent, env


@dataclass(frozen=True)
class RunCheckpoint:
    """A run stopped between two trials: the agent as its archive and the environment's random streams."""

    trial: int  # trials played
    agent_npz: bytes  # the agent's .npz archive (weights, its random state, the exploration schedule)
    streams: dict  # every random stream of the environment by name: its np_random (the next fields), and each
    #   NumPy generator it holds as an attribute (the noise draws, a variant's own streams)

    @classmethod
    def of(cls, agent: TDFalcon | BPQLearner, env: gym.Env, trial: int) -> RunCheckpoint:
        """The checkpoint of the agent and environment that ``play_stage`` returned after ``trial`` trials."""
        env = env.unwrapped
        with tempfile.TemporaryDirectory() as folder:
            path = Path(folder) / "agent.npz"
            agent.save(path)
            data = path.read_bytes()
        return cls(trial, data, {name: stream.bit_generator.state for name, stream in random_streams(env).items()})

    def restore(self, env: gym.Env) -> TDFalcon | BPQLearner:
        """The agent, and ``env`` (reset once with the run's seed) put back where the run stopped."""
        with tempfile.TemporaryDirectory() as folder:
            path = Path(folder) / "agent.npz"
            path.write_bytes(self.agent_npz)
            agent = load_agent(path)
        streams = random_streams(env.unwrapped)
        for name, state in self.streams.items():
            streams[name].bit_generator.state = state
        return agent


def random_streams(env: gym.Env) -> dict[str, np.random.Generator]:
    """The random streams of an environment: its ``np_random`` and every NumPy generator among its attributes
    (a variant's own stream is kept by a checkpoint once it is an attribute of the environment)."""
    streams = {"np_random": env.np_random}
    streams.update({name: value for name, value in vars(env).items() if isinstance(value, np.random.Generator)})
    streams.pop("_np_random", None)  # Gymnasium's own attribute behind np_random
    return streams


def transferred_rules(folder: str, run: int) -> list:
    """The rules read out of run ``run``'s trained TD-FALCON agent in ``folder`` (its ``agent-run{run}.npz``)."""
    path = Path(folder) / f"agent-run{run}.npz"
    if not path.is_file():
        raise AgentFileError(f"rules_from={folder!r}: {path} does not exist (run {run} needs a trained agent there)")
    source = load_agent(path)
    if not isinstance(source, TDFalcon):
        raise AgentFileError(f"rules_from={folder!r}: {path} holds a {type(source).__name__}, expected a TDFalcon")
    return source.rules()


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
