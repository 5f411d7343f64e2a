"""A sonar filter that averages a noisy ray with the earlier readings of the same line.

The mines and walls stand still, so when the vehicle moves along a ray's direction (or not
at all) an earlier reading of that ray, minus the distance travelled along it, measures the
same obstacle again. The filter keeps the last ``length`` readings of each line and reports
their mean: under independent noise of spread sigma, ``k`` readings of a line spread
``sigma / sqrt(k)``. A ray on a line not measured at the last step (after a turn, a sideways
move or a move backwards along it) starts over with its own reading. Readings that saw
nothing (``inf``) are left out of the mean.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

_ON_LINE = 1e-6  # cells: how far off an earlier ray's line a position may be and still be on it


class RayFilter:
    """The per-line memory of the sonar filter; one per environment, cleared every episode."""

    def __init__(self, length: int) -> None:
        self.length = length
        self._lines: dict[tuple[float, float], tuple[tuple[float, float], list[float]]] = {}

    def clear(self, free: Sequence[tuple[float, float]] = ()) -> None:
        """Forget every line (a new field; the cells known free say nothing to a line filter)."""
        self._lines = {}

    def __call__(
        self,
        position: tuple[float, float],
        directions: Sequence[tuple[float, float]],
        distances: Sequence[float],
        limit: float = math.inf,
    ) -> list[float]:
        """The filtered distances (in moves) of the rays cast from ``position`` along ``directions`` (one move each);
        ``limit``, the sensor's range, changes nothing here."""
        if self.length == 1:
            return list(distances)
        x, y = position
        lines, out = {}, []
        for (dx, dy), d in zip(directions, distances):
            readings = [d]
            earlier = self._lines.get((dx, dy))
            if earlier is not None:
                (ox, oy), old = earlier
                ex, ey = x - ox, y - oy
                move = dx * dx + dy * dy
                along = (ex * dx + ey * dy) / move  # moves travelled along the ray since then
                if along > -_ON_LINE and abs(ex * dy - ey * dx) <= _ON_LINE * math.sqrt(move):
                    readings += [r - along for r in old[: self.length - 1]]
            lines[(dx, dy)] = (position, readings)
            seen = [r for r in readings if r != math.inf]
            out.append(max(sum(seen) / len(seen), 0.0) if seen else math.inf)
        self._lines = lines
        return out
