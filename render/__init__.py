"""Off-screen drawing of 2-D episodes with OpenCV, browser-playable videos, and plots.

Knows nothing of pymunk or agents: it draws a plain ``Scene``. Importing the package loads
neither OpenCV nor matplotlib; ``render.draw``, ``render.video`` and ``render.plots`` do.
"""

from render.scene import Ray, Scene, interpolate

__all__ = ["Ray", "Scene", "draw_scene", "end_card", "interpolate"]


def __getattr__(name: str) -> object:
    if name in ("draw_scene", "end_card"):
        from render import draw

        return getattr(draw, name)
    raise AttributeError(f"module 'render' has no attribute {name!r}")
