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
    """One sonar ray from ``start`` to its hit point ``end``, with its reading in [0, 1].

    ``sensed`` is where the reading puts the obstacle when it differs from the truth (a noisy
    sensor); None when the reading is the truth.
    """

    start: Point
    end: Point
    reading: float
    sensed: Point | None = None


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

    The vehicle and its heading move. The rays stay attached to the moving vehicle: each keeps
    its angle to the heading, and its length is blended between what ``a`` and ``b`` sensed;
    its reading (its colour) stays the one the decision was based on. At ``t`` = 1, ``b`` whole.
    """
    if t >= 1.0:
        return b
    vehicle = (a.vehicle[0] + (b.vehicle[0] - a.vehicle[0]) * t, a.vehicle[1] + (b.vehicle[1] - a.vehicle[1]) * t)
    turn = (b.heading - a.heading + math.pi) % (2 * math.pi) - math.pi
    heading = a.heading + turn * t
    rays = []
    for index, ray in enumerate(a.rays):
        after = b.rays[index] if index < len(b.rays) else None
        dx, dy = ray.end[0] - ray.start[0], ray.end[1] - ray.start[1]
        angle = heading + (math.atan2(dy, dx) - a.heading)
        end = _attached(vehicle, angle, ray.start, ray.end, None if after is None else (after.start, after.end), t)
        sensed = None
        if ray.sensed is not None:
            later = None if after is None or after.sensed is None else (after.start, after.sensed)
            sensed = _attached(vehicle, angle, ray.start, ray.sensed, later, t)
        rays.append(Ray(vehicle, end, ray.reading, sensed))
    return replace(a, vehicle=vehicle, heading=heading, rays=tuple(rays), trail=a.trail + (vehicle,), hud=b.hud)


def _attached(origin: Point, angle: float, start: Point, end: Point, later: tuple | None, t: float) -> Point:
    """The end of a ray drawn from ``origin`` at ``angle``, its length blended toward the ``later`` ray's."""
    length = math.hypot(end[0] - start[0], end[1] - start[1])
    if later is not None:
        length += (math.hypot(later[1][0] - later[0][0], later[1][1] - later[0][1]) - length) * t
    return (origin[0] + length * math.cos(angle), origin[1] + length * math.sin(angle))
