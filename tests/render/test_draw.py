"""Drawing a scene (draw.py): the vehicle is drawn where the episode put it, and a frame size that is not an even
number of pixels in range is refused."""

import numpy as np
import pytest

from physics_minefield import MinefieldEnv
from physics_minefield.lab.recording import play_episode
from render.draw import VEHICLE, Geometry, draw_scene
from render.errors import RenderError


def test_drawn_vehicle_follows_the_episode(agent):
    env = MinefieldEnv()
    scenes, _ = play_episode(agent, env, seed=2, trial=1)
    geometry = Geometry(16, 256)
    for scene in scenes:
        frame = draw_scene(scene, 256).astype(int)
        close = np.abs(frame - np.array(VEHICLE)).sum(axis=2) < 30
        ys, xs = np.nonzero(close)
        px = np.array(geometry.point(scene.vehicle)) / 16.0
        assert abs(xs.mean() - px[0]) < 4 and abs(ys.mean() - px[1]) < 4


@pytest.mark.parametrize("size", [63, 65, 32])
def test_draw_refuses_bad_sizes(size):
    env = MinefieldEnv()
    env.reset(seed=0)
    with pytest.raises(RenderError, match="size"):
        draw_scene(env.scene(), size)
