"""A plain description of one moment of a 2-D episode: what the renderer draws.

Coordinates are field cells (x to the right, y downward); the field spans
[-0.5, size - 0.5] on each axis. Nothing here knows of pymunk or of agents.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

Point = tuple[float, float]


@dataclass(frozen=True)
class Ray:
    """One sonar ray from ``start`` to its hit point ``end``, with its reading in [0, 1]."""

    start: Point
    end: Point
    reading: float


@dataclass(frozen=True)
class Scene:
    """Everything a frame shows: field, mines, target, vehicle pose, rays, trail and text."""

    size: int  # cells a side
    mines: tuple[Point, ...]
    mine_radius: float  # cells
    target: Point
    vehicle: Point
    vehicle_radius: float  # cells
    heading: float  # radians, 0 = +x, clockwise positive (y downward)
    rays: tuple[Ray, ...] = ()
    trail: tuple[Point, ...] = ()
    hud: str = ""
    outcome: str | None = None


def interpolate(a: Scene, b: Scene, t: float) -> Scene:
    """The scene a fraction ``t`` (0 to 1) of the way from ``a`` to ``b``.

    The vehicle and its heading move; the rays stay as ``a`` sensed them (they show what the
    decision was based on) until ``t`` reaches 1, where ``b`` is returned whole.
    """
    if t >= 1.0:
        return b
    vehicle = (a.vehicle[0] + (b.vehicle[0] - a.vehicle[0]) * t, a.vehicle[1] + (b.vehicle[1] - a.vehicle[1]) * t)
    turn = (b.heading - a.heading + math.pi) % (2 * math.pi) - math.pi
    return replace(a, vehicle=vehicle, heading=a.heading + turn * t, trail=a.trail + (vehicle,), hud=b.hud)
