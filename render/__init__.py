"""Off-screen drawing of 2-D episodes with OpenCV, browser-playable videos, and plots.

Knows nothing of pymunk or agents: it draws a plain ``Scene``.
"""

from render.draw import draw_scene, end_card
from render.scene import Ray, Scene, interpolate

__all__ = ["Ray", "Scene", "draw_scene", "end_card", "interpolate"]
