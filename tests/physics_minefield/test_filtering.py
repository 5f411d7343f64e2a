"""The sonar filter: readings of one line are averaged after a move along it, other rays start over."""

import math

import numpy as np
import pytest

from physics_minefield import MinefieldContinuousEnv, MinefieldEnv
from physics_minefield.errors import MinefieldError
from physics_minefield.filtering import RayFilter
from physics_minefield.lab.env_config import EnvConfig

EAST, DIAGONAL, NORTH = (1, 0), (1, 1), (0, -1)


def test_a_move_along_a_ray_averages_its_readings_shifted_by_the_distance_travelled():
    f = RayFilter(3)
    assert f((0.0, 0.0), [EAST, NORTH], [5.0, 2.0]) == [5.0, 2.0]
    # one move east: the east ray is the same line, one move shorter; the north ray is a new line
    assert f((1.0, 0.0), [EAST, NORTH], [4.6, 3.0]) == pytest.approx([(4.6 + 4.0) / 2, 3.0])
    assert f((2.0, 0.0), [EAST, NORTH], [2.8, 1.0]) == pytest.approx([(2.8 + 3.6 + 3.0) / 3, 1.0])
    # only the last `length` readings count
    assert f((3.0, 0.0), [EAST], [2.0]) == pytest.approx([(2.0 + 1.8 + 2.6) / 3])


def test_a_diagonal_ray_shifts_by_moves_and_standing_still_keeps_the_line():
    f = RayFilter(2)
    f((0.0, 0.0), [DIAGONAL], [3.0])
    assert f((1.0, 1.0), [DIAGONAL], [2.4]) == pytest.approx([(2.4 + 2.0) / 2])  # one diagonal move along it
    assert f((1.0, 1.0), [DIAGONAL], [2.0]) == pytest.approx([(2.0 + 2.4) / 2])  # turned in place
    assert f((2.0, 1.0), [DIAGONAL], [9.0]) == [9.0]  # a sideways step leaves the line


def test_a_move_backwards_along_a_line_and_a_cleared_filter_start_over():
    f = RayFilter(3)
    f((2.0, 0.0), [EAST], [4.0])
    assert f((1.0, 0.0), [EAST], [5.4]) == [5.4]  # the stretch behind the old origin was never measured
    f((2.0, 0.0), [EAST], [4.0])
    f.clear()
    assert f((3.0, 0.0), [EAST], [7.0]) == [7.0]


def test_a_ray_that_saw_nothing_is_left_out_of_the_mean():
    f = RayFilter(3)
    f((0.0, 0.0), [EAST], [4.0])
    assert f((1.0, 0.0), [EAST], [math.inf]) == pytest.approx([3.0])
    f.clear()
    f((0.0, 0.0), [EAST], [math.inf])
    assert f((1.0, 0.0), [EAST], [math.inf]) == [math.inf]


def test_length_one_passes_readings_through():
    f = RayFilter(1)
    f((0.0, 0.0), [EAST], [4.0])
    assert f((1.0, 0.0), [EAST], [2.5]) == [2.5]


def straight_ahead_errors(sonar_filter: int, seed: int, episodes: int = 150) -> float:
    """Share of steps at which the ahead reading differs from the clean one, driving straight when offered.

    The policy does not look at the readings, so the noisy and the clean environment drive the
    same paths on the same fields.
    """
    noisy = MinefieldEnv(noise="sonar_gauss=0.5", sonar_filter=sonar_filter)
    clean = MinefieldEnv()
    wrong = total = 0
    for episode in range(episodes):
        obs, info = noisy.reset(seed=seed + episode)
        truth, _ = clean.reset(seed=seed + episode)
        done = False
        while not done:
            wrong += obs[2] != truth[2]
            total += 1
            valid = np.flatnonzero(info["action_mask"])
            action = 2 if info["action_mask"][2] else int(valid[episode % valid.size])
            obs, _, terminated, truncated, info = noisy.step(action)
            truth, *_ = clean.step(action)
            done = terminated or truncated
    return wrong / total


@pytest.mark.slow
def test_the_filter_cuts_the_misreadings_of_the_ray_ahead():
    # sigma 0.5 cells: about a third of single readings fall in the wrong cell; four readings of a
    # line halve the spread, and driving straight keeps the ray ahead on one line
    single, filtered = straight_ahead_errors(1, 0), straight_ahead_errors(4, 0)
    assert single > 0.2
    assert filtered < 0.6 * single


def test_the_filter_is_refused_on_a_clean_sensor_and_leaves_a_level_zero_one_alone():
    with pytest.raises(MinefieldError, match="sonar_filter=5 has no effect without sonar noise"):
        MinefieldEnv(sonar_filter=5)
    for noise in ("sonar_gauss=0",):
        a, b = MinefieldEnv(noise=noise, sonar_filter=5), MinefieldEnv()
        oa, _ = a.reset(seed=3)
        ob, _ = b.reset(seed=3)
        for _ in range(40):
            np.testing.assert_array_equal(oa, ob)
            oa, _, ta, tr, _ = a.step(2 if a.action_masks()[2] else 1)
            ob, *_ = b.step(2 if b.action_masks()[2] else 1)
            if ta or tr:
                oa, _ = a.reset()
                ob, _ = b.reset()


def ahead_errors_after_driving_straight(sonar_filter: int, seeds: range) -> np.ndarray:
    """Error, in cells, of the continuous world's ahead distance after three decisions without steering."""
    errors = []
    noisy = MinefieldContinuousEnv(noise="sonar_gauss=0.5", sonar_filter=sonar_filter, n_mines=0)
    clean = MinefieldContinuousEnv(n_mines=0)
    for seed in seeds:
        noisy.reset(seed=seed)
        clean.reset(seed=seed)
        for _ in range(3):
            obs, _, terminated, truncated, _ = noisy.step(np.zeros(1, dtype=np.float32))
            truth, *_ = clean.step(np.zeros(1, dtype=np.float32))
            if terminated or truncated:
                break
        else:
            if truth[2] < 1.0 and obs[2] < 1.0:  # both more than a cell from the wall: 1/reading is the distance
                errors.append(1.0 / obs[2] - 1.0 / truth[2])
    return np.array(errors)


def test_the_continuous_world_averages_the_ray_ahead_while_the_heading_holds():
    single, filtered = (
        ahead_errors_after_driving_straight(1, range(60)),
        ahead_errors_after_driving_straight(4, range(60)),
    )
    assert len(single) > 30 and len(filtered) > 30
    assert filtered.std() < 0.7 * single.std()  # four readings of the line: half the spread


@pytest.mark.parametrize("value", [0, 101, 2.5, True])
def test_a_bad_filter_length_is_refused_with_its_name(value):
    with pytest.raises(MinefieldError, match=f"sonar_filter={value!r}"):
        MinefieldEnv(sonar_filter=value)


def test_the_configuration_carries_the_filter_to_the_environment():
    config = EnvConfig(noise="sonar_gauss=0.5", sonar_filter=3)
    assert config.arguments()["sonar_filter"] == 3
