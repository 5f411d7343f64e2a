"""The minefield navigation task of the paper as a Gymnasium environment on a pymunk world."""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np

from falcon_core.errors import ParameterError, check_choice, check_int
from physics_minefield.layout import (
    HEADING_STEPS,
    Layout,
    chebyshev,
    check_field,
    draw_layout,
    layout_from_options,
)
from physics_minefield.motion import TURN_AROUND, destination, valid_moves
from physics_minefield.noise import noisy_distances, noisy_octant, parse_noise
from physics_minefield.sensors import ONE_HOT_BEARINGS, SONAR_OFFSETS, bearing_octant, sonar_distances, sonar_readings
from physics_minefield.world import MINE, MinefieldWorld
from render.scene import Ray, Scene

OBS_SONAR, OBS_BEARING = 5, 8
OUTCOMES = ("success", "mine", "timeout")


class MinefieldEnv(gym.Env):
    """Navigate an autonomous vehicle to a target through a field of mines (Tan 2007, section 4).

    ## Description
    A vehicle on a square field of ``size`` x ``size`` cells must reach a target without
    touching any of ``n_mines`` mines. Every episode draws a new field: the vehicle's cell,
    then the target's, then the mines', uniformly over free cells. The world is a pymunk
    space: mines are static circles at cell centres, the field is walled, and every move is
    swept through the space so that a mine contact is a real collision.

    ## Action Space
    ``Discrete(5)``: turn relative to the heading, then move one cell (diagonals allowed).

    | Num | Action | turn |
    |-----|--------|------|
    | 0 | LEFT_90 | -90 deg |
    | 1 | LEFT_45 | -45 deg |
    | 2 | STRAIGHT | 0 |
    | 3 | RIGHT_45 | +45 deg |
    | 4 | RIGHT_90 | +90 deg |

    Moves that would leave the field are invalid: ``info["action_mask"]`` marks the valid
    ones, and agents should choose among those (the paper's agents never see the others).
    An invalid action still spends a step: the vehicle turns but stays in its cell, bumping
    the edge. When no move is valid the vehicle turns 180 degrees without spending a step.

    ## Observation Space
    ``Box(0, 1, (13,), float32)``:

    | Index | Observation | Min | Max |
    |-------|-------------|-----|-----|
    | 0-4 | sonar at -90, -45, 0, +45, +90 deg: 1/d, d in moves to a mine or the edge | 1/(field diagonal) | 1 |
    | 5-12 | target bearing relative to the heading, one-hot over 8 octants | 0 | 1 |

    A sonar reads 1 for an adjacent mine or when facing the edge from the border cell.

    ## Rewards
    ``reward_scheme="delayed"`` (default): 1 on reaching the target, 0 otherwise.
    ``"immediate"``: as delayed at the end; on other steps ``1 / (1 + Chebyshev distance)``.

    ## Starting State
    Vehicle, target and mines drawn as above (or given by ``options={"layout": {...}}``).
    Heading: the octant toward the target, diagonals snapped to N or S.

    ## Episode End
    ``terminated``: the vehicle reaches the target (``outcome="success"``) or touches a mine
    (``"mine"``). ``truncated``: ``max_steps`` moves made (``"timeout"``).

    ## Arguments
    ``size`` (4-256, default 16), ``n_mines`` (default 10), ``max_steps`` (default 30),
    ``reward_scheme`` ("delayed" or "immediate"), ``sonar_mode`` ("grid" or "continuous"),
    ``render_mode`` (None or "rgb_array"), ``frame_size`` (pixels, default 512),
    ``noise`` (a sensor-noise spec of ``physics_minefield.noise``, default none).

    ## Info
    ``action_mask`` (5 booleans), ``shortest_distance`` (Chebyshev, start to target),
    ``steps``, ``cell``, ``heading``, and at the end ``outcome``.

    ## Version History
    - v0: the paper's task on a pymunk world, grid-faithful sonar.

    >>> env = MinefieldEnv()
    >>> obs, info = env.reset(seed=0)
    >>> obs.shape, obs.dtype, int(info["action_mask"].sum()) > 0
    ((13,), dtype('float32'), True)
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(
        self,
        render_mode: str | None = None,
        size: int = 16,
        n_mines: int = 10,
        max_steps: int = 30,
        reward_scheme: str = "delayed",
        sonar_mode: str = "grid",
        frame_size: int = 512,
        noise: str = "",
    ) -> None:
        check_field(size, n_mines)
        self.noise = parse_noise(noise)
        self.size = size
        self.n_mines = n_mines
        self.max_steps = check_int("max_steps", max_steps, 1)
        self.reward_scheme = check_choice("reward_scheme", reward_scheme, ("delayed", "immediate"))
        self.sonar_mode = check_choice("sonar_mode", sonar_mode, ("grid", "continuous"))
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ParameterError(f"render_mode={render_mode!r} is not allowed: expected None or 'rgb_array'")
        self.render_mode = render_mode
        self.frame_size = check_int("frame_size", frame_size, 16, 4096)
        self.action_space = gym.spaces.Discrete(5)
        self.observation_space = gym.spaces.Box(0.0, 1.0, (OBS_SONAR + OBS_BEARING,), np.float32)
        self.world = MinefieldWorld(size)
        self._sonar_range = 2.0 * size  # moves: every ray meets a wall well within this
        self.layout: Layout | None = None
        self.cell = (0, 0)
        self.heading = 0
        self.steps = 0
        self.outcome: str | None = None
        self.trail: list[tuple[float, float]] = []
        self._mask = np.ones(5, dtype=bool)
        self._sonar_ends: list[tuple[float, float]] = []
        self._sonar: list[float] = []
        self._bearing: tuple[float, ...] = ()

    # ----------------------------------------------------------------- gymnasium API
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        options = options or {}
        if "layout" in options:
            self.layout = layout_from_options(options["layout"], self.size)
        else:
            self.layout = draw_layout(self.np_random, self.size, self.n_mines)
        self.world.set_field(self.layout.mines, self.layout.vehicle)
        self.cell, self.heading = self.layout.vehicle, self.layout.heading
        self.steps = 0
        self.outcome = None
        self.trail = [self.world.position]
        self._settle()
        return self._observation(), self._info()

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict]:
        if self.layout is None:
            raise RuntimeError("step() called before reset(): call env.reset() first")
        if self.outcome is not None:
            raise RuntimeError(f"step() called after the episode ended ({self.outcome}): call env.reset()")
        if not self.action_space.contains(action):
            raise ValueError(f"action={action!r} is not allowed: expected an integer in [0, 4]")
        action = int(action)
        if self._mask[action]:
            self.cell, self.heading = destination(self.cell, self.heading, action)
            self.world.sweep_move(self.cell)
        else:
            _, self.heading = destination(self.cell, self.heading, action)
        self.steps += 1
        self.trail.append(self.world.position)
        terminated = truncated = False
        if MINE in self.world.contacts:
            self.outcome, terminated = "mine", True
        elif self.cell == self.layout.target:
            self.outcome, terminated = "success", True
        elif self.steps >= self.max_steps:
            self.outcome, truncated = "timeout", True
        reward = self._reward()
        if self.outcome is None:
            self._settle()
        else:
            self._sense()
        return self._observation(), reward, terminated, truncated, self._info()

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array":
            return None
        from render.draw import draw_scene

        return draw_scene(self.scene(), self.frame_size)

    # ----------------------------------------------------------------- hooks
    def _reward(self) -> float:
        if self.outcome == "success":
            return 1.0
        if self.outcome is not None or self.reward_scheme == "delayed":
            return 0.0
        return 1.0 / (1.0 + chebyshev(self.cell, self.layout.target))

    def _settle(self) -> None:
        """Sense, and turn around (without spending a step) while no move is valid."""
        self._mask = valid_moves(self.cell, self.heading, self.size)
        if not self._mask.any():
            self.heading = (self.heading + TURN_AROUND) % 8
            self._mask = valid_moves(self.cell, self.heading, self.size)
        self._sense()

    def _sense(self) -> None:
        directions = [HEADING_STEPS[(self.heading + turn) % 8] for turn in SONAR_OFFSETS]
        position = self.world.position
        distances, self._sonar_ends = sonar_distances(self.world, position, directions, self._sonar_range)
        relative = bearing_octant(self.cell, self.layout.target, self.heading)
        if self.noise:
            distances = noisy_distances(self.noise, distances, self.np_random)
            relative = relative if relative is None else noisy_octant(self.noise, relative, self.np_random)
        self._sonar = sonar_readings(distances, self.sonar_mode)
        self._bearing = (0.0,) * OBS_BEARING if relative is None else ONE_HOT_BEARINGS[relative]

    def _observation(self) -> np.ndarray:
        return np.array([*self._sonar, *self._bearing], dtype=np.float32)

    def _info(self) -> dict:
        info = {
            "action_mask": self._mask.copy() if self.outcome is None else np.zeros(5, dtype=bool),
            "shortest_distance": chebyshev(self.layout.vehicle, self.layout.target),
            "steps": self.steps,
            "cell": self.cell,
            "heading": self.heading,
        }
        if self.outcome is not None:
            info["outcome"] = self.outcome
        return info

    def scene(self, hud: str = "") -> Scene:
        """A plain description of the current state for ``render`` (no pymunk objects)."""
        position = self.world.position
        rays = tuple(Ray(position, (float(e[0]), float(e[1])), float(r)) for e, r in zip(self._sonar_ends, self._sonar))
        return Scene(
            size=self.size,
            mines=tuple((float(x), float(y)) for x, y in self.layout.mines),
            mine_radius=self.world.mine_radius,
            target=(float(self.layout.target[0]), float(self.layout.target[1])),
            vehicle=position,
            vehicle_radius=self.world.vehicle_radius,
            heading=math.atan2(HEADING_STEPS[self.heading][1], HEADING_STEPS[self.heading][0]),
            rays=rays,
            trail=tuple(self.trail),
            hud=hud,
            outcome=self.outcome,
        )
