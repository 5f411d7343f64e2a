"""Obstacles beside the mines: polygons and segments, static or moving, sensed by the sonar, touched as "wall",
reported in the step the contact happens, and drawn (moving ones between decisions too) with no ray through them."""

import math

import numpy as np
import pytest

from physics_minefield import MinefieldContinuousEnv, MinefieldEnv
from physics_minefield.errors import MinefieldError
from physics_minefield.layout import Layout
from physics_minefield.obstacles import Obstacle
from render.draw import WALL, draw_scene
from render.scene import cast, interpolate

BAR = Obstacle(((2.5, 1.5), (2.5, 5.5), (3.5, 5.5), (3.5, 1.5)))  # a wall filling column 3 of rows 2-5


class Barred(MinefieldEnv):
    def obstacles(self):
        return (BAR,)


LAYOUT = {"vehicle": (1, 3), "target": (6, 3), "mines": [], "heading": 2}  # heading east, toward the bar


def test_the_sonar_reads_an_obstacle_and_a_move_into_it_ends_on_the_wall():
    env = Barred(n_mines=0)
    obs, info = env.reset(seed=0, options={"layout": LAYOUT})
    assert obs[2] == 0.5  # straight ahead: the bar two moves away (reads 1/2), where the clean field reads the edge
    obs, _, terminated, _, info = env.step(2)  # forward: next to the bar
    assert not terminated and obs[2] == 1.0
    obs, _, terminated, _, info = env.step(2)  # into the bar
    assert terminated and info["outcome"] == "wall"


def test_a_moving_obstacle_s_contact_is_reported_in_the_step_it_happens():
    class Closing(MinefieldContinuousEnv):
        def obstacles(self):  # a bar two cells behind the vehicle, chasing it at 1.5 cells/s
            return (Obstacle(((0.0, 0.0), (0.0, 6.0)), radius=0.1, velocity=(1.5, 0.0)),)

    env = Closing(controller="moves", size=8, n_mines=0, substeps=16)
    env.reset(seed=0, options={"layout": {**LAYOUT, "vehicle": (2, 3), "target": (7, 7)}})  # heading east, away
    step = 0
    while step < 6:
        step += 1
        _, _, terminated, _, info = env.step(2)
        bar_x = env.world.obstacle_shapes()[0][0][0][0]
        gap = env.world.position[0] - env.world.vehicle_radius - (bar_x + 0.1)
        if terminated:
            break
        assert gap > 0.0  # not touching yet: no contact reported
    assert terminated and info["outcome"] == "wall" and gap <= 0.06  # touching within this step's last substep
    assert step == 4  # 1.5 cells/s against the vehicle's 1: the gap of 1.75 cells closes during the 4th second


def test_obstacles_are_drawn_and_a_ray_between_decisions_stops_at_them():
    env = Barred(n_mines=0, frame_size=128, render_mode="rgb_array")
    env.reset(seed=0, options={"layout": LAYOUT})
    before = env.scene()
    env.step(3)
    after = env.scene()
    frame = draw_scene(before, 256)
    assert (frame == np.array(WALL, dtype=np.uint8)).all(axis=2).sum() > 200  # the bar's pixels
    for k in range(1, 8):
        middle = interpolate(before, after, k / 8)
        for ray in middle.rays:
            length = math.dist(ray.start, ray.end)
            assert (
                length
                <= cast(middle, ray.start, math.atan2(ray.end[1] - ray.start[1], ray.end[0] - ray.start[0])) + 1e-9
            )
            assert not (2.5 + 1e-6 < ray.end[0] < 3.5 - 1e-6 and 1.5 < ray.end[1] < 5.5)  # never inside the bar


def test_a_moving_obstacle_slides_between_decisions_in_the_video():
    class Sliding(MinefieldContinuousEnv):
        def obstacles(self):
            return (Obstacle(((1.0, 6.0), (2.0, 6.0), (1.5, 7.0)), velocity=(1.0, 0.0)),)

    env = Sliding(controller="moves", n_mines=0)
    env.reset(seed=2)
    before = env.scene()
    env.step(2)
    after = env.scene()
    halfway = interpolate(before, after, 0.5).obstacles[0][0][0][0]
    assert before.obstacles[0][0][0][0] < halfway < after.obstacles[0][0][0][0]


def test_a_placement_rule_of_a_variant_decides_the_field():
    class Corner(MinefieldEnv):
        def draw_field(self, rng):
            return Layout(size=10, mines=((5, 5),), vehicle=(0, 0), target=(9, 9), heading=2)

    env = Corner(n_mines=1, size=10)
    _, info = env.reset(seed=1)
    assert info["cell"] == (0, 0) and env.layout.target == (9, 9) and env.world.mine_positions() == [(5.0, 5.0)]


@pytest.mark.parametrize(
    "arguments,message",
    [
        ({"vertices": ()}, "one or more"),
        ({"vertices": ((0, 0),)}, "radius=0.0 is not allowed for a circle"),
        ({"vertices": ((0, 0), (1, 1))}, "radius=0.0 is not allowed for a segment"),
        ({"vertices": ((0, 0),), "radius": 0.3, "kind": "rock"}, "kind='rock'"),
        ({"vertices": ((0, 0), (1, 0), (0, 1)), "velocity": (math.inf, 0)}, "velocity="),
    ],
)
def test_a_malformed_obstacle_is_refused(arguments, message):
    with pytest.raises(MinefieldError, match=message):
        Obstacle(**arguments)


def test_a_drifting_mine_is_a_moving_circle_whose_touch_is_a_mine():
    class Drifting(MinefieldContinuousEnv):
        def obstacles(self):  # a mine two cells behind the vehicle, drifting after it at 1.5 cells/s
            return (Obstacle(((0.0, 3.0),), radius=0.35, velocity=(1.5, 0.0), kind="mine"),)

    env = Drifting(controller="moves", size=8, n_mines=0, render_mode="rgb_array", frame_size=128)
    env.reset(seed=0, options={"layout": {**LAYOUT, "vehicle": (2, 3), "target": (7, 7)}})
    assert env.scene().obstacles[0] == (((0.0, 3.0),), 0.35)
    terminated, steps = False, 0
    while not terminated and steps < 6:
        _, _, terminated, _, info = env.step(2)
        steps += 1
    assert terminated and info["outcome"] == "mine" and steps == 4  # caught during the 4th second
    frame = env.render()
    assert frame.shape == (128, 128, 3)
