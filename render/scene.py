"""A plain description of one moment of a 2-D episode: what the renderer draws.

Coordinates are field cells (x to the right, y downward); the field spans
[-0.5, size - 0.5] on each axis. Nothing here knows of pymunk or of agents.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

Point = tuple[float, float]
MIN_FRAME, MAX_FRAME = 64, 4096  # pixels a side of one episode's frame (an even number)


def frame_size_problem(size: object) -> str | None:
    """What is wrong with ``size`` as pixels a side of a frame (None: nothing), in the words of an error."""
    if isinstance(size, bool) or not isinstance(size, int) or not MIN_FRAME <= size <= MAX_FRAME or size % 2:
        return f"{size!r} is not allowed: expected an even number of pixels in [{MIN_FRAME}, {MAX_FRAME}]"
    return None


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
    occupancy: tuple[tuple[float, ...], ...] = ()  # P(mine) of every cell (row y, column x), a map filter's; ()
    obstacles: tuple[tuple[tuple[Point, ...], float], ...] = ()  # solid shapes: (vertices, radius); 1 vertex: a
    #   circle (a drifting mine, a rock), 2: a segment as thick as twice its radius, more: a convex polygon


def interpolate(a: Scene, b: Scene, t: float) -> Scene:
    """The scene a fraction ``t`` (0 to 1) of the way from ``a`` to ``b``.

    The vehicle, its heading and moving obstacles move. The rays stay attached to the moving vehicle, each at its
    angle to the heading, and are cast again from the pose in between: a ray ends at the first
    wall or mine it meets there, so it never crosses one, and a ray that met nothing within the
    sensor's range at a decision keeps that range (a ray that met nothing at either decision
    blends the two lengths). Its reading (its colour) stays the one the decision was based on,
    and so does where a noisy reading put the obstacle. At ``t`` = 1, ``b`` whole.
    """
    if t >= 1.0:
        return b
    vehicle = (a.vehicle[0] + (b.vehicle[0] - a.vehicle[0]) * t, a.vehicle[1] + (b.vehicle[1] - a.vehicle[1]) * t)
    turn = (b.heading - a.heading + math.pi) % (2 * math.pi) - math.pi
    heading = a.heading + turn * t
    obstacles = a.obstacles
    if len(b.obstacles) == len(a.obstacles):  # moving obstacles slide between their two poses
        obstacles = tuple(
            (tuple(_between(p, q, t) for p, q in zip(shape, later)), radius)
            if len(shape) == len(later)
            else (shape, radius)
            for (shape, radius), (later, _) in zip(a.obstacles, b.obstacles)
        )
    now = replace(a, obstacles=obstacles)  # the field in between, where the rays are cast
    rays = []
    for index, ray in enumerate(a.rays):
        after = b.rays[index] if index < len(b.rays) else None
        angle = heading + (_angle(ray.start, ray.end) - a.heading)
        end = _polar(vehicle, angle, _length(now, a, ray, None if after is None else (b, after), vehicle, angle, t))
        sensed = None
        if ray.sensed is not None:
            later = None if after is None or after.sensed is None else (after.start, after.sensed)
            sensed = _polar(vehicle, angle, _blend(ray.start, ray.sensed, later, t))
        rays.append(Ray(vehicle, end, ray.reading, sensed))
    return replace(now, vehicle=vehicle, heading=heading, rays=tuple(rays), trail=a.trail + (vehicle,), hud=b.hud)


def _circle_hit(origin: Point, dx: float, dy: float, centre: Point, radius: float) -> float:
    """How far a ray from ``origin`` along (dx, dy) runs before it meets a circle (0 from inside; inf: never)."""
    fx, fy = origin[0] - centre[0], origin[1] - centre[1]
    along = fx * dx + fy * dy
    gap = fx * fx + fy * fy - radius * radius
    if gap <= 0.0:
        return 0.0
    disc = along * along - gap
    return -along - math.sqrt(disc) if along < 0.0 and disc >= 0.0 else math.inf


def _between(p: Point, q: Point, t: float) -> Point:
    return (p[0] + (q[0] - p[0]) * t, p[1] + (q[1] - p[1]) * t)


def cast(scene: Scene, origin: Point, angle: float) -> float:
    """How far a ray from ``origin`` at ``angle`` runs before it meets a wall of the field, a mine or an
    obstacle's outline."""
    dx, dy = math.cos(angle), math.sin(angle)
    low, high = -0.5, scene.size - 0.5
    reach = math.inf
    for position, step in ((origin[0], dx), (origin[1], dy)):
        if step:
            reach = min(reach, ((high if step > 0 else low) - position) / step)
    reach = max(reach, 0.0)
    for mine in scene.mines:
        reach = min(reach, _circle_hit(origin, dx, dy, mine, scene.mine_radius))
    for shape, radius in scene.obstacles:
        if len(shape) == 1:
            reach = min(reach, _circle_hit(origin, dx, dy, shape[0], radius))
            continue
        edges = zip(shape, shape[1:] + shape[:1]) if len(shape) > 2 else [tuple(shape)]
        for (ax, ay), (bx, by) in edges:
            ex, ey = bx - ax, by - ay
            denominator = dx * ey - dy * ex
            if denominator == 0.0:
                continue
            fx, fy = ax - origin[0], ay - origin[1]
            along = (fx * ey - fy * ex) / denominator  # distance along the ray
            where = (fx * dy - fy * dx) / denominator  # fraction along the edge
            if along >= 0.0 and 0.0 <= where <= 1.0:
                reach = min(reach, along)
    return reach


def _length(
    now: Scene, a: Scene, ray: Ray, later: tuple[Scene, Ray] | None, origin: Point, angle: float, t: float
) -> float:
    """The length of a ray cast from the pose in between (in the field ``now``), capped by the range its
    decisions showed."""
    reach = cast(now, origin, angle)
    seen = [(a, ray)] + ([later] if later is not None else [])
    unhit = [
        _distance(r.start, r.end)
        for s, r in seen
        if cast(s, r.start, _angle(r.start, r.end)) > _distance(r.start, r.end) + 1e-6
    ]
    if len(unhit) == len(seen):  # nothing met at either decision: the range, as the sensor reported it
        return min(reach, _blend(ray.start, ray.end, None if later is None else (later[1].start, later[1].end), t))
    return min([reach, *unhit])


def _angle(start: Point, end: Point) -> float:
    return math.atan2(end[1] - start[1], end[0] - start[0])


def _distance(start: Point, end: Point) -> float:
    return math.hypot(end[0] - start[0], end[1] - start[1])


def _polar(origin: Point, angle: float, length: float) -> Point:
    return (origin[0] + length * math.cos(angle), origin[1] + length * math.sin(angle))


def _blend(start: Point, end: Point, later: tuple | None, t: float) -> float:
    """A ray's length blended toward the ``later`` ray's (start, end)."""
    length = _distance(start, end)
    if later is not None:
        length += (_distance(*later) - length) * t
    return length
