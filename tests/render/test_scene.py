"""The scene the renderer draws (scene.py): rays between two decisions are cast from the pose in between, so none
crosses a wall or a mine, and at a decision the cast agrees with the environment's own (pymunk) ray (before, a ray
joined interpolated end points and crossed walls during turns); a noisy ray carries where its reading puts the
obstacle."""

import math

import gymnasium as gym
import numpy as np
import pytest

from physics_minefield import MinefieldEnv  # importing the package registers the ids gym.make takes
from render.scene import cast, interpolate


def scenes_of_random_episodes(env_id: str, episodes: int = 6) -> list:
    env = gym.make(env_id)
    rng = np.random.default_rng(0)
    out = []
    for episode in range(episodes):
        obs, info = env.reset(seed=episode)
        scenes = [env.unwrapped.scene()]
        done = False
        while not done:
            if isinstance(env.action_space, gym.spaces.Discrete):
                action = int(rng.choice(np.flatnonzero(info["action_mask"])))
            else:
                action = rng.uniform(-1, 1, env.action_space.shape).astype(np.float32)
            obs, _, terminated, truncated, info = env.step(action)
            scenes.append(env.unwrapped.scene())
            done = terminated or truncated
        out.append(scenes)
    return out


@pytest.mark.slow
@pytest.mark.parametrize("env_id", ["Minefield-v0", "MinefieldContinuous-v0"])
def test_no_ray_in_between_crosses_a_wall_or_a_mine(env_id):
    checked = 0
    for scenes in scenes_of_random_episodes(env_id):
        for before, after in zip(scenes, scenes[1:]):
            for ray in before.rays:  # at a decision, the cast agrees with the environment's ray where it hit
                length = math.dist(ray.start, ray.end)
                assert cast(before, ray.start, math.atan2(ray.end[1] - ray.start[1], ray.end[0] - ray.start[0])) >= (
                    length - 1e-6
                )
            for t in (0.2, 0.5, 0.8):
                middle = interpolate(before, after, t)
                for ray in middle.rays:
                    x, y = ray.end
                    assert -0.5 - 1e-9 <= x <= before.size - 0.5 + 1e-9 and -0.5 - 1e-9 <= y <= before.size - 0.5 + 1e-9
                    for mine in before.mines:  # the segment never enters a mine
                        start, end = np.array(ray.start), np.array(ray.end)
                        seg = end - start
                        u = np.clip(np.dot(np.array(mine) - start, seg) / max(np.dot(seg, seg), 1e-12), 0, 1)
                        assert np.linalg.norm(start + u * seg - mine) >= before.mine_radius - 1e-6
                    checked += 1
    assert checked > 300


def test_noisy_rays_show_where_the_reading_puts_the_obstacle():
    env = MinefieldEnv(noise="sonar_gauss=1.0")
    env.reset(seed=2)
    rays = env.scene().rays
    assert all(ray.sensed is not None for ray in rays)
    assert any(np.hypot(*np.subtract(ray.sensed, ray.end)) > 0.1 for ray in rays)
    clean = MinefieldEnv()
    clean.reset(seed=2)
    assert all(ray.sensed is None for ray in clean.scene().rays)
