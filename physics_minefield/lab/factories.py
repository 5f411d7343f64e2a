"""Building the environment and the agent a configuration describes, and mapping actions between them."""

from __future__ import annotations

import numpy as np

from falcon_core import BPQLearner, TDFalcon
from physics_minefield.lab.config import ExperimentConfig


def make_env(config: ExperimentConfig):  # noqa: ANN201 - a gymnasium.Env
    """The environment a configuration describes."""
    e = config.env
    common = {
        "size": e.size,
        "n_mines": e.n_mines,
        "max_steps": e.max_steps,
        "reward_scheme": e.reward_scheme,
        "noise": e.noise,
    }
    if e.kind == "continuous":
        from physics_minefield.continuous import MinefieldContinuousEnv

        return MinefieldContinuousEnv(controller=e.controller, bearing=e.bearing, **common)
    from physics_minefield.env import MinefieldEnv

    return MinefieldEnv(sonar_mode=e.sonar_mode, **common)


def make_agent(config: ExperimentConfig, seed: int, env) -> TDFalcon | BPQLearner:  # noqa: ANN001
    """The agent a configuration describes, sized for ``env``."""
    state_dim = int(env.observation_space.shape[0])
    params = dict(config.params)
    if config.agent == "bp":
        return BPQLearner(state_dim, int(env.action_space.n), seed=seed, **params)
    selection = "direct" if config.agent == "da" else "enumerate"
    if hasattr(env.action_space, "n"):
        return TDFalcon(state_dim, n_actions=int(env.action_space.n), selection=selection, seed=seed, **params)
    return TDFalcon(state_dim, action_dim=int(env.action_space.shape[0]), selection=selection, seed=seed, **params)


def to_env_action(env, action):  # noqa: ANN001, ANN201
    """Map an agent's action to the environment's: continuous [0, 1] vectors onto the Box bounds."""
    if hasattr(env.action_space, "n"):
        return action
    low, high = env.action_space.low, env.action_space.high
    return (low + (high - low) * np.asarray(action)).astype(np.float32)


def to_agent_action(env, action):  # noqa: ANN001, ANN201
    """The inverse of ``to_env_action``."""
    if hasattr(env.action_space, "n"):
        return action
    low, high = env.action_space.low, env.action_space.high
    return np.clip((np.asarray(action, dtype=np.float64) - low) / (high - low), 0.0, 1.0)
