"""Obstacles beside the mines: solid shapes of the field that a variant places (``MinefieldBase.obstacles``).

An obstacle is a polygon (three or more vertices, convex), a segment (two vertices, as thick as
twice its ``radius``) or a circle (one vertex, its centre, and its ``radius``), in the field's
cells. It stands still, or moves at a constant ``velocity`` as a kinematic body of the physics,
so that its contacts are reported in the step they happen. The sonar sees obstacles as it sees
mines; touching one ends the episode with the outcome ``"wall"`` (a solid part of the field), or
``"mine"`` for an obstacle of ``kind="mine"`` (a drifting mine).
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
    kind: str = "wall"  # what touching it is: "wall" (a solid part of the field) or "mine"

    def __post_init__(self) -> None:
        try:
            points = tuple((float(x), float(y)) for x, y in self.vertices)
        except (TypeError, ValueError):
            points = ()
        if not points or not all(math.isfinite(v) for p in points for v in p):
            raise MinefieldError(
                f"vertices={self.vertices!r} is not allowed: expected one or more (x, y) points in cells"
            )
        object.__setattr__(self, "vertices", points)
        if len(points) <= 2 and self.radius <= 0.0:
            shape = "a circle: its radius" if len(points) == 1 else "a segment: its half thickness"
            raise MinefieldError(f"radius={self.radius!r} is not allowed for {shape} in cells, > 0")
        if self.kind not in ("wall", "mine"):
            raise MinefieldError(f"kind={self.kind!r} is not allowed: expected 'wall' or 'mine'")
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
