"""Building the environment and the agent a configuration describes, and mapping actions between them."""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from falcon_core import BPQLearner, ParameterError, TDFalcon
from physics_minefield.lab.config import ExperimentConfig


def make_env(config: ExperimentConfig) -> gym.Env:
    """The environment a configuration describes, as the agents read it."""
    return config.env.environment()


def make_agent(config: ExperimentConfig, seed: int, env: gym.Env) -> TDFalcon | BPQLearner:
    """The agent a configuration describes, sized for ``env`` (starting from its rules, when it has some)."""
    state_dim = gym.spaces.flatdim(env.observation_space)  # flattened, as the agents read it
    params = dict(config.resolved)
    if config.agent == "bp":
        return BPQLearner(state_dim, int(env.action_space.n), seed=seed, **params)
    selection = "direct" if config.agent == "da" else "enumerate"
    preset = params.pop("preset")
    if isinstance(env.action_space, gym.spaces.Discrete):
        actions = {"n_actions": int(env.action_space.n)}
    else:
        actions = {"action_dim": int(env.action_space.shape[0])}
    agent = TDFalcon(state_dim, selection=selection, seed=seed, preset=preset, **actions, **params)
    if config.rules:
        agent.insert_rules(config.parsed_rules())
    return agent


def check_agent_fits(agent: object, env: gym.Env, name: str) -> None:
    """Refuse a saved agent that cannot act in ``env``: another state width or another kind of action."""
    width = int(env.observation_space.shape[0])
    world = _world_of(getattr(agent, "context", {}))
    hint = f" (it was trained in {world})" if world else ""
    if getattr(agent, "state_dim", width) != width:
        raise ParameterError(
            f"agent={name!r} reads {agent.state_dim} state values, but this environment gives {width}{hint}: "
            "name the environment it was trained in"
        )
    steering = getattr(agent, "continuous", False)
    if isinstance(env.action_space, gym.spaces.Discrete):
        if steering:
            raise ParameterError(
                f"agent={name!r} steers with a continuous action{hint}, but this environment takes "
                f"{env.action_space.n} discrete moves: use --env continuous (its default controller steers)"
            )
        if getattr(agent, "n_actions", env.action_space.n) != env.action_space.n:
            raise ParameterError(
                f"agent={name!r} chooses among {agent.n_actions} actions{hint}, but this environment offers "
                f"{env.action_space.n}"
            )
    elif not steering:
        raise ParameterError(
            f"agent={name!r} chooses among discrete moves{hint}, but this environment steers continuously: "
            "use --env discrete, or --controller moves in the continuous world"
        )


def _world_of(context: dict) -> str:
    env = context.get("env") if isinstance(context, dict) else None
    if not isinstance(env, dict):
        return ""
    kind = env.get("kind", "discrete")
    controller = env.get("controller") or ("steering" if kind == "continuous" else None)
    return f"the {kind} world" + (f" with {controller}" if controller else "") + f", {env.get('size')} cells a side"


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
