"""Still frames (still.py): a drawn field saved as a PNG, and any other extension refused."""

import pytest

from physics_minefield import MinefieldEnv
from render.draw import draw_scene
from render.errors import RenderError
from render.still import save_png


def test_png_still(tmp_path):
    env = MinefieldEnv()
    env.reset(seed=0)
    path = save_png(draw_scene(env.scene(), 128), tmp_path / "field.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(RenderError, match=".png"):
        save_png(draw_scene(env.scene(), 128), tmp_path / "field.jpg")
