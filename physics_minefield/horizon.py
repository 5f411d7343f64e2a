"""One episode horizon: ``gymnasium.make(..., max_episode_steps=N)`` sets the environment's own ``max_steps``.

Gymnasium's ``TimeLimit`` truncates without telling the environment, so an episode it cut
would carry no ``info["outcome"]``. The registrations add this wrapper outside the
``TimeLimit``: it hands the limit to the environment, which then ends the episode at the same
step itself, with ``outcome="timeout"``.
"""

from __future__ import annotations

import dataclasses

import gymnasium as gym
from gymnasium.utils import RecordConstructorArgs


class OneHorizon(gym.Wrapper, RecordConstructorArgs):
    """Pass the length of a ``TimeLimit`` inside this wrapper to the minefield environment it wraps."""

    def __init__(self, env: gym.Env) -> None:
        RecordConstructorArgs.__init__(self)
        gym.Wrapper.__init__(self, env)
        inner = env
        while isinstance(inner, gym.Wrapper):
            if isinstance(inner, gym.wrappers.TimeLimit):
                env.unwrapped.adopt_time_limit(inner._max_episode_steps)
                break
            inner = inner.env
        else:
            # no TimeLimit: the spec still states the horizon, for wrappers that read it there (TimeAwareObservation)
            spec = env.unwrapped.spec
            if spec is not None and spec.max_episode_steps is None:
                env.unwrapped.spec = dataclasses.replace(spec, max_episode_steps=env.unwrapped.max_steps)
