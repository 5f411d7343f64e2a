"""The minefield with continuous motion: a dynamic pymunk vehicle steered by a continuous action."""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np

from physics_minefield.base import MinefieldBase
from physics_minefield.currents import parse_current
from physics_minefield.errors import Integer, MinefieldError, OneOf, Real, check
from physics_minefield.motion import discrete_action
from physics_minefield.noise import bearing_shift
from physics_minefield.sensors import ONE_HOT_BEARINGS, sonar_distances, sonar_readings

SONAR_ANGLES = tuple(math.radians(a) for a in (-90, -45, 0, 45, 90))  # the default five rays


def sonar_angles(rays: int) -> tuple[float, ...]:
    """``rays`` ray directions in radians relative to the heading, evenly spread from -90 to +90 degrees."""
    return SONAR_ANGLES if rays == 5 else tuple(math.radians(-90.0 + 180.0 * i / (rays - 1)) for i in range(rays))


BEARINGS = {"octant": 8, "fine": 16, "continuous": 2}  # observation values of each bearing encoding
FLIP_ANGLE = {"octant": math.pi / 4, "fine": math.pi / 8, "continuous": math.pi / 4}  # radians of one bearing_flip
MAX_TURN = math.pi / 2  # radians per decision at action +-1
CONTROLLERS = ("steering", "moves", "differential", "bicycle")
TRACK = 0.5  # cells between the differential drive's wheels
WHEELBASE = 0.5  # cells between the bicycle model's axles
MAX_STEER = math.radians(35.0)  # the bicycle model's steering angle at action +-1


def heading_angle(octant: int) -> float:
    """Angle in radians (0 = +x, clockwise positive with y downward) of an octant heading 0..7 (0 = N)."""
    return (octant - 2) * math.pi / 4


def wrap_angle(angle: float) -> float:
    """The same direction as ``angle``, in [-pi, pi)."""
    return (angle + math.pi) % (2 * math.pi) - math.pi


class MinefieldContinuousEnv(MinefieldBase):
    """The minefield task with continuous motion in a pymunk world.

    ## Description
    The field, mines and target are drawn as in ``Minefield-v0``. The vehicle is a dynamic
    pymunk body driven at ``speed`` cells per second; each decision lasts
    ``decision_seconds`` and is simulated in ``substeps`` physics steps. Mines and walls are
    real collision shapes: touching a mine ends the episode with outcome ``"mine"``, touching a
    wall with ``"wall"``. The target is reached when the vehicle's centre comes within
    ``target_radius`` cells of the target's centre.

    ## Action Space
    ``controller="steering"`` (default): ``Box(-1, 1, (1,), float32)``, the heading change
    ``action * 90`` degrees, then a straight drive; with ``speed_control=True`` a second
    entry sets the speed from ``min_speed`` (-1) to ``speed`` (+1).
    ``controller="moves"``: ``Discrete(5)``, the five moves of ``Minefield-v0`` (turn by -90,
    -45, 0, +45, +90 degrees, then drive one move: 1 cell, or sqrt(2) on a diagonal) executed
    by the physics; ``info["action_mask"]`` marks the moves that stay on the field.
    ``controller="differential"``: ``Box(-1, 1, (2,), float32)``, the left and right wheel speeds
    (``speed`` at +1, backward at -1) of a differential drive with its wheels ``TRACK`` cells apart,
    for ``decision_seconds``: it turns at (left - right) / TRACK while it drives.
    ``controller="bicycle"``: ``Box(-1, 1, (2,), float32)``, the steering angle (``MAX_STEER`` at
    +-1) and the throttle (``min_speed`` at -1 to ``speed`` at +1) of a car-like bicycle model with
    axles ``WHEELBASE`` apart: it turns at v tan(angle) / WHEELBASE while it drives.
    ``current`` (a spec of ``physics_minefield.currents``, e.g. ``"vortex=0.3"``) carries the vehicle
    with the water at every physics substep, under every controller; a variant may override the
    ``water_velocity`` method instead.

    ## Observation Space
    ``Box(0, 1, (5 + B,), float32)``:

    | Index | Observation | Min | Max |
    |-------|-------------|-----|-----|
    | 0-4 | sonar at -90 .. +90 deg: ``1 / max(d, 1)``, d in cells up to ``sonar_range`` (0: no echo) | 0 | 1 |
    | 5- | target bearing relative to the heading (B values, see below) | 0 | 1 |

    With ``sonar_rays=R`` (odd, 3-31; default 5) the sonar has R rays evenly spread over -90 .. +90
    degrees, entries 0 to R - 1, and the bearing follows them.
    | last | with ``target_distance=True``: ``1 / max(d, 1)``, d the distance to the target in cells | 0 | 1 |

    Bearing encodings: ``"octant"`` one-hot over 8 (B = 8), ``"fine"`` one-hot over 16 sectors
    (B = 16), ``"continuous"`` ((1 + sin)/2, (1 + cos)/2) of the relative angle (B = 2).

    ## Rewards
    Delayed (default): 1 on reaching the target, 0 otherwise. Immediate: ``1 / (1 + distance)``
    on other steps.

    ## Starting State
    As ``Minefield-v0``: the heading is the octant toward the target, diagonals snapped to N or S.

    ## Episode End
    ``terminated``: success, mine or wall (``outcome`` "success", "mine", "wall"); ``truncated``:
    ``max_steps`` decisions ("timeout"); ``max_episode_steps`` sets ``max_steps``, as in ``Minefield-v0``.

    ## Arguments
    ``size``, ``n_mines``, ``max_steps``, ``reward_scheme``, ``noise``, ``sonar_filter`` as ``Minefield-v0``;
    ``controller``, ``speed`` (cells/s), ``min_speed``, ``speed_control``,
    ``decision_seconds``, ``substeps``, ``sonar_range`` (cells), ``bearing``, ``target_radius``.
    Steering outside [-1, 1] is refused, not clipped.

    ## Info
    ``action_mask`` (5 values, int8 as ``action_space.sample(mask=...)`` wants them; all 1 under
    steering; after a terminating step the moves valid from the final pose, never empty; also
    ``env.action_masks()`` as booleans), ``invalid_action`` (the move left the field), ``shortest_distance``
    (straight-line distance to the target in moves of one cell), ``steps``, ``position``,
    ``heading`` (radians), and at the end ``outcome`` in {"success", "mine", "wall", "timeout"}.

    ## Version History
    - v0: dynamic vehicle, steering or five moves, continuous sonar. Package 0.2, same dynamics:
      sensor noise draws from a generator of its own (the fields of a seed no longer depend on
      the noise), a dropped-out ray reads 0, ``bearing_flip`` acts on every bearing encoding,
      ``invalid_action`` in info, out-of-range steering refused. Then ``sonar_filter``. Then, with
      the same dynamics: the mask in info as int8 and never empty, ``render_fps`` one frame per
      simulated decision, no registered ``TimeLimit`` (``max_episode_steps`` sets ``max_steps``).
      Then, with the same dynamics: arguments of a wrong type refused rather than coerced
      (``speed_control=1``, ``noise=5``; ``speed_control`` with the five moves),
      ``sonar_filter`` above 1 without sonar noise refused (it would change nothing), unknown
      ``reset`` options refused, and the spec states the horizon (``max_episode_steps``) for the
      wrappers that read it there.
      Then ``sonar_filter="map"``, the map filter, and ``map_posterior`` (the defaults unchanged).
      Then the ``differential`` and ``bicycle`` controllers and the ``current``, ``target_distance`` and
      ``sonar_rays`` arguments (the defaults unchanged: still water, the same dynamics and observations).
    """

    def __init__(
        self,
        render_mode: str | None = None,
        size: int = 16,
        n_mines: int = 10,
        max_steps: int | None = None,
        reward_scheme: str = "delayed",
        controller: str = "steering",
        speed: float = 1.0,
        min_speed: float = 0.25,
        speed_control: bool = False,
        decision_seconds: float = 1.0,
        substeps: int = 8,
        sonar_range: float = 16.0,
        bearing: str = "octant",
        target_radius: float = 0.5,
        noise: str = "",
        frame_size: int = 512,
        sonar_filter: int | str = 1,
        map_posterior: bool = False,
        current: str = "",
        target_distance: bool = False,
        sonar_rays: int = 5,
    ) -> None:
        super().__init__(
            render_mode, size, n_mines, max_steps, reward_scheme, noise, frame_size, sonar_filter, map_posterior
        )
        self.controller = check("controller", controller, OneOf(CONTROLLERS))
        self._flow = parse_current(current)
        self.current = current
        self.speed = float(check("speed", speed, Real(0.0, 10.0, low_open=True)))
        self.min_speed = float(check("min_speed", min_speed, Real(0.0, self.speed, low_open=True)))
        if not isinstance(speed_control, (bool, np.bool_)):
            raise MinefieldError(f"speed_control={speed_control!r} is not allowed: expected True or False")
        self.speed_control = bool(speed_control)
        if self.speed_control and self.controller != "steering":
            raise MinefieldError(
                f"speed_control=True is not allowed with controller={self.controller!r}: it adds a speed action to "
                "steering (the five moves have none, the wheels and the throttle set the speed); use "
                "controller='steering'"
            )
        self.decision_seconds = float(check("decision_seconds", decision_seconds, Real(0.0, 10.0, low_open=True)))
        self.metadata = {**self.metadata, "render_fps": 1.0 / self.decision_seconds}  # one frame a decision, real time
        self.substeps = check("substeps", substeps, Integer(1, 1000))
        if self.speed * self.decision_seconds / self.substeps > 0.25:
            raise MinefieldError(
                f"substeps={substeps} is too few: one substep moves {self.speed * self.decision_seconds / substeps:.2f}"
                " cells; expected at most 0.25 so that nothing tunnels (raise substeps)"
            )
        self.sonar_range = float(check("sonar_range", sonar_range, Real(1.0)))
        self.bearing = check("bearing", bearing, OneOf(tuple(BEARINGS)))
        self.target_radius = float(check("target_radius", target_radius, Real(0.05, 2.0)))
        if self.controller == "moves":
            self.action_space = gym.spaces.Discrete(5)
        else:
            width = 2 if self.speed_control or self.controller != "steering" else 1
            self.action_space = gym.spaces.Box(-1.0, 1.0, (width,), np.float32)
        if not isinstance(target_distance, (bool, np.bool_)):
            raise MinefieldError(f"target_distance={target_distance!r} is not allowed: expected True or False")
        self.target_distance = bool(target_distance)
        self.sonar_rays = check("sonar_rays", sonar_rays, Integer(3, 31))
        if self.sonar_rays % 2 == 0:
            raise MinefieldError(f"sonar_rays={sonar_rays!r} is not allowed: expected an odd number (one ray ahead)")
        self.sonar_angles = sonar_angles(self.sonar_rays)
        width = self.sonar_rays + BEARINGS[self.bearing] + self.target_distance
        self.observation_space = self._observation_box(width, self.sonar_rays)
        self.angle = 0.0

    def _start(self) -> None:
        self.angle = heading_angle(self.layout.heading)

    def _carry_out(self, action: Any) -> None:
        if self.controller in ("steering", "moves"):
            turn, speed, distance = self._command(action)
            duration, turn_rate = distance / speed, 0.0
        else:
            turn, speed, turn_rate, duration = 0.0, *self._drive(action), self.decision_seconds
        self.angle = wrap_angle(self.angle + turn)
        dt = duration / self.substeps
        velocity = (speed * math.cos(self.angle), speed * math.sin(self.angle))
        flow = self.water_velocity(self.world.position)
        for _ in range(self.substeps):
            moved = velocity if flow is None else (velocity[0] + flow[0], velocity[1] + flow[1])
            self.world.drive(moved, dt)
            if self.world.contacts or self._at_target():
                break
            if turn_rate:
                self.angle = wrap_angle(self.angle + turn_rate * dt)
                velocity = (speed * math.cos(self.angle), speed * math.sin(self.angle))
            if flow is not None:
                flow = self.water_velocity(self.world.position)
        self.world.body.velocity = (0.0, 0.0)

    def water_velocity(self, position: tuple[float, float]) -> tuple[float, float] | None:
        """The water's velocity at ``position`` (cells per second, x and y), added to the vehicle's own at every
        physics substep: the ``current`` argument's field, or None (still water). A variant may override it."""
        return None if self._flow is None else self._flow(position, self.size)

    def _drive(self, action: Any) -> tuple[float, float]:
        """(forward speed in cells/s, turn rate in radians/s) of the differential drive or the bicycle model."""
        a = self._box_action(action)
        if self.controller == "differential":
            left, right = self.speed * a[0], self.speed * a[1]
            return (left + right) / 2.0, (left - right) / TRACK
        speed = self.min_speed + (self.speed - self.min_speed) * (a[1] + 1.0) / 2.0
        return speed, speed * math.tan(a[0] * MAX_STEER) / WHEELBASE

    def _box_action(self, action: Any) -> np.ndarray:
        """A continuous action as float64 values, refused unless it has the space's shape and lies in [-1, 1]."""
        a = np.asarray(action)
        a = a.astype(np.float64).reshape(-1) if a.dtype.kind in "iuf" else np.zeros(0)  # "0.5" is no action
        if a.shape != self.action_space.shape or not np.all(np.isfinite(a)) or np.any(np.abs(a) > 1.0):
            raise MinefieldError(
                f"action={action!r} is not allowed: expected {self.action_space.shape[0]} values in [-1, 1] "
                "(scale or clip the policy's output to the action space)"
            )
        return a

    def _at_target(self) -> bool:
        return self._distance_to_target() <= self.target_radius

    def _turn_around(self) -> None:
        self.angle = wrap_angle(self.angle + math.pi)

    def _heading_angle(self) -> float:
        return self.angle

    def _shortest_distance(self) -> float:
        return math.dist(self.layout.target, self.layout.vehicle)

    def _pose(self) -> dict:
        return {"position": self.world.position, "heading": self.angle}

    def _command(self, action: Any) -> tuple[float, float, float]:
        """(turn in radians, speed in cells/s, distance in cells) of one decision."""
        if self.controller == "moves":
            move = discrete_action(action, 5)
            self._invalid = not self._mask[move]
            turn = (move - 2) * math.pi / 4
            octant = round((self.angle + turn) / (math.pi / 4))
            return turn, self.speed, math.sqrt(2.0) if octant % 2 else 1.0
        a = self._box_action(action)
        speed = self.speed
        if self.speed_control:
            speed = self.min_speed + (self.speed - self.min_speed) * (a[1] + 1.0) / 2.0
        return float(a[0]) * MAX_TURN, speed, speed * self.decision_seconds

    def _distance_to_target(self) -> float:
        x, y = self.world.position
        return math.hypot(self.layout.target[0] - x, self.layout.target[1] - y)

    def _valid_moves(self) -> np.ndarray:
        if self.controller != "moves":
            return np.ones(5, dtype=bool)
        x, y = self.world.position
        out = []
        for turn in range(-2, 3):
            angle = self.angle + turn * math.pi / 4
            octant = round(angle / (math.pi / 4))
            length = math.sqrt(2.0) if octant % 2 else 1.0
            nx, ny = x + length * math.cos(angle), y + length * math.sin(angle)
            out.append(-0.5 < nx < self.size - 0.5 and -0.5 < ny < self.size - 0.5)
        return np.array(out)

    def _sense(self) -> None:
        position = self.world.position
        directions = [(math.cos(self.angle + a), math.sin(self.angle + a)) for a in self.sonar_angles]
        distances, self._sonar_ends = sonar_distances(self.world, position, directions, self.sonar_range)
        tx, ty = self.layout.target
        relative = math.atan2(ty - position[1], tx - position[0]) - self.angle
        self._sensed_ends = None
        if self.noise:
            distances = self._noisy(directions, distances, self.sonar_range)
            self._sensed_ends = self._sensed(directions, distances, self.sonar_range)
            relative += bearing_shift(self.noise, self.noise_random) * FLIP_ANGLE[self.bearing]
        floor = 1.0 / self.sonar_range  # the reading at the longest range; a dropped-out ray reads 0
        self._sonar = [r if r == 0.0 else max(r, floor) for r in sonar_readings(distances, "continuous")]
        if self.bearing == "continuous":
            self._bearing = ((1.0 + math.sin(relative)) / 2.0, (1.0 + math.cos(relative)) / 2.0)
        else:
            sectors = BEARINGS[self.bearing]
            sector = round(relative / (2 * math.pi / sectors)) % sectors
            if self.bearing == "octant":
                self._bearing = ONE_HOT_BEARINGS[sector]
            else:
                self._bearing = tuple(1.0 if i == sector else 0.0 for i in range(sectors))
        if self.target_distance:  # how far the target is, read as a sonar reads: 1 within one cell
            self._bearing = (*self._bearing, 1.0 / max(self._distance_to_target(), 1.0))
