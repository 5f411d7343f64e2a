"""The map sonar filter: its Bayes update against a posterior computed by hand, the map it builds on a drive past
a known mine, the likelihoods it reads, and what it refuses."""

import dataclasses
import importlib.util
import json
import math
import os

import gymnasium as gym
import numpy as np
import pytest
from helpers.commands import TINY, run_main

from physics_minefield import MinefieldContinuousEnv, MinefieldEnv
from physics_minefield.errors import MinefieldError
from physics_minefield.mapping import DANGER_QUANTILE, OccupancyMap
from physics_minefield.noise import MODELS, Kind, parse_noise, register_noise
from render.draw import MAP_SHADE, draw_scene

RADIUS = 0.35


def gauss(z: float, d: float, sigma: float) -> float:
    return math.exp(-0.5 * ((z - d) / sigma) ** 2) / (sigma * math.sqrt(2 * math.pi))


def test_one_ray_update_equals_the_posterior_computed_by_hand():
    """A 3-cell-wide field, the vehicle at (0, 0) looking east: cells (1, 0) and (2, 0) on the ray, the wall at
    2.5. One Gaussian reading z = 1.1 (sigma 0.5)."""
    grid = OccupancyMap(3, n_mines=1, mine_radius=RADIUS, noise=parse_noise("sonar_gauss=0.5"))
    grid.clear([(0.0, 0.0)])
    p1, p2 = grid.prior, grid.prior  # 1 mine on 9 - 2 cells
    h1, h2, hw = 1 - RADIUS, 2 - RADIUS, 2.5
    z = 1.1
    weights = [p1 * gauss(z, h1, 0.5), (1 - p1) * p2 * gauss(z, h2, 0.5), (1 - p1) * (1 - p2) * gauss(z, hw, 0.5)]
    post = np.array(weights) / sum(weights)
    reported = grid((0.0, 0.0), [(1.0, 0.0)], [z], limit=100.0)
    occupancy = grid.occupancy
    assert occupancy[0, 1] == pytest.approx(post[0], rel=1e-12)  # P(occ_1 | z) = post(1)
    assert occupancy[0, 2] == pytest.approx(post[1] + p2 * post[0], rel=1e-12)  # unobserved beyond a first hit
    assert occupancy[1, 1] == pytest.approx(grid.prior)  # off the ray: unchanged
    nearest = int(np.argmax(np.cumsum(post) >= DANGER_QUANTILE))  # the first hypothesis that reaches the quantile
    assert reported == [pytest.approx([h1, h2, hw][nearest])]


def test_a_straight_drive_past_a_known_mine_maps_it_and_clears_the_cells_seen_free():
    """The continuous world's five moves along row 2 of an 8-cell field, a mine beside the path at (4, 1): the
    left ray sees it from (4, 2), and under light noise the map marks it and clears the rest of the row."""
    layout = {"vehicle": (0, 2), "heading": 2, "target": (7, 6), "mines": [(4, 1)]}
    env = MinefieldContinuousEnv(size=8, n_mines=1, controller="moves", noise="sonar_gauss=0.2", sonar_filter="map")
    env.reset(seed=0, options={"layout": layout})
    for _ in range(6):
        env.step(2)  # straight ahead: east
    occupancy = env.unwrapped._ray_filter.occupancy
    assert occupancy[1, 4] > 0.9  # the mine
    assert occupancy[2, :7].max() < 0.02  # the row it drove along, every cell covered or seen free
    assert occupancy[1, 5] < 0.05 and occupancy[1, 3] < 0.05  # seen free by the left ray beside the mine


@pytest.mark.parametrize("name", ["sonar_gauss", "sonar_mult"])
@pytest.mark.parametrize("distance", [0.3, 1.0, 4.5])
def test_each_spread_likelihood_integrates_to_one(name, distance):
    level = 0.5
    like = MODELS[name].likelihood
    z = np.linspace(1e-9, 60.0, 600_001)
    density = like(z[:, None], np.array([[distance]]), level)[:, 0]
    mass = np.trapezoid(density, z)
    if name == "sonar_gauss":
        mass += like(np.array([[0.0]]), np.array([[distance]]), level)[0, 0]  # the mass clipped to 0
    assert mass == pytest.approx(1.0, abs=2e-4)


@pytest.mark.parametrize("name, level", [("sonar_dropout", 0.2), ("sonar_echo", 0.3)])
def test_the_likelihoods_with_a_point_mass_sum_to_one(name, level):
    like = MODELS[name].likelihood
    distance = 3.0
    z = np.linspace(0.0, 3.0, 300_001)[:-1]
    spread = np.trapezoid(like(z[:, None], np.array([[distance]]), level)[:, 0], z) if name == "sonar_echo" else 0.0
    exact = like(np.array([[distance]]), np.array([[distance]]), level)[0, 0]
    nothing = like(np.array([[np.inf]]), np.array([[distance]]), level)[0, 0] if name == "sonar_dropout" else 0.0
    assert spread + exact + nothing == pytest.approx(1.0, abs=1e-4)


def test_the_map_filter_refuses_a_model_without_a_likelihood_and_what_it_cannot_read():
    if "sonar_bias_test" not in MODELS:
        register_noise("sonar_bias_test", Kind(0.0, None, "sonar", lambda d, level, rng: d + level))
    with pytest.raises(MinefieldError, match="'sonar_bias_test': it declares no likelihood"):
        MinefieldEnv(noise="sonar_bias_test=0.5", sonar_filter="map")
    with pytest.raises(MinefieldError, match="exactly one sonar model"):
        MinefieldEnv(noise="sonar_gauss=0.5,sonar_dropout=0.1", sonar_filter="map")
    with pytest.raises(MinefieldError, match="has no effect without sonar noise"):
        MinefieldEnv(noise="bearing_flip=0.1", sonar_filter="map")
    MinefieldEnv(noise="sonar_bias_test=0.5", sonar_filter=3)  # the line filter needs no likelihood


@pytest.mark.parametrize("cls", [MinefieldEnv, MinefieldContinuousEnv])
def test_at_level_zero_the_map_filter_is_exactly_the_noiseless_environment(cls):
    for oa, ob in lockstep(cls(noise="sonar_gauss=0", sonar_filter="map"), cls(), seed=5, steps=300):
        np.testing.assert_array_equal(oa, ob)


def lockstep(first, second, seed: int, steps: int):
    """Step two environments of one class with the same random actions; yield their observations before each."""
    a, _ = first.reset(seed=seed)
    b, _ = second.reset(seed=seed)
    rng = np.random.default_rng(0)
    for _ in range(steps):
        yield a, b
        if isinstance(first.action_space, gym.spaces.Discrete):
            action = int(rng.integers(5))
        else:
            action = rng.uniform(-1, 1, 1).astype(np.float32)
        a, _, terminated, truncated, _ = first.step(action)
        b, *_ = second.step(action)
        if terminated or truncated:
            a, _ = first.reset()
            b, _ = second.reset()


@pytest.mark.slow
def test_behind_the_map_the_adjacent_mines_are_read_more_often_right_than_without():
    """On a random walk under sigma 1, the share of rays whose reading says 'adjacent' exactly when an obstacle
    is adjacent is higher behind the map than for the raw noisy sonar."""

    def agreement(sonar_filter):
        noisy = MinefieldEnv(noise="sonar_gauss=1", sonar_filter=sonar_filter)
        clean = MinefieldEnv()
        rng = np.random.default_rng(1)
        hits = total = 0
        for episode in range(40):
            on, _ = noisy.reset(seed=episode)
            oc, info = clean.reset(seed=episode)
            for _ in range(30):
                hits += int(((on[:5] == 1.0) == (oc[:5] == 1.0)).sum())
                total += 5
                action = int(rng.choice(np.flatnonzero(info["action_mask"])))
                on, _, terminated, truncated, _ = noisy.step(action)
                oc, _, terminated, truncated, info = clean.step(action)
                if terminated or truncated:
                    break
        return hits / total

    assert agreement("map") > agreement(1) + 0.03


@pytest.mark.slow
def test_the_lab_runs_the_map_filter_and_records_it(tmp_path):
    out = tmp_path / "out"
    args = ["train", "--noise", "sonar_gauss=0.5", "--sonar-filter", "map", "--trials", "20", "--out", str(out)]
    assert run_main([*args, "--evaluation-episodes", "5", *TINY]) == 0
    assert json.loads((out / "config.json").read_text())["config"]["env"]["sonar_filter"] == "map"
    assert "behind the map filter" in (out / "report.md").read_text()


def test_a_video_behind_the_map_shades_the_cells_it_believes_hold_mines():
    env = MinefieldEnv(noise="sonar_gauss=0.5", sonar_filter="map")
    env.reset(seed=3)
    for _ in range(4):
        env.step(2 if env.action_masks()[2] else 1)
    scene = env.scene()
    assert len(scene.occupancy) == env.size and max(max(row) for row in scene.occupancy) > 0.5
    frame = draw_scene(scene, 256)
    plain = draw_scene(dataclasses.replace(scene, occupancy=()), 256)
    shaded = np.any(frame != plain, axis=2).mean()
    assert 0.005 < shaded < 0.9  # some ground shaded, not the whole frame
    assert np.abs(frame.astype(int) - np.array(MAP_SHADE)).sum(axis=2).min() < 60  # a near-certain cell's colour


@pytest.mark.slow
def test_the_noise_sweep_sets_arms_behind_different_filters_side_by_side(tmp_path):
    from physics_minefield.lab.studies.noise_sweep import agent_spec

    assert agent_spec("da:noisy@map") == ("da", {"preset": "noisy"}, "map")
    assert agent_spec("scripted@3") == ("scripted", {}, 3) and agent_spec("ae@none") == ("ae", {}, 1)
    out = tmp_path / "sweep"
    args = ["noise-sweep", "--agents", "da,da@map", "--levels", "0,1", "--runs", "1", "--trials", "20"]
    assert run_main([*args, "--evaluation-episodes", "3", "--out", str(out), *TINY]) == 0
    behind = json.loads((out / "da-map-1" / "config.json").read_text())["config"]["env"]
    assert behind["sonar_filter"] == "map" and behind["noise"] == "sonar_gauss=1"
    rows = (out / "sweep.csv").read_text().splitlines()
    level0 = [r.split(",")[4:] for r in rows[1:] if r.split(",")[2] == "0.0"]
    assert len(level0) == 2 and level0[0] == level0[1]  # at level 0 the map is the clean sensor: the same run


@pytest.mark.slow
@pytest.mark.skipif(
    os.environ.get("FALCON_REQUIRE_KERNEL") != "1"
    and importlib.util.find_spec("physics_minefield._map_update") is None,
    reason="the map filter's compiled update is not built",
)
@pytest.mark.parametrize("cls", [MinefieldEnv, MinefieldContinuousEnv])
@pytest.mark.parametrize("noise", ["sonar_gauss=1", "sonar_mult=0.3", "sonar_dropout=0.2", "sonar_echo=0.3"])
def test_the_compiled_update_reads_and_maps_exactly_as_the_numpy_reference(cls, noise):
    """Two environments, one on each update, stepped in lockstep: the same readings, maps equal to 1e-12."""
    compiled, reference = cls(noise=noise, sonar_filter="map"), cls(noise=noise, sonar_filter="map")
    reference.unwrapped._ray_filter.compiled = False
    for a, b in lockstep(compiled, reference, seed=2, steps=400):
        np.testing.assert_array_equal(a, b)
        np.testing.assert_allclose(compiled._ray_filter.occupancy, reference._ray_filter.occupancy, rtol=0, atol=1e-12)
        np.testing.assert_allclose(compiled._ray_filter.adjacent, reference._ray_filter.adjacent, rtol=0, atol=1e-12)


@pytest.mark.parametrize("cls", [MinefieldEnv, MinefieldContinuousEnv])
def test_map_posterior_adds_each_ray_s_probability_of_an_adjacent_obstacle(cls):
    from gymnasium.utils.env_checker import check_env

    env = cls(noise="sonar_gauss=1", sonar_filter="map", map_posterior=True)
    check_env(env, skip_render_check=True)
    obs, _ = env.reset(seed=0)
    width = cls().observation_space.shape[0]
    assert obs.shape == (width + 5,) == env.observation_space.shape
    rng = np.random.default_rng(0)
    for _ in range(60):
        action = int(rng.integers(5)) if cls is MinefieldEnv else rng.uniform(-1, 1, 1).astype(np.float32)
        obs, _, terminated, truncated, _ = env.step(action)
        np.testing.assert_allclose(obs[width:], env._ray_filter.adjacent, atol=1e-6)
        assert np.all((obs[width:] > 0.5) <= (obs[:5] >= 0.5))  # a likely adjacent obstacle is reported near
        if terminated or truncated:
            obs, _ = env.reset()
    with pytest.raises(MinefieldError, match="map_posterior=True is not allowed with sonar_filter=3"):
        cls(noise="sonar_gauss=1", sonar_filter=3, map_posterior=True)
