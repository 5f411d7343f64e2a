"""The minefield with continuous motion: a dynamic pymunk vehicle steered by a continuous action."""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np

from falcon_core.errors import ParameterError, check_choice, check_int, check_range
from physics_minefield.layout import Layout, check_field, draw_layout, layout_from_options
from physics_minefield.noise import noisy_distances, noisy_octant, parse_noise
from physics_minefield.sensors import ONE_HOT_BEARINGS, sonar_distances, sonar_readings
from physics_minefield.world import MINE, WALL, MinefieldWorld
from render.scene import Ray, Scene

SONAR_ANGLES = tuple(math.radians(a) for a in (-90, -45, 0, 45, 90))
BEARINGS = {"octant": 8, "fine": 16, "continuous": 2}
MAX_TURN = math.pi / 2  # radians per decision at action +-1


def heading_angle(octant: int) -> float:
    """Angle in radians (0 = +x, clockwise positive with y downward) of an octant heading 0..7 (0 = N)."""
    return (octant - 2) * math.pi / 4


def wrap_angle(angle: float) -> float:
    """The same direction as ``angle``, in [-pi, pi)."""
    return (angle + math.pi) % (2 * math.pi) - math.pi


class MinefieldContinuousEnv(gym.Env):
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

    ## Observation Space
    ``Box(0, 1, (5 + B,), float32)``:

    | Index | Observation | Min | Max |
    |-------|-------------|-----|-----|
    | 0-4 | sonar at -90 .. +90 deg: ``1 / max(d, 1)``, d in cells up to ``sonar_range`` | 1/sonar_range | 1 |
    | 5- | target bearing relative to the heading (B values, see below) | 0 | 1 |

    Bearing encodings: ``"octant"`` one-hot over 8 (B = 8), ``"fine"`` one-hot over 16 sectors
    (B = 16), ``"continuous"`` ((1 + sin)/2, (1 + cos)/2) of the relative angle (B = 2).

    ## Rewards
    Delayed (default): 1 on reaching the target, 0 otherwise. Immediate: ``1 / (1 + distance)``
    on other steps.

    ## Starting State
    As ``Minefield-v0``: the heading is the octant toward the target, diagonals snapped to N or S.

    ## Episode End
    ``terminated``: success, mine or wall; ``truncated``: ``max_steps`` decisions.

    ## Arguments
    ``size``, ``n_mines``, ``max_steps``, ``reward_scheme``, ``noise`` as ``Minefield-v0``;
    ``controller``, ``speed`` (cells/s), ``min_speed``, ``speed_control``,
    ``decision_seconds``, ``substeps``, ``sonar_range`` (cells), ``bearing``, ``target_radius``.

    ## Info
    ``action_mask`` (5 booleans; all True under steering), ``shortest_distance`` (straight-line
    distance to the target in moves of one cell), ``steps``, ``position``, ``heading``
    (radians), and at the end ``outcome`` in {"success", "mine", "wall", "timeout"}.

    ## Version History
    - v0: dynamic vehicle, steering or five moves, continuous sonar.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(
        self,
        render_mode: str | None = None,
        size: int = 16,
        n_mines: int = 10,
        max_steps: int = 30,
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
    ) -> None:
        check_field(size, n_mines)
        self.size, self.n_mines = size, n_mines
        self.max_steps = check_int("max_steps", max_steps, 1)
        self.reward_scheme = check_choice("reward_scheme", reward_scheme, ("delayed", "immediate"))
        self.controller = check_choice("controller", controller, ("steering", "moves"))
        self.speed = check_range("speed", speed, 0.0, 10.0, low_open=True)
        self.min_speed = check_range("min_speed", min_speed, 0.0, self.speed, low_open=True)
        self.speed_control = bool(speed_control)
        self.decision_seconds = check_range("decision_seconds", decision_seconds, 0.0, 10.0, low_open=True)
        self.substeps = check_int("substeps", substeps, 1, 1000)
        if self.speed * self.decision_seconds / self.substeps > 0.25:
            raise ParameterError(
                f"substeps={substeps} is too few: one substep moves {self.speed * self.decision_seconds / substeps:.2f}"
                " cells; expected at most 0.25 so that nothing tunnels (raise substeps)"
            )
        self.sonar_range = check_range("sonar_range", sonar_range, 1.0)
        self.bearing = check_choice("bearing", bearing, tuple(BEARINGS))
        self.target_radius = check_range("target_radius", target_radius, 0.05, 2.0)
        self.noise = parse_noise(noise)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ParameterError(f"render_mode={render_mode!r} is not allowed: expected None or 'rgb_array'")
        self.render_mode = render_mode
        self.frame_size = check_int("frame_size", frame_size, 16, 4096)
        if self.controller == "moves":
            self.action_space = gym.spaces.Discrete(5)
        else:
            self.action_space = gym.spaces.Box(-1.0, 1.0, (2 if self.speed_control else 1,), np.float32)
        self.observation_space = gym.spaces.Box(0.0, 1.0, (5 + BEARINGS[self.bearing],), np.float32)
        self.world = MinefieldWorld(size)
        self.layout: Layout | None = None
        self.angle = 0.0
        self.steps = 0
        self.outcome: str | None = None
        self.trail: list[tuple[float, float]] = []
        self._sonar: list[float] = []
        self._ends: list[tuple[float, float]] = []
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
        self.angle = heading_angle(self.layout.heading)
        self.steps, self.outcome = 0, None
        self.trail = [self.world.position]
        self._settle()
        return self._observation(), self._info()

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict]:
        if self.layout is None:
            raise RuntimeError("step() called before reset(): call env.reset() first")
        if self.outcome is not None:
            raise RuntimeError(f"step() called after the episode ended ({self.outcome}): call env.reset()")
        turn, speed, distance = self._command(action)
        self.angle = wrap_angle(self.angle + turn)
        duration = distance / speed
        velocity = (speed * math.cos(self.angle), speed * math.sin(self.angle))
        self.world.contacts.clear()
        for _ in range(self.substeps):
            self.world.drive(velocity, duration / self.substeps)
            if self.world.contacts or self._distance_to_target() <= self.target_radius:
                break
        self.world.body.velocity = (0.0, 0.0)
        self.steps += 1
        self.trail.append(self.world.position)
        terminated = truncated = False
        if MINE in self.world.contacts:
            self.outcome, terminated = "mine", True
        elif WALL in self.world.contacts:
            self.outcome, terminated = "wall", True
        elif self._distance_to_target() <= self.target_radius:
            self.outcome, terminated = "success", True
        elif self.steps >= self.max_steps:
            self.outcome, truncated = "timeout", True
        reward = 1.0 if self.outcome == "success" else 0.0
        if self.outcome is None and self.reward_scheme == "immediate":
            reward = 1.0 / (1.0 + self._distance_to_target())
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
    def _command(self, action: Any) -> tuple[float, float, float]:
        """(turn in radians, speed in cells/s, distance in cells) of one decision."""
        if self.controller == "moves":
            if not self.action_space.contains(action):
                raise ValueError(f"action={action!r} is not allowed: expected an integer in [0, 4]")
            turn = (int(action) - 2) * math.pi / 4
            octant = round((self.angle + turn) / (math.pi / 4))
            return turn, self.speed, math.sqrt(2.0) if octant % 2 else 1.0
        a = np.asarray(action, dtype=np.float64).reshape(-1)
        if a.shape != self.action_space.shape or not np.all(np.isfinite(a)):
            raise ValueError(f"action={action!r} is not allowed: expected {self.action_space.shape[0]} finite values")
        a = np.clip(a, -1.0, 1.0)
        speed = self.speed
        if self.speed_control:
            speed = self.min_speed + (self.speed - self.min_speed) * (a[1] + 1.0) / 2.0
        return float(a[0]) * MAX_TURN, speed, speed * self.decision_seconds

    def _distance_to_target(self) -> float:
        x, y = self.world.position
        return math.hypot(self.layout.target[0] - x, self.layout.target[1] - y)

    def _mask(self) -> np.ndarray:
        if self.controller == "steering":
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

    def _settle(self) -> None:
        """Sense, turning around first (without spending a step) when no move is valid."""
        if not self._mask().any():
            self.angle = wrap_angle(self.angle + math.pi)
        self._sense()

    def _sense(self) -> None:
        position = self.world.position
        directions = [(math.cos(self.angle + a), math.sin(self.angle + a)) for a in SONAR_ANGLES]
        distances, self._ends = sonar_distances(self.world, position, directions, self.sonar_range)
        tx, ty = self.layout.target
        relative = math.atan2(ty - position[1], tx - position[0]) - self.angle
        if self.noise:
            distances = noisy_distances(self.noise, distances, self.np_random)
        self._sonar = [max(r, 1.0 / self.sonar_range) for r in sonar_readings(distances, "continuous")]
        if self.bearing == "continuous":
            self._bearing = ((1.0 + math.sin(relative)) / 2.0, (1.0 + math.cos(relative)) / 2.0)
            return
        sectors = BEARINGS[self.bearing]
        sector = round(relative / (2 * math.pi / sectors)) % sectors
        if self.bearing == "octant":
            if self.noise:
                sector = noisy_octant(self.noise, sector, self.np_random)
            self._bearing = ONE_HOT_BEARINGS[sector]
        else:
            self._bearing = tuple(1.0 if i == sector else 0.0 for i in range(sectors))

    def _observation(self) -> np.ndarray:
        return np.array([*self._sonar, *self._bearing], dtype=np.float32)

    def _info(self) -> dict:
        info = {
            "action_mask": self._mask() if self.outcome is None else np.zeros(5, dtype=bool),
            "shortest_distance": math.dist(self.layout.target, self.layout.vehicle),
            "steps": self.steps,
            "position": self.world.position,
            "heading": self.angle,
        }
        if self.outcome is not None:
            info["outcome"] = self.outcome
        return info

    def scene(self, hud: str = "") -> Scene:
        """A plain description of the current state for ``render``."""
        position = self.world.position
        return Scene(
            size=self.size,
            mines=tuple((float(x), float(y)) for x, y in self.layout.mines),
            mine_radius=self.world.mine_radius,
            target=(float(self.layout.target[0]), float(self.layout.target[1])),
            vehicle=position,
            vehicle_radius=self.world.vehicle_radius,
            heading=self.angle,
            rays=tuple(Ray(position, end, reading) for end, reading in zip(self._ends, self._sonar)),
            trail=tuple(self.trail),
            hud=hud,
            outcome=self.outcome,
        )
