"""Building the environment and the agent a configuration describes, and mapping actions between them."""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from falcon_core import BPQLearner, TDFalcon
from physics_minefield.lab.config import ExperimentConfig, environment_class, resolved_params


def make_env(config: ExperimentConfig) -> gym.Env:
    """The environment a configuration describes."""
    return environment_class(config.env.kind)(**config.env.arguments())


def make_agent(config: ExperimentConfig, seed: int, env: gym.Env) -> TDFalcon | BPQLearner:
    """The agent a configuration describes, sized for ``env``."""
    state_dim = int(env.observation_space.shape[0])
    params = resolved_params(config.agent, config.params, config.env)
    if config.agent == "bp":
        return BPQLearner(state_dim, int(env.action_space.n), seed=seed, **params)
    selection = "direct" if config.agent == "da" else "enumerate"
    preset = params.pop("preset")
    if isinstance(env.action_space, gym.spaces.Discrete):
        actions = {"n_actions": int(env.action_space.n)}
    else:
        actions = {"action_dim": int(env.action_space.shape[0])}
    return TDFalcon(state_dim, selection=selection, seed=seed, preset=preset, **actions, **params)


def to_env_action(env: gym.Env, action: object) -> object:
    """Map an agent's action to the environment's: continuous [0, 1] vectors onto the Box bounds."""
    if hasattr(env.action_space, "n"):
        return action
    low, high = env.action_space.low, env.action_space.high
    return (low + (high - low) * np.asarray(action)).astype(np.float32)


def to_agent_action(env: gym.Env, action: object) -> object:
    """The inverse of ``to_env_action``."""
    if hasattr(env.action_space, "n"):
        return action
    low, high = env.action_space.low, env.action_space.high
    return np.clip((np.asarray(action, dtype=np.float64) - low) / (high - low), 0.0, 1.0)
