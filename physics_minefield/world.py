"""The pymunk world of the minefield: walls, mine circles and the vehicle body.

Mines are static sensor circles at cell centres, so touching one is reported by pymunk's
collision callback without a physical bounce; walls are four static segments on the field's
edge. Moves are swept with a radius query so that no move passes through a mine.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import pymunk

MINE_RADIUS = 0.35  # cells; mine + vehicle radius < sqrt(2)/2 keeps diagonal gaps free
VEHICLE_RADIUS = 0.15  # cells
VEHICLE, MINE, WALL, OBSTACLE = 1, 2, 3, 4  # collision types and category bits
_CATEGORY = {VEHICLE: 0b0001, MINE: 0b0010, WALL: 0b0100, OBSTACLE: 0b1000}
MINES_ONLY = pymunk.ShapeFilter(mask=_CATEGORY[MINE] | _CATEGORY[OBSTACLE])  # what the sonar and a move meet
SETTLE_STEP = 1e-6  # seconds: a physics step with the vehicle at rest
PENETRATION = 0.01  # cells past first contact that a blocked move goes, so the contact registers


class MinefieldWorld:
    """A pymunk space holding one field; reports mine and wall contacts of the vehicle."""

    def __init__(self, size: int, mine_radius: float = MINE_RADIUS, vehicle_radius: float = VEHICLE_RADIUS) -> None:
        if mine_radius + vehicle_radius >= math.sqrt(0.5):
            raise ValueError(
                f"mine_radius + vehicle_radius = {mine_radius + vehicle_radius:g} is not allowed: "
                "expected less than 0.707 so that a diagonal move between two mines is free"
            )
        self.size = size
        self.mine_radius = mine_radius
        self.vehicle_radius = vehicle_radius
        self.space = pymunk.Space()
        self.space.gravity = (0.0, 0.0)
        low, high = -0.5, size - 0.5
        corners = [(low, low), (high, low), (high, high), (low, high)]
        for a, b in zip(corners, corners[1:] + corners[:1]):
            wall = pymunk.Segment(self.space.static_body, a, b, 0.0)
            self._tag(wall, WALL)
            self.space.add(wall)
        self.body = pymunk.Body(1.0, pymunk.moment_for_circle(1.0, 0.0, vehicle_radius))
        self.vehicle = pymunk.Circle(self.body, vehicle_radius)
        self._tag(self.vehicle, VEHICLE)
        self.space.add(self.body, self.vehicle)
        self._mines: list[pymunk.Circle] = []
        self._obstacles: list[tuple[pymunk.Shape, float]] = []  # each obstacle's shape and radius
        self.contacts: list[int] = []
        self._position = (0.0, 0.0)  # the vehicle's centre, kept here so reading it costs no pymunk call
        self.space.on_collision(VEHICLE, MINE, begin=self._on_contact)
        self.space.on_collision(VEHICLE, WALL, begin=self._on_contact)
        self.space.on_collision(VEHICLE, OBSTACLE, begin=self._on_contact)

    @staticmethod
    def _tag(shape: pymunk.Shape, kind: int) -> None:
        shape.collision_type = kind
        shape.filter = pymunk.ShapeFilter(categories=_CATEGORY[kind])
        shape.sensor = kind in (MINE, OBSTACLE)  # contacts are reported, never bounced off

    def _on_contact(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data: dict) -> None:
        kinds = {shape.collision_type for shape in arbiter.shapes}
        self.contacts.append(MINE if MINE in kinds else WALL)  # an obstacle is a solid part of the field
        arbiter.process_collision = False

    def set_field(self, mines: Sequence[tuple[float, float]], vehicle: tuple[float, float]) -> None:
        """Replace the mines and put the vehicle at rest at ``vehicle``.

        Mine shapes are reused across fields (moved, then the static index rebuilt): creating
        pymunk shapes costs far more than moving them.
        """
        while len(self._mines) < len(mines):
            mine = pymunk.Circle(self.space.static_body, self.mine_radius)
            self._tag(mine, MINE)
            self._mines.append(mine)
            self.space.add(mine)
        while len(self._mines) > len(mines):
            self.space.remove(self._mines.pop())
        for shape, (x, y) in zip(self._mines, mines):
            shape.unsafe_set_offset((float(x), float(y)))
        self.space.reindex_static()
        self.place(vehicle)

    def set_obstacles(self, obstacles: Sequence) -> None:
        """Replace the obstacles (``physics_minefield.obstacles.Obstacle``): static shapes, and kinematic bodies
        for the moving ones, which the physics moves at their velocity in every step."""
        for shape, _ in self._obstacles:
            self.space.remove(*((shape,) if shape.body is self.space.static_body else (shape, shape.body)))
        self._obstacles = []
        for obstacle in obstacles:
            body = self.space.static_body
            if obstacle.moving:
                body = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
                body.velocity = obstacle.velocity
            if len(obstacle.vertices) == 1:
                shape = pymunk.Circle(body, obstacle.radius, offset=obstacle.vertices[0])
            elif len(obstacle.vertices) == 2:
                shape = pymunk.Segment(body, *obstacle.vertices, obstacle.radius)
            else:
                shape = pymunk.Poly(body, obstacle.vertices, radius=obstacle.radius)
            self._tag(shape, MINE if obstacle.kind == "mine" else OBSTACLE)
            self.space.add(*((shape,) if body is self.space.static_body else (body, shape)))
            self._obstacles.append((shape, obstacle.radius))
        self.space.reindex_static()

    def obstacle_shapes(self) -> list[tuple[tuple[tuple[float, float], ...], float]]:
        """Every obstacle as it stands now: its vertices in the field (cells) and its radius."""
        out = []
        for shape, radius in self._obstacles:
            if isinstance(shape, pymunk.Circle):
                points = (shape.body.local_to_world(shape.offset),)
            elif isinstance(shape, pymunk.Segment):
                points = (shape.body.local_to_world(shape.a), shape.body.local_to_world(shape.b))
            else:
                points = tuple(shape.body.local_to_world(v) for v in shape.get_vertices())
            out.append((tuple((float(p.x), float(p.y)) for p in points), radius))
        return out

    def place(self, position: tuple[float, float]) -> None:
        """Put the vehicle at ``position`` at rest, with no contacts pending."""
        self.body.position = position
        self._position = (float(position[0]), float(position[1]))
        self.body.velocity = (0.0, 0.0)
        self.body.angular_velocity = 0.0
        self.space.reindex_shapes_for_body(self.body)
        self.space.step(SETTLE_STEP)  # lets pymunk drop contacts of the old pose (else no new begin)
        self.contacts.clear()

    def sweep_move(self, destination: tuple[float, float], duration: float = 1.0) -> None:
        """Move the vehicle to ``destination`` in one physics step, stopping just inside the first mine.

        The contact itself is reported by pymunk's callback during the step.
        """
        x0, y0 = self._position
        x1, y1 = float(destination[0]), float(destination[1])
        hit = self.space.segment_query_first(self._position, (x1, y1), self.vehicle_radius, MINES_ONLY)
        if hit is not None:
            length = math.hypot(x1 - x0, y1 - y0)
            fraction = min(1.0, hit.alpha + PENETRATION / length) if length > 0 else 1.0
            x1, y1 = x0 + (x1 - x0) * fraction, y0 + (y1 - y0) * fraction
        self.body.velocity = ((x1 - x0) / duration, (y1 - y0) / duration)
        self.space.step(duration)
        self.body.velocity = (0.0, 0.0)
        self._position = (x1, y1)
        self.body.position = self._position
        self.space.reindex_shapes_for_body(self.body)

    def drive(self, velocity: tuple[float, float], duration: float) -> None:
        """Drive the vehicle at ``velocity`` (cells/s) for one physics step of ``duration`` seconds."""
        self.body.velocity = velocity
        self.space.step(duration)
        p = self.body.position
        self._position = (float(p.x), float(p.y))

    @property
    def position(self) -> tuple[float, float]:
        """The vehicle's centre in cells."""
        return self._position

    def mine_positions(self) -> list[tuple[float, float]]:
        """Centres of the mines now in the space."""
        return [(float(m.offset.x), float(m.offset.y)) for m in self._mines]

    def __getstate__(self) -> dict:
        return {
            "size": self.size,
            "mine_radius": self.mine_radius,
            "vehicle_radius": self.vehicle_radius,
            "mines": self.mine_positions(),
            "vehicle": self.position,
            "velocity": (float(self.body.velocity.x), float(self.body.velocity.y)),
        }

    def __setstate__(self, state: dict) -> None:
        self.__init__(state["size"], state["mine_radius"], state["vehicle_radius"])  # type: ignore[misc]
        self.set_field(state["mines"], state["vehicle"])
        self.body.velocity = state["velocity"]
