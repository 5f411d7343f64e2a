"""The minefield navigation task of the paper as a Gymnasium environment on a pymunk world."""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np

from physics_minefield.base import MinefieldBase
from physics_minefield.errors import OneOf, check
from physics_minefield.layout import HEADING_STEPS, chebyshev
from physics_minefield.motion import TURN_AROUND, destination, discrete_action, valid_moves
from physics_minefield.noise import bearing_shift
from physics_minefield.sensors import ONE_HOT_BEARINGS, SONAR_OFFSETS, bearing_octant, sonar_distances, sonar_readings

OBS_SONAR, OBS_BEARING = 5, 8
SONAR_DIRECTIONS = tuple(tuple(HEADING_STEPS[(h + turn) % 8] for turn in SONAR_OFFSETS) for h in range(8))


class MinefieldEnv(MinefieldBase):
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
    (``"mine"``). ``truncated``: ``max_steps`` moves made (``"timeout"``); a time-out is not a
    terminal state, so its ``action_mask`` is the true one. (A move off the field is not offered,
    so the stock field ends no episode on a wall; a variant's ``obstacles()`` are not masked: a move into
    one is offered and ends the episode with ``"wall"``.) The environment owns the
    horizon: ``gymnasium.make(..., max_steps=N)`` or ``max_episode_steps=N`` (which sets
    ``max_steps``) both end the episode at step N with ``outcome="timeout"``; the two given with
    different values are refused.

    ## Arguments
    ``size`` (4-256, default 16), ``n_mines`` (default 10), ``max_steps`` (default 30),
    ``reward_scheme`` ("delayed" or "immediate"), ``sonar_mode`` ("grid" or "continuous"),
    ``render_mode`` (None or "rgb_array"), ``frame_size`` (pixels, default 512),
    ``noise`` (a sensor-noise spec of ``physics_minefield.noise``, default none),
    ``sonar_filter`` (1-100, default 1: under noise, each ray reports the mean of its last
    ``sonar_filter`` readings along the same line, see ``physics_minefield.filtering``; or
    ``"map"``: an occupancy grid of the field, see ``physics_minefield.mapping``), ``map_posterior``
    (default False; behind the map, five more observation entries: each ray's probability that its
    first obstacle is adjacent).

    ## Info
    ``action_mask`` (5 values, int8 as ``action_space.sample(mask=...)`` wants them; after a
    terminating step, when no action follows, the moves valid from the final pose, so it is never
    empty; also ``env.action_masks()`` as booleans, as sb3-contrib's MaskablePPO reads it),
    ``invalid_action`` (the action was not offered: it spent a step turning in place),
    ``shortest_distance`` (Chebyshev, start to target),
    ``steps``, ``cell``, ``heading``, and at the end ``outcome``.

    Actions may be a Python int, a NumPy integer or a 0-d integer array (what a policy's
    ``predict`` returns for one observation).

    ## Version History
    - v0: the paper's task on a pymunk world, grid-faithful sonar. Package 0.2, the same
      observations, rewards and masks on every clean step (a recorded 20,000-step trajectory
      checks it): sensor noise draws from a generator of its own, the mask at a time-out is the
      true one, ``invalid_action`` in info, ``action_masks()``, 0-d integer actions accepted.
      Then the ``sonar_filter`` argument (its default, 1, changes nothing). Then, with the same
      dynamics: the mask in info as int8 and never empty, ``render_fps`` 5 (the decision rate of
      the package's videos), no registered ``TimeLimit`` (the environment's own ``max_steps`` is
      the one horizon, and ``max_episode_steps`` sets it).
      Then, with the same dynamics: arguments of a wrong type refused rather than coerced
      (``speed_control=1``, ``noise=5``), ``sonar_filter`` above 1 without sonar noise refused
      (it would change nothing), unknown ``reset`` options refused, and the spec states the
      horizon (``max_episode_steps``) for the wrappers that read it there.
      Then ``sonar_filter="map"``, the map filter, and ``map_posterior`` (the defaults unchanged).

    >>> env = MinefieldEnv()
    >>> obs, info = env.reset(seed=0)
    >>> obs.shape, obs.dtype, int(info["action_mask"].sum()) > 0
    ((13,), dtype('float32'), True)
    """

    def __init__(
        self,
        render_mode: str | None = None,
        size: int = 16,
        n_mines: int = 10,
        max_steps: int | None = None,
        reward_scheme: str = "delayed",
        sonar_mode: str = "grid",
        frame_size: int = 512,
        noise: str = "",
        sonar_filter: int | str = 1,
        map_posterior: bool = False,
    ) -> None:
        super().__init__(
            render_mode, size, n_mines, max_steps, reward_scheme, noise, frame_size, sonar_filter, map_posterior
        )
        self.sonar_mode = check("sonar_mode", sonar_mode, OneOf(("grid", "continuous")))
        self.action_space = gym.spaces.Discrete(5)
        self.observation_space = self._observation_box(OBS_SONAR + OBS_BEARING)
        self._sonar_range = 2.0 * size  # moves: every ray meets a wall well within this
        self.cell = (0, 0)
        self.heading = 0
        self._masks: dict[tuple[tuple[int, int], int], np.ndarray] = {}  # valid moves per (cell, heading)

    def _start(self) -> None:
        self.cell, self.heading = self.layout.vehicle, self.layout.heading

    def _carry_out(self, action: Any) -> None:
        action = discrete_action(action, 5)
        if self._mask[action]:
            self.cell, self.heading = destination(self.cell, self.heading, action)
            self.world.sweep_move(self.cell)
        else:
            self._invalid = True
            _, self.heading = destination(self.cell, self.heading, action)

    def _at_target(self) -> bool:
        return self.cell == self.layout.target

    def _distance_to_target(self) -> float:
        return float(chebyshev(self.cell, self.layout.target))

    def _valid_moves(self) -> np.ndarray:
        key = (self.cell, self.heading)
        mask = self._masks.get(key)
        if mask is None:
            mask = self._masks[key] = valid_moves(self.cell, self.heading, self.size)
            mask.flags.writeable = False
        return mask

    def _turn_around(self) -> None:
        self.heading = (self.heading + TURN_AROUND) % 8

    def _sense(self) -> None:
        directions = SONAR_DIRECTIONS[self.heading]
        distances, self._sonar_ends = sonar_distances(self.world, self.world.position, directions, self._sonar_range)
        relative = bearing_octant(self.cell, self.layout.target, self.heading)
        self._sensed_ends = None
        if self.noise:
            distances = self._noisy(directions, distances, self._sonar_range)
            self._sensed_ends = self._sensed(list(directions), distances, self._sonar_range)
            if relative is not None:
                relative = (relative + bearing_shift(self.noise, self.noise_random)) % 8
        self._sonar = sonar_readings(distances, self.sonar_mode)
        self._bearing = (0.0,) * OBS_BEARING if relative is None else ONE_HOT_BEARINGS[relative]

    def _heading_angle(self) -> float:
        dx, dy = HEADING_STEPS[self.heading]
        return math.atan2(dy, dx)

    def _shortest_distance(self) -> int:
        return chebyshev(self.layout.vehicle, self.layout.target)

    def _pose(self) -> dict:
        return {"cell": self.cell, "heading": self.heading}
