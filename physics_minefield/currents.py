"""Water currents for the continuous world: the velocity of the water at a point, added to the vehicle's own
at every physics substep (``MinefieldContinuousEnv(current=...)``, or a variant's own ``water_velocity`` method).

A spec names one field and its strength in cells per second:

| spec | the water's velocity at (x, y) on a field of n cells a side, c = (n - 1) / 2 the centre |
|------|------|
| ``uniform=VX:VY`` | (VX, VY) everywhere |
| ``vortex=S`` | circling the centre clockwise (on screen), S at the edge and slower toward the middle |
| ``shear=S`` | along x, from -S at the top edge to +S at the bottom edge |
"""

from __future__ import annotations

import math
from collections.abc import Callable

from physics_minefield.errors import MinefieldError

#: ``flow(position, size)`` -> the water's velocity (cells/s) at ``position`` on a field of ``size`` cells a side
Flow = Callable[[tuple[float, float], int], tuple[float, float]]
MAX_STRENGTH = 5.0  # cells per second: faster water than this would carry the vehicle through mines between substeps


def uniform(vx: float, vy: float) -> Flow:
    """The same velocity everywhere."""
    return lambda position, size: (vx, vy)


def vortex(strength: float) -> Flow:
    """Water circling the field's centre, ``strength`` at the edge, falling linearly to 0 at the centre."""

    def flow(position: tuple[float, float], size: int) -> tuple[float, float]:
        centre = (size - 1) / 2
        dx, dy = position[0] - centre, position[1] - centre
        radius = math.hypot(dx, dy)
        if radius == 0.0:
            return (0.0, 0.0)
        speed = strength * min(1.0, radius / centre)
        return (-speed * dy / radius, speed * dx / radius)

    return flow


def shear(strength: float) -> Flow:
    """Water along x whose speed grows linearly across the field, from -``strength`` to +``strength``."""

    def flow(position: tuple[float, float], size: int) -> tuple[float, float]:
        return (strength * (2.0 * position[1] / (size - 1) - 1.0), 0.0)

    return flow


FIELDS = {"uniform": 2, "vortex": 1, "shear": 1}  # each field's number of values


def parse_current(spec: str) -> Flow | None:
    """The flow a spec names (None for '': still water); refuses unknown fields and bad strengths."""
    if not isinstance(spec, str):
        raise MinefieldError(f"current={spec!r} is not allowed: expected a string such as 'vortex=0.3' ('': none)")
    if not spec.strip():
        return None
    name, sep, text = spec.strip().partition("=")
    if name not in FIELDS or not sep:
        raise MinefieldError(f"current={spec!r} is not allowed: expected uniform=VX:VY, vortex=S or shear=S")
    try:
        values = [float(v) for v in text.split(":")]
    except ValueError:
        values = []
    if len(values) != FIELDS[name] or not all(math.isfinite(v) and abs(v) <= MAX_STRENGTH for v in values):
        raise MinefieldError(
            f"current={spec!r} is not allowed: expected {FIELDS[name]} value(s) in cells/s, each in "
            f"[-{MAX_STRENGTH:g}, {MAX_STRENGTH:g}]"
        )
    return {"uniform": uniform, "vortex": vortex, "shear": shear}[name](*values)
