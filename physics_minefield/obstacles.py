"""Obstacles beside the mines: solid shapes of the field that a variant places (``MinefieldBase.obstacles``).

An obstacle is a polygon (three or more vertices, convex) or a segment (two vertices, as thick as
twice its ``radius``), in the field's cells. It stands still, or moves at a constant ``velocity``
as a kinematic body of the physics, so that its contacts are reported in the step they happen.
The sonar sees obstacles as it sees mines, and touching one ends the episode with the outcome
``"wall"`` (a solid part of the field).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from physics_minefield.errors import MinefieldError

Point = tuple[float, float]


@dataclass(frozen=True)
class Obstacle:
    """One solid shape of the field: its vertices (cells), its radius and its velocity (cells per second)."""

    vertices: tuple[Point, ...]
    radius: float = 0.0  # cells: rounds a polygon's corners; a segment's half thickness
    velocity: Point = (0.0, 0.0)  # cells per second; (0, 0): it stands still

    def __post_init__(self) -> None:
        try:
            points = tuple((float(x), float(y)) for x, y in self.vertices)
        except (TypeError, ValueError):
            points = ()
        if len(points) < 2 or not all(math.isfinite(v) for p in points for v in p):
            raise MinefieldError(
                f"vertices={self.vertices!r} is not allowed: expected two or more (x, y) points in cells"
            )
        object.__setattr__(self, "vertices", points)
        if len(points) == 2 and self.radius <= 0.0:
            raise MinefieldError("radius=0 is not allowed for a segment: expected its half thickness in cells, > 0")
        if not math.isfinite(self.radius) or self.radius < 0.0:
            raise MinefieldError(f"radius={self.radius!r} is not allowed: expected cells >= 0")
        vx, vy = (float(v) for v in self.velocity)
        if not (math.isfinite(vx) and math.isfinite(vy)):
            raise MinefieldError(f"velocity={self.velocity!r} is not allowed: expected two finite numbers (cells/s)")
        object.__setattr__(self, "velocity", (vx, vy))

    @property
    def moving(self) -> bool:
        """Whether it moves (a kinematic body) or stands still (part of the static field)."""
        return self.velocity != (0.0, 0.0)
