"""What every minefield environment shares: the episode loop, episode ends, info, rendering.

Subclasses supply small hooks (start the vehicle, carry out an action, sense, the valid-move mask, its pose
in info) rather than copying the loop; a user's variant overrides the public ones: ``reward`` here, and the
continuous world's ``water_velocity``, ``draw_field`` (where the vehicle, the target and the
mines go) and ``obstacles`` (solid shapes beside the mines).

What those hooks may read (public, in both worlds): ``position``, ``heading_radians``, ``target`` and
``distance_to_target`` (properties, in cells), ``outcome`` (how the step just taken ended the episode:
"success", "mine", "wall" or "timeout"; None while it goes on), ``steps`` (decisions taken this episode),
``layout`` (the field: ``layout.mines``, ``layout.vehicle``, ``layout.target``), ``size``, ``max_steps``,
``np_random`` (the episode's field generator) and the arguments the world was made with (``n_mines``,
``noise``, ...). The grid world adds ``cell`` and ``heading`` (an octant, 0 = up, clockwise); the continuous
world adds ``angle`` (radians) and ``world.position``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np

from physics_minefield.errors import Integer, MinefieldError, OneOf, check
from physics_minefield.filtering import RayFilter
from physics_minefield.layout import Layout, check_field, draw_layout, layout_from_options
from physics_minefield.mapping import ONE_MOVE, OccupancyMap
from physics_minefield.noise import noisy_distances, parse_noise
from physics_minefield.obstacles import Obstacle
from physics_minefield.world import MINE, MINE_RADIUS, WALL, MinefieldWorld
from render.scene import Ray, Scene

DEFAULT_MAX_STEPS = 30  # decisions before a time-out, as in the paper


RESET_OPTIONS = ("layout",)  # what ``reset(options=...)`` takes


def check_options(options: object) -> Mapping:
    """``reset``'s options as a mapping of known keys (None: none); a misspelt key is refused, never ignored."""
    if options is None:
        return {}
    if not isinstance(options, Mapping):
        raise MinefieldError(f"options={options!r} is not allowed: expected None or a dict such as {{'layout': ...}}")
    unknown = sorted(str(key) for key in options if key not in RESET_OPTIONS)
    if unknown:
        raise MinefieldError(f"options has unknown key {unknown[0]!r}: expected {', '.join(RESET_OPTIONS)}")
    return options


class MinefieldBase(gym.Env):
    """The episode loop of the minefield task; subclasses supply the motion and the sensing (the module's docstring
    lists what a variant's hooks may read)."""

    #: render_fps: the decision rate (one frame per decision); here the screen time of one move in the package's
    #: own videos, 0.2 s, and in the continuous world its simulated seconds per decision
    metadata = {"render_modes": ["rgb_array"], "render_fps": 5}

    def __init__(
        self,
        render_mode: str | None,
        size: int,
        n_mines: int,
        max_steps: int | None,
        reward_scheme: str,
        noise: str,
        frame_size: int,
        sonar_filter: int | str = 1,
        map_posterior: bool = False,
    ) -> None:
        check_field(size, n_mines)
        self.size, self.n_mines = size, n_mines
        self.max_steps = check("max_steps", DEFAULT_MAX_STEPS if max_steps is None else max_steps, Integer(1))
        self.reward_scheme = check("reward_scheme", reward_scheme, OneOf(("delayed", "immediate")))
        self.noise = parse_noise(noise)
        if sonar_filter != "map" and not Integer(1, 100).accepts(sonar_filter):
            raise MinefieldError(
                f"sonar_filter={sonar_filter!r} is not allowed: expected an integer in [1, 100] (the line filter's "
                "readings) or 'map' (the occupancy-grid filter)"
            )
        self.sonar_filter = sonar_filter
        if sonar_filter != 1 and not any(model.kind.acts_on == "sonar" for model in self.noise):
            raise MinefieldError(
                f"sonar_filter={sonar_filter!r} has no effect without sonar noise: it filters noisy readings; "
                "give noise='sonar_gauss=...' (or another sonar model), or leave sonar_filter at 1"
            )
        if not isinstance(map_posterior, (bool, np.bool_)):
            raise MinefieldError(f"map_posterior={map_posterior!r} is not allowed: expected True or False")
        if map_posterior and sonar_filter != "map":
            raise MinefieldError(
                f"map_posterior=True is not allowed with sonar_filter={sonar_filter!r}: it shows the map filter's "
                "posterior; give sonar_filter='map'"
            )
        self.map_posterior = bool(map_posterior)
        self._adjacent: list[float] = []  # each ray's posterior probability of an adjacent obstacle (map_posterior)
        self._ray_filter: RayFilter | OccupancyMap = (
            OccupancyMap(size, n_mines, MINE_RADIUS, self.noise) if sonar_filter == "map" else RayFilter(sonar_filter)
        )
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise MinefieldError(f"render_mode={render_mode!r} is not allowed: expected None or 'rgb_array'")
        self.render_mode = render_mode
        self._max_steps_given = max_steps is not None
        self.frame_size = check("frame_size", frame_size, Integer(16, 4096))
        self._world: MinefieldWorld | None = None  # the pymunk space, built when first needed (reset)
        self.layout: Layout | None = None
        self.steps = 0
        self.outcome: str | None = None
        self.trail: list[tuple[float, float]] = []
        self._mask = np.ones(5, dtype=bool)
        self._sonar: list[float] = []
        self._sonar_ends: list[tuple[float, float]] = []
        self._sensed_ends: list[tuple[float, float]] | None = None  # where noisy readings put the obstacles
        self._bearing: tuple[float, ...] = ()
        self.noise_random: np.random.Generator | None = None  # the noise draws; apart from the field drawing
        self.noise_state: dict[str, dict] = {}  # the stateful noise models' states, by name; emptied at every reset
        if isinstance(self._ray_filter, OccupancyMap):
            self._ray_filter.states = self.noise_state  # a stateful model's likelihood reads its state
        self._invalid = False

    @property
    def world(self) -> MinefieldWorld:
        """The pymunk world of the field, built on first use: making an environment only to check its
        arguments (as the lab does for a configuration) builds no physics."""
        if self._world is None:
            self._world = MinefieldWorld(self.size)
        return self._world

    # ----------------------------------------------------------------- gymnasium API
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        if seed is not None or self.noise_random is None:
            self.noise_random = np.random.Generator(np.random.PCG64(self.np_random.bit_generator.seed_seq.spawn(1)[0]))
        options = check_options(options)
        self.noise_state.clear()
        if "layout" in options:
            self.layout = layout_from_options(options["layout"], self.size)
        else:
            self.layout = self.draw_field(self.np_random)
        self.world.set_field(self.layout.mines, self.layout.vehicle)
        placed = self.obstacles()
        if placed or self.world.obstacle_shapes():
            self.world.set_obstacles(placed)
        self._ray_filter.clear((self.layout.vehicle, self.layout.target))
        self._start()
        self.steps, self.outcome = 0, None
        self.trail = [self.world.position]
        self._settle()
        return self._observation(), self._info()

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict]:
        if self.layout is None:
            raise RuntimeError("step() called before reset(): call env.reset() first")
        if self.outcome is not None:
            raise RuntimeError(f"step() called after the episode ended ({self.outcome}): call env.reset()")
        self.world.contacts.clear()
        self._invalid = False
        self._carry_out(action)
        self.steps += 1
        self.trail.append(self.world.position)
        if MINE in self.world.contacts:
            self.outcome = "mine"
        elif WALL in self.world.contacts:
            self.outcome = "wall"
        elif self._at_target():
            self.outcome = "success"
        elif self.steps >= self.max_steps:
            self.outcome = "timeout"
        reward = self.reward()
        terminated = self.outcome in ("success", "mine", "wall")
        if terminated:
            self._sense()
        else:
            self._settle()  # a time-out is no terminal state: it keeps its true mask
        return self._observation(), reward, terminated, self.outcome == "timeout", self._info()

    def draw_field(self, rng: np.random.Generator) -> Layout:
        """A new field: the vehicle's cell, the target's and the mines' (``physics_minefield.layout.Layout``),
        drawn from ``rng`` (the environment's own field stream). The stock rule draws each uniformly over the
        free cells; a variant with placement rules of its own overrides this."""
        return draw_layout(rng, self.size, self.n_mines)

    def obstacles(self) -> Sequence[Obstacle]:
        """The obstacles of the new field (``physics_minefield.obstacles.Obstacle``), asked for at every reset
        once ``layout`` is drawn: none in the stock worlds; a variant with walls or moving objects returns
        them."""
        return ()

    def reward(self) -> float:
        """The reward of the step just taken (``outcome`` is set when the step ended the episode): 1 at the
        target, and under ``reward_scheme="immediate"`` 1 / (1 + distance) on the way. A variant overrides
        this for a reward of its own."""
        if self.outcome == "success":
            return 1.0
        if self.outcome is None and self.reward_scheme == "immediate":
            return 1.0 / (1.0 + self._distance_to_target())
        return 0.0

    # ----------------------------------------------------------------- what a variant's hooks may read
    @property
    def position(self) -> tuple[float, float]:
        """The vehicle's position in cells, (x, y), y downward (a grid cell (i, j) lies at (i, j))."""
        return tuple(float(v) for v in self.world.position)  # type: ignore[return-value]

    @property
    def heading_radians(self) -> float:
        """The vehicle's heading in radians: 0 along +x, clockwise positive (y downward)."""
        return float(self._heading_angle())

    @property
    def target(self) -> tuple[float, float]:
        """The target's position in cells, (x, y)."""
        return tuple(float(v) for v in self.layout.target)  # type: ignore[return-value]

    @property
    def distance_to_target(self) -> float:
        """The distance to the target: in moves in the grid world, in cells (straight line) in the continuous one."""
        return float(self._distance_to_target())

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array":
            gym.logger.warn(
                "render() was called without a render mode: pass render_mode='rgb_array' when making the environment"
            )
            return None
        if self.layout is None:
            raise RuntimeError("render() called before reset(): call env.reset() first")
        from render.draw import draw_scene

        return draw_scene(self.scene(), self.frame_size)

    def adopt_time_limit(self, limit: int) -> None:
        """Make the episode horizon one number: a ``TimeLimit`` of ``limit`` steps sets ``max_steps``.

        The environment ends an episode itself (with ``outcome="timeout"``) at ``max_steps``; a
        ``TimeLimit`` of another length would cut episodes without an outcome, so a ``max_steps``
        given too that disagrees is refused.
        """
        if limit == self.max_steps:
            return
        if self._max_steps_given:
            raise MinefieldError(
                f"max_episode_steps={limit} and max_steps={self.max_steps} disagree: the environment ends an "
                "episode at max_steps; give one of the two, or the same number to both"
            )
        self.max_steps = check("max_episode_steps", limit, Integer(1))

    # ----------------------------------------------------------------- hooks
    def _start(self) -> None:
        """Set the vehicle's pose from ``self.layout`` (the world has placed its body)."""
        raise NotImplementedError

    def _carry_out(self, action: Any) -> None:
        """Check ``action`` and move the vehicle through the world; contacts land in ``world.contacts``."""
        raise NotImplementedError

    def _at_target(self) -> bool:
        raise NotImplementedError

    def _distance_to_target(self) -> float:
        """Distance to the target in moves (for the immediate reward)."""
        raise NotImplementedError

    def _valid_moves(self) -> np.ndarray:
        """Boolean mask of the actions offered now (5 entries)."""
        raise NotImplementedError

    def _turn_around(self) -> None:
        """Turn 180 degrees without spending a step (when no move is valid)."""
        raise NotImplementedError

    def _sense(self) -> None:
        """Set ``_sonar``, ``_sonar_ends`` (``_sensed_ends`` under noise) and ``_bearing`` from the world."""
        raise NotImplementedError

    def _noisy(self, directions: Sequence[tuple[float, float]], distances: list[float], limit: float) -> list[float]:
        """The ray distances as the noisy sonar reports them, through the sonar filter (``limit``: the range)."""
        noisy = noisy_distances(self.noise, distances, self.noise_random, self.noise_state)
        if not any(model.level for model in self.noise):
            self._adjacent = [float(d <= ONE_MOVE) for d in noisy]  # exact readings: certain (map_posterior)
            return noisy  # level 0 stays exactly the noiseless environment
        filtered = self._ray_filter(self.world.position, directions, noisy, limit)
        if self.map_posterior:
            self._adjacent = self._ray_filter.adjacent.tolist()
        if any(model.kind.after_filter for model in self.noise):  # models that disturb what the filter reports
            filtered = noisy_distances(self.noise, filtered, self.noise_random, self.noise_state, after_filter=True)
        return filtered

    def _sensed(self, directions: list, noisy: list[float], limit: float) -> list:
        """Where noisy ray distances put the obstacles (``directions`` one move or cell long each; a dropped-out
        ray, which sees nothing, reaches ``limit``)."""
        x, y = self.world.position
        return [(x + dx * min(d, limit), y + dy * min(d, limit)) for (dx, dy), d in zip(directions, noisy)]

    def _heading_angle(self) -> float:
        """The heading in radians, 0 = +x, clockwise positive (y downward)."""
        raise NotImplementedError

    def _shortest_distance(self) -> float:
        raise NotImplementedError

    def _pose(self) -> dict:
        """Entries of ``info`` that describe the vehicle's pose."""
        raise NotImplementedError

    # ----------------------------------------------------------------- shared helpers
    def _settle(self) -> None:
        """Find the valid moves, turning around first when there are none, then sense."""
        self._mask = self._valid_moves()
        if not self._mask.any():
            self._turn_around()
            self._mask = self._valid_moves()
        self._sense()

    def _observation(self) -> np.ndarray:
        if self.map_posterior:
            return np.array([*self._sonar, *self._bearing, *self._adjacent], dtype=np.float32)
        return np.array([*self._sonar, *self._bearing], dtype=np.float32)

    def _observation_box(self, width: int, rays: int = 5) -> gym.spaces.Box:
        """The observation space of ``width`` sensor entries in [0, 1], and one a ray (of ``rays``) with
        ``map_posterior``."""
        return gym.spaces.Box(0.0, 1.0, (width + (rays if self.map_posterior else 0),), np.float32)

    def _info(self) -> dict:
        info = {
            "action_mask": self.action_masks().astype(np.int8),  # int8, as Discrete.sample(mask=...) wants it
            "invalid_action": self._invalid,
            "shortest_distance": self._shortest_distance(),
            "steps": self.steps,
            **self._pose(),
        }
        if self.outcome is not None:
            info["outcome"] = self.outcome
        return info

    def action_masks(self) -> np.ndarray:
        """The valid actions now as 5 booleans (the method name is the one sb3-contrib's MaskablePPO looks for).

        After a terminating step no action follows; the mask is then the moves that would be valid
        from the final pose (every move when none would be), so it is never empty, and a vector
        environment's client may sample from it at any step (its action is ignored by the reset).
        """
        if self.outcome in ("success", "mine", "wall"):
            final = self._valid_moves()
            return final.copy() if final.any() else np.ones(5, dtype=bool)
        return self._mask.copy()

    def scene(self, hud: str = "") -> Scene:
        """A plain description of the current state for ``render`` (no pymunk objects)."""
        return scene_of(self, hud)


def scene_of(env: MinefieldBase, hud: str) -> Scene:
    """The scene of a minefield world as it is now: the field, the vehicle, its rays, trail and map, and ``hud``."""
    position = env.world.position
    sensed = env._sensed_ends or [None] * len(env._sonar)
    rays = tuple(
        Ray(position, (float(e[0]), float(e[1])), float(r), None if s is None else (float(s[0]), float(s[1])))
        for e, r, s in zip(env._sonar_ends, env._sonar, sensed)
    )
    occupancy = env._ray_filter.occupancy.tolist() if isinstance(env._ray_filter, OccupancyMap) else ()
    return Scene(
        size=env.size,
        mines=tuple((float(x), float(y)) for x, y in env.layout.mines),
        mine_radius=env.world.mine_radius,
        target=env.target,
        vehicle=position,
        vehicle_radius=env.world.vehicle_radius,
        heading=env._heading_angle(),
        rays=rays,
        trail=tuple(env.trail),
        hud=hud,
        outcome=env.outcome,
        occupancy=tuple(map(tuple, occupancy)),
        obstacles=tuple(env.world.obstacle_shapes()),
    )
