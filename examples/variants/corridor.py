"""An environment written from scratch, with nothing of the minefield: a corridor to walk to its far end.

It shows what any Gymnasium environment needs to run in the lab: a bounded Box observation (here in
[-1, 1], which the lab scales into [0, 1]), a Discrete action, and ``info["is_success"]`` at the end.
Run it:  minefield train --env examples/variants/corridor.py:Corridor-v0 --env-arg length=8 --preset paper
(the paper's parameters learn it; the default's, measured on the minefield, do not: see docs/extending.md)
"""

import gymnasium as gym
import numpy as np


class Corridor(gym.Env):
    """Start at one end of a corridor of ``length`` cells; step back, stay or forward; reach the far end within
    ``2 * length`` steps. The observation is the position and a noisy echo of it, both in [-1, 1]."""

    def __init__(self, length: int = 6, echo: float = 0.1) -> None:
        if not isinstance(length, int) or length < 2:
            raise ValueError(f"length={length!r} is not allowed: expected an integer >= 2")
        self.length, self.echo = length, echo
        self.observation_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.action_space = gym.spaces.Discrete(3)
        self.position = 0

    def _observation(self) -> np.ndarray:
        place = 2.0 * self.position / self.length - 1.0
        echo = np.clip(place + self.echo * self.np_random.standard_normal(), -1.0, 1.0)
        return np.array([place, echo], dtype=np.float32)

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        self.position = 0
        return self._observation(), {}

    def step(self, action: int) -> tuple[np.ndarray, float, bool, bool, dict]:
        self.position = int(np.clip(self.position + int(action) - 1, 0, self.length))
        done = self.position == self.length
        return self._observation(), float(done), done, False, {"is_success": done}


if "Corridor-v0" not in gym.registry:
    gym.register("Corridor-v0", entry_point=Corridor, max_episode_steps=12)
