"""Drawing a scene to an RGB frame with OpenCV, anti-aliased; static layers are cached."""

from __future__ import annotations

import math
from functools import lru_cache

import cv2
import numpy as np

from render.errors import RenderError
from render.scene import Scene, frame_size_problem

# RGB colours of the frame
BACKGROUND = (244, 241, 232)
GRID = (214, 208, 194)
WALL = (70, 70, 70)
MINE = (60, 60, 60)
TARGET = (40, 170, 80)
VEHICLE = (30, 90, 230)  # kept unique in the frame so a test can find the vehicle
TRAIL = (120, 150, 220)
TRUE_RAY = (150, 150, 150)  # the physical ray under a noisy sensor
MAP_SHADE = (214, 96, 60)  # a cell the map filter is sure holds a mine (its ground shaded by the probability)
HUD_BACKGROUND = (30, 30, 36)
HUD_TEXT = (240, 240, 240)
OUTCOME_COLOURS = {"success": (40, 170, 80), "mine": (210, 50, 40), "timeout": (200, 140, 20), "wall": (210, 50, 40)}
#: what a frame shows, in words (for a page that shows the frames)
LEGEND = (
    "The learning curve: the mean success rate per block of trials over the runs (with its 95% band where there "
    "are several runs).",
    "A video frame: the field's cells on a light grid, mines as dark discs, obstacles (where a variant has them) as "
    "dark grey shapes, the target as a green square, the vehicle as a blue disc with its heading as a line and its "
    "path as a light blue trail.",
    "Sonar rays run from the vehicle to what they hit, coloured from green (far) to red (touching); under sensor "
    "noise the true ray is thin and grey and the reading is drawn in colour with a dot where it puts the obstacle.",
    "Behind the map filter, each cell's ground is shaded by the map's probability that it holds a mine: "
    "unshaded where it is known free, orange where a mine is all but certain.",
    "The band on top names the episode and the step; an episode ends on a card with its outcome: SUCCESS in green, "
    "MINE in red, TIMEOUT in amber.",
)
_SHIFT = 4  # fractional bits of OpenCV's sub-pixel coordinates
_ONE = 1 << _SHIFT


class Geometry:
    """Pixel layout of a frame: a heads-up band on top and the square field below."""

    def __init__(self, cells: int, size: int) -> None:
        self.size = size
        self.band = max(16, size // 16)
        self.field_px = size - self.band - 8
        self.scale = self.field_px / cells
        self.left = (size - self.field_px) / 2.0
        self.top = self.band + 4.0
        self.cells = cells

    def point(self, p: tuple[float, float]) -> tuple[int, int]:
        """Sub-pixel fixed-point coordinates of a field point, for OpenCV's ``shift`` argument."""
        return (
            int(round((self.left + (p[0] + 0.5) * self.scale) * _ONE)),
            int(round((self.top + (p[1] + 0.5) * self.scale) * _ONE)),
        )

    def length(self, cells: float) -> int:
        """A length in cells as a fixed-point pixel count."""
        return max(1, int(round(cells * self.scale * _ONE)))


def ray_colour(reading: float) -> tuple[int, int, int]:
    """Sonar colour from far (reading near 0: green) to touching (reading 1: red)."""
    r = float(np.clip(reading, 0.0, 1.0))
    return (int(60 + 190 * r), int(190 - 150 * r), 60)


@lru_cache(maxsize=16)
def _static_layer(cells: int, mines: tuple, mine_radius: float, target: tuple, size: int) -> np.ndarray:
    g = Geometry(cells, size)
    frame = np.empty((size, size, 3), dtype=np.uint8)
    frame[:] = BACKGROUND
    frame[: g.band] = HUD_BACKGROUND
    thickness = 1 if cells > 48 else max(1, size // 512)
    if cells <= 128:
        for i in range(cells + 1):
            a = g.point((i - 0.5, -0.5))
            b = g.point((i - 0.5, cells - 0.5))
            cv2.line(frame, a, b, GRID, thickness, cv2.LINE_AA, _SHIFT)
            a = g.point((-0.5, i - 0.5))
            b = g.point((cells - 0.5, i - 0.5))
            cv2.line(frame, a, b, GRID, thickness, cv2.LINE_AA, _SHIFT)
    cv2.rectangle(frame, g.point((-0.5, -0.5)), g.point((cells - 0.5, cells - 0.5)), WALL, 2, cv2.LINE_AA, _SHIFT)
    for m in mines:
        cv2.circle(frame, g.point(m), g.length(mine_radius), MINE, -1, cv2.LINE_AA, _SHIFT)
    half = 0.38
    tx, ty = target
    cv2.rectangle(
        frame, g.point((tx - half, ty - half)), g.point((tx + half, ty + half)), TARGET, -1, cv2.LINE_AA, _SHIFT
    )
    frame.flags.writeable = False
    return frame


def draw_scene(scene: Scene, size: int = 512) -> np.ndarray:
    """Draw ``scene`` into a new ``(size, size, 3)`` RGB ``uint8`` frame.

    >>> from render import Scene
    >>> scene = Scene(size=8, mines=((2.5, 3.5),), mine_radius=0.4, target=(6.5, 6.5), vehicle=(1.5, 1.5),
    ...               vehicle_radius=0.3, heading=0.0, hud="step 0")
    >>> frame = draw_scene(scene, size=256)
    >>> frame.shape, frame.dtype
    ((256, 256, 3), dtype('uint8'))
    """
    problem = frame_size_problem(size)
    if problem:
        raise RenderError(f"size={problem}")
    g = Geometry(scene.size, size)
    frame = _static_layer(scene.size, tuple(scene.mines), scene.mine_radius, scene.target, size).copy()
    if scene.occupancy:
        _shade_map(frame, scene.occupancy, g)
    for shape, radius in scene.obstacles:  # drawn every frame: they may move
        if len(shape) == 1:
            cv2.circle(frame, g.point(shape[0]), g.length(radius), MINE, -1, cv2.LINE_AA, _SHIFT)
            continue
        points = np.array([g.point(p) for p in shape], dtype=np.int32).reshape(-1, 1, 2)
        if len(shape) > 2:
            cv2.fillPoly(frame, [points], WALL, cv2.LINE_AA, _SHIFT)
        width = max(1, int(round(2 * radius * g.scale))) if radius > 0 else 0
        if width:
            cv2.polylines(frame, [points], len(shape) > 2, WALL, width, cv2.LINE_AA, _SHIFT)
    if len(scene.trail) > 1:
        points = np.array([g.point(p) for p in scene.trail], dtype=np.int32).reshape(-1, 1, 2)
        cv2.polylines(frame, [points], False, TRAIL, max(1, size // 256), cv2.LINE_AA, _SHIFT)
    for ray in scene.rays:
        if ray.sensed is None:
            cv2.line(frame, g.point(ray.start), g.point(ray.end), ray_colour(ray.reading), 1, cv2.LINE_AA, _SHIFT)
            continue
        # a noisy sensor: the true ray thin and grey, what the reading says in its colour with a dot at its end
        cv2.line(frame, g.point(ray.start), g.point(ray.end), TRUE_RAY, 1, cv2.LINE_AA, _SHIFT)
        cv2.line(frame, g.point(ray.start), g.point(ray.sensed), ray_colour(ray.reading), 2, cv2.LINE_AA, _SHIFT)
        cv2.circle(
            frame,
            g.point(ray.sensed),
            max(2 * _ONE, size // 160 * _ONE),
            ray_colour(ray.reading),
            -1,
            cv2.LINE_AA,
            _SHIFT,
        )
    centre = g.point(scene.vehicle)
    radius = max(g.length(scene.vehicle_radius * 1.6), 3 * _ONE)
    cv2.circle(frame, centre, radius, VEHICLE, -1, cv2.LINE_AA, _SHIFT)
    tip = (
        centre[0] + int(round(2.2 * radius * math.cos(scene.heading))),
        centre[1] + int(round(2.2 * radius * math.sin(scene.heading))),
    )
    cv2.line(frame, centre, tip, VEHICLE, max(1, size // 200), cv2.LINE_AA, _SHIFT)
    _text(frame, scene.hud, g)
    if scene.outcome is not None:
        _banner(frame, scene.outcome.upper(), OUTCOME_COLOURS.get(scene.outcome, HUD_TEXT))
    return frame


def _shade_map(frame: np.ndarray, occupancy: tuple, g: Geometry) -> None:
    """Shade each cell's free ground by its P(mine): background where it is known free, MAP_SHADE at 1."""
    x0, y0, width = int(round(g.left)), int(round(g.top)), int(round(g.field_px))
    shade = cv2.resize(np.asarray(occupancy, dtype=np.float32), (width, width), interpolation=cv2.INTER_NEAREST)
    region = frame[y0 : y0 + width, x0 : x0 + width]
    shade = shade[: region.shape[0], : region.shape[1], None]
    ground = np.all(region == BACKGROUND, axis=2, keepdims=True)  # grid lines, mines and target stay as drawn
    blended = region * (1.0 - shade) + np.array(MAP_SHADE, dtype=np.float32) * shade
    np.copyto(region, blended.astype(np.uint8), where=ground)


def end_card(scene: Scene, size: int, text: str) -> np.ndarray:
    """A frame that closes an episode: the final scene dimmed, with its outcome written large."""
    frame = draw_scene(scene, size)
    frame = (frame.astype(np.uint16) * 2 // 5).astype(np.uint8)
    _banner(frame, text, OUTCOME_COLOURS.get(scene.outcome or "", HUD_TEXT))
    return frame


def _text(frame: np.ndarray, text: str, g: Geometry) -> None:
    if not text:
        return
    scale = g.band / 40.0
    (width, _), _ = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, scale, 1)
    scale *= min(1.0, (frame.shape[1] - 12) / max(width, 1))  # shrink a long line to fit the frame
    cv2.putText(frame, text, (6, int(g.band * 0.72)), cv2.FONT_HERSHEY_SIMPLEX, scale, HUD_TEXT, 1, cv2.LINE_AA)


def _banner(frame: np.ndarray, text: str, colour: tuple[int, int, int]) -> None:
    size = frame.shape[0]
    scale = size / 400.0
    thickness = max(1, size // 200)
    (w, h), _ = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, scale, thickness)
    x, y = (frame.shape[1] - w) // 2, size // 2 + h // 2
    cv2.rectangle(frame, (x - 10, y - h - 10), (x + w + 10, y + 10), HUD_BACKGROUND, -1)
    cv2.putText(frame, text, (x, y), cv2.FONT_HERSHEY_SIMPLEX, scale, colour, thickness, cv2.LINE_AA)
