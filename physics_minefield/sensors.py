"""The vehicle's sensors: five sonar rays cast through pymunk, and the target bearing.

A sonar reading is ``1/d`` with ``d`` the distance to the first mine or wall counted in moves
along the ray. With ``L`` the length of one move in that direction and ``h`` the hit distance,
the grid-faithful mode uses ``d = ceil(h / L)`` (the cell counts of the grid task: an adjacent
obstacle reads 1); the continuous mode uses ``d = max(h / L, 1)``, capped at ``max_range`` moves.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from physics_minefield.layout import octant
from physics_minefield.world import MINES_ONLY, MinefieldWorld

SONAR_OFFSETS = (-2, -1, 0, 1, 2)  # sonar directions in octants relative to the heading (-90 .. +90 degrees)
_ROUNDING_GUARD = 1e-9  # keeps a distance that is an exact integer from rounding up
ONE_HOT_BEARINGS = [tuple(1.0 if i == k else 0.0 for i in range(8)) for k in range(8)]


def sonar_distances(
    world: MinefieldWorld,
    position: tuple[float, float],
    directions: Sequence[tuple[float, float]],
    max_range: float,
) -> tuple[list[float], list[tuple[float, float]]]:
    """Distances to the first mine or wall along each direction, in move lengths, and the hit points.

    ``directions`` holds one move vector each (its length is one move). Each ray is clipped
    to the field's walls, then cast through the pymunk space for mines; one that meets
    nothing within ``max_range`` moves reports ``max_range``.
    """
    x, y = position
    high = world.size - 0.5
    query = world.space.segment_query_first
    distances, ends = [], []
    for dx, dy in directions:
        reach = max_range
        if dx:
            reach = min(reach, ((high if dx > 0 else -0.5) - x) / dx)
        if dy:
            reach = min(reach, ((high if dy > 0 else -0.5) - y) / dy)
        if reach < 0.0:
            reach = 0.0
        hit = query(position, (x + dx * reach, y + dy * reach), 0.0, MINES_ONLY)
        if hit is not None:
            reach *= hit.alpha
        distances.append(reach)
        ends.append((x + dx * reach, y + dy * reach))
    return distances, ends


def sonar_readings(distances: Sequence[float], mode: str) -> list[float]:
    """Turn distances in moves into readings 1/d (grid: d rounded up to whole moves)."""
    if mode == "grid":
        return [0.0 if d == math.inf else 1.0 / max(math.ceil(d - _ROUNDING_GUARD), 1) for d in distances]
    return [1.0 / max(d, 1.0) for d in distances]


def bearing_octant(vehicle: tuple[float, float], target: tuple[float, float], heading: int) -> int | None:
    """Octant 0..7 of the target relative to the heading (None when on the target)."""
    dx, dy = target[0] - vehicle[0], target[1] - vehicle[1]
    if dx == 0 and dy == 0:
        return None
    return (octant(dx, dy) - heading) % 8
