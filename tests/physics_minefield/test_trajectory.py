"""The environment step against a recorded trajectory: a faster step must compute the same things."""

import numpy as np
import pytest
from helpers.record_trajectory import PATH, STEPS, replay

pytestmark = pytest.mark.slow  # 20,000 steps


def test_20000_steps_replay_the_recorded_observations_rewards_masks_and_outcomes():
    """Observations, rewards, masks and episode ends equal the recording over 20,000 steps."""
    recorded = np.load(PATH)
    replayed = replay(recorded["actions"])
    assert recorded["actions"].size == STEPS
    for name in ("obs", "rewards", "masks", "ends"):
        np.testing.assert_array_equal(replayed[name], recorded[name], err_msg=name)
    outcomes = recorded["ends"] // 4
    assert set(np.unique(outcomes)) >= {0, 1, 2, 3}  # the recording covers success, mine and time-out
