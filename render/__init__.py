"""Off-screen drawing of 2-D episodes with OpenCV, browser-playable videos, and plots.

Knows nothing of pymunk or agents: it draws a plain ``Scene``. Importing the package loads
neither OpenCV nor matplotlib; ``render.draw``, ``render.video`` and ``render.plots`` do.
"""

import os

# OpenCV and its FFmpeg print warnings of their own on stderr; this package reports every failure itself,
# in one line (set before OpenCV is first imported; a user's own setting wins)
os.environ.setdefault("OPENCV_LOG_LEVEL", "ERROR")
os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")

from render.scene import Ray, Scene, interpolate  # noqa: E402

__all__ = ["Ray", "Scene", "draw_scene", "end_card", "interpolate"]


def __getattr__(name: str) -> object:
    if name in ("draw_scene", "end_card"):
        from render import draw

        return getattr(draw, name)
    raise AttributeError(f"module 'render' has no attribute {name!r}")
