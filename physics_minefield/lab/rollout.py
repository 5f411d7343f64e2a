"""The one episode loop of the lab (the paper's Table 1): sense, act, step, learn, until the episode ends.

Training, greedy evaluation, the scripted rule and recording all play episodes through
``play``: it calls the agent and the environment in one order (act, step, learn), and times the
agent and the whole step.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import gymnasium as gym
import numpy as np

from falcon_core import Decision
from falcon_core.agent import Agent
from physics_minefield.lab.environments import outcome
from physics_minefield.lab.world_errors import step_error


@dataclass
class Episode:
    """What one episode gave: its last step's info (outcome, steps, ...) and what it cost."""

    info: dict  # the info of the last step: "outcome", "steps", "shortest_distance", the pose
    outcome: str  # how it ended (``environments.outcome``: the environment's word, or Gymnasium's is_success)
    reward: float  # the return: the sum of its rewards
    agent_ns: int  # nanoseconds in the agent (act, and learn when learning)
    cycle_ns: int  # nanoseconds of the whole steps (the environment and the agent)
    decisions: int  # calls of act
    explored: int  # of which explored (a random action)


#: called after every environment step with the action taken, the decision behind it and the step's info; a true
#: return stops the episode there (``play`` returns it as "cut")
StepHook = Callable[[object, Decision, dict], bool | None]
CUT = "cut"  # the outcome of an episode stopped before it ended (a step budget spent, or a hook's stop)


def play(
    agent: Agent,
    env: gym.Env,
    obs: object,
    info: dict,
    *,
    learn: bool = True,
    explore: bool = True,
    after_step: StepHook | None = None,
    steps: int | None = None,
) -> Episode:
    """Play one episode from ``obs`` and ``info`` (just after a reset); learn every transition if ``learn``.

    A time-out is passed to ``learn`` as ``truncated`` with the next state's true mask, so the
    agent's own ``timeout`` setting decides whether it ends the episode. After ``steps`` steps (or when
    ``after_step`` returns True) the episode stops where it is, its outcome "cut".
    """
    begin = getattr(agent, "begin_episode", None)  # an agent with a memory of the episode starts it afresh
    if begin is not None:
        begin()
    clock = time.perf_counter_ns
    t0 = clock()
    action = agent.act(obs, info.get("action_mask"), explore=explore)
    agent_ns = cycle_ns = clock() - t0
    decision, decisions, explored = agent.last_decision, 1, int(agent.last_decision.explored)
    total = 0.0
    result = None
    while True:
        t1 = clock()
        env_action = to_env_action(env, action)
        try:  # the step is user code: what it raises, or a return that breaks Gymnasium's API, is one line
            result = env.step(env_action)
            next_obs, reward, terminated, truncated, info = result
            t2 = clock()
            total += float(reward)
            done = terminated or truncated
            next_mask = None if terminated else info.get("action_mask")  # a time-out keeps its true mask
        except Exception as error:  # with what the step returned when the error is this frame's own (reading it)
            raise step_error(error, env, result if error.__traceback__.tb_next is None else None) from None
        next_action = None
        if learn:
            agent.learn(obs, action, reward, next_obs, terminated, next_mask, truncated=truncated)
        if not done:
            next_action = agent.act(next_obs, next_mask, explore=explore)
        t3 = clock()
        agent_ns += t3 - t2
        cycle_ns += t3 - t1
        stop = after_step is not None and after_step(action, decision, info)  # the environment as the step left it
        if done:
            return Episode(info, outcome(info, terminated, truncated), total, agent_ns, cycle_ns, decisions, explored)
        if stop or decisions == steps:
            return Episode(info, CUT, total, agent_ns, cycle_ns, decisions, explored)
        decisions += 1
        decision = agent.last_decision
        explored += int(decision.explored)
        obs, action = next_obs, next_action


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
