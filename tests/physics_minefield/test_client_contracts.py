"""What Gymnasium and Stable-Baselines3 clients rely on: the horizon, the outcome, masks, render_fps, render().

Each test failed before its fix: a TimeLimit cut episodes without an outcome, the mask was bool
(``sample(mask=...)`` wants int8) and empty at an episode's end, 30 frames/s played a decision in
1/30 s, and ``render()`` was silent without a mode and cryptic before ``reset()``.
"""

import warnings

import gymnasium as gym
import numpy as np
import pytest

import physics_minefield  # noqa: F401 - registers the environments
from physics_minefield import MinefieldContinuousEnv, MinefieldEnv
from physics_minefield.errors import MinefieldError

IDS = ["Minefield-v0", "MinefieldContinuous-v0"]
MOVES = {"Minefield-v0": {}, "MinefieldContinuous-v0": {"controller": "moves"}}


def _walk(env: gym.Env, rng: np.random.Generator, episodes: int) -> list[tuple[int, dict]]:
    """Random valid moves until ``episodes`` episodes end; the (steps, info) of every episode's last step."""
    ends = []
    obs, info = env.reset(seed=int(rng.integers(1000)))
    env.action_space.seed(int(rng.integers(1000)))  # the moves too: the same walk every run
    while len(ends) < episodes:
        action = env.action_space.sample(mask=info["action_mask"])
        obs, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            ends.append((info["steps"], info, truncated))
            obs, info = env.reset()
    return ends


@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize(
    "kwargs, horizon",
    [({"max_episode_steps": 10}, 10), ({"max_steps": 50}, 50), ({"max_steps": 7, "max_episode_steps": 7}, 7), ({}, 30)],
    ids=["max_episode_steps", "max_steps", "both", "default"],
)
def test_every_truncation_reports_a_timeout_at_the_one_horizon(env_id, kwargs, horizon):
    env = gym.make(env_id, size=40, n_mines=0, **MOVES[env_id], **kwargs)
    assert env.unwrapped.max_steps == horizon
    # a big empty field: most episodes run out of time
    ends = _walk(env, np.random.default_rng(0), 6)
    truncations = [(steps, info) for steps, info, truncated in ends if truncated]
    assert truncations, "no episode was truncated"
    for steps, info in truncations:
        assert steps == horizon and info["outcome"] == "timeout"


@pytest.mark.parametrize("env_id", IDS)
def test_a_time_limit_that_disagrees_with_max_steps_is_refused(env_id):
    with pytest.raises(MinefieldError, match="max_episode_steps=10 and max_steps=50 disagree"):
        gym.make(env_id, max_steps=50, max_episode_steps=10)


def test_stable_baselines_monitor_records_the_outcome_with_a_short_limit():
    monitor_module = pytest.importorskip("stable_baselines3.common.monitor")
    env = monitor_module.Monitor(gym.make("Minefield-v0", max_episode_steps=5), info_keywords=("outcome",))
    _, info = env.reset(seed=0)
    outcomes = []
    for _ in range(300):
        _, _, terminated, truncated, info = env.step(env.action_space.sample(mask=info["action_mask"]))
        if terminated or truncated:
            assert info["episode"]["l"] <= 5
            outcomes.append(info["outcome"])
            _, info = env.reset()
    rows = (env.get_episode_rewards(), env.get_episode_lengths())
    assert len(rows[0]) == len(outcomes)
    assert outcomes and set(outcomes) <= {"success", "mine", "timeout"}
    assert "timeout" in outcomes


@pytest.mark.parametrize("mode", ["sync", pytest.param("async", marks=pytest.mark.slow)])  # async: a process per env
@pytest.mark.parametrize("env_id", IDS)
def test_a_vector_client_sampling_from_the_mask_never_sees_an_empty_row(env_id, mode):
    envs = gym.make_vec(env_id, num_envs=2, vectorization_mode=mode, **MOVES[env_id])
    try:
        _, infos = envs.reset(seed=0)
        rng = np.random.default_rng(0)
        ends = 0
        for _ in range(400):
            masks = infos["action_mask"]
            assert masks.dtype == np.int8 and masks.shape == (2, 5)
            assert masks.any(axis=1).all(), "an empty mask row"
            actions = np.array([rng.choice(np.flatnonzero(row)) for row in masks])
            _, _, terminated, truncated, infos = envs.step(actions)
            ends += int(np.sum(terminated | truncated))
        assert ends > 10
    finally:
        envs.close()


@pytest.mark.parametrize("env_class", [MinefieldEnv, MinefieldContinuousEnv])
def test_the_mask_after_a_terminating_step_is_the_final_poses_and_never_empty(env_class):
    env = env_class(**({"controller": "moves"} if env_class is MinefieldContinuousEnv else {}))
    rng = np.random.default_rng(3)
    for _steps, info, _truncated in _walk(env, rng, 40):
        assert info["action_mask"].dtype == np.int8 and info["action_mask"].any()
        assert env.action_masks().dtype == bool


def test_the_documented_mask_works_with_gymnasium_sample():
    env = gym.make("Minefield-v0")
    _, info = env.reset(seed=0)
    allowed = set(np.flatnonzero(info["action_mask"]).tolist())
    assert {int(env.action_space.sample(mask=info["action_mask"])) for _ in range(100)} <= allowed


def test_render_fps_is_the_decision_rate():
    assert MinefieldEnv().metadata["render_fps"] == 5  # the package's videos: 0.2 s a decision
    assert MinefieldContinuousEnv(decision_seconds=0.5).metadata["render_fps"] == 2.0
    assert MinefieldContinuousEnv().metadata["render_fps"] == 1.0
    assert MinefieldContinuousEnv.metadata["render_fps"] == 5  # the class's own stays as it was


@pytest.mark.parametrize("env_class", [MinefieldEnv, MinefieldContinuousEnv])
def test_render_without_a_mode_warns_and_before_reset_says_what_to_do(env_class):
    env = env_class()
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="render_mode='rgb_array'"):
        assert env.render() is None
    fresh = env_class(render_mode="rgb_array")
    with pytest.raises(RuntimeError, match=r"render\(\) called before reset\(\)"):
        fresh.render()
    fresh.reset(seed=0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        frame = fresh.render()
    assert frame.shape == (512, 512, 3) and frame.dtype == np.uint8
