"""Tests of physics_minefield.base: what both environments share, as their clients use it."""

import inspect
import warnings

import gymnasium as gym
import numpy as np
import pytest
from helpers.fuzz import VALUES, fuzz
from hypothesis import given
from hypothesis import strategies as st

import physics_minefield  # noqa: F401 - registers the environments  # noqa: F401  (registers the ids)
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


class ZeroDimPolicy:
    """A stand-in for a Stable-Baselines3 model: ``predict`` returns a 0-d integer array and a state."""

    def __init__(self, seed: int) -> None:
        self.rng = np.random.default_rng(seed)

    def predict(self, obs: np.ndarray, mask: np.ndarray) -> tuple[np.ndarray, None]:
        return np.array(self.rng.choice(np.flatnonzero(mask))), None


def test_a_stable_baselines_style_loop_runs_and_action_masks_match_info():
    """``action, _ = model.predict(obs)`` then ``env.step(action)``: 0-d arrays are actions."""
    env = gym.make("Minefield-v0")
    policy = ZeroDimPolicy(0)
    obs, info = env.reset(seed=0)
    episodes = 0
    for _ in range(600):
        np.testing.assert_array_equal(env.unwrapped.action_masks(), info["action_mask"])
        action, _ = policy.predict(obs, info["action_mask"])
        assert action.ndim == 0
        obs, _, terminated, truncated, info = env.step(action)
        np.testing.assert_array_equal(env.unwrapped.action_masks(), info["action_mask"])
        if terminated or truncated:
            episodes += 1
            obs, info = env.reset()
    assert episodes > 10


@pytest.mark.parametrize("action", [np.int64(2), np.array(2), np.array(2, dtype=np.uint8), 2], ids=str)
def test_integer_scalars_and_0d_arrays_are_actions(action):
    env = MinefieldEnv()
    env.reset(seed=1)
    env.step(action)
    assert env.steps == 1


@pytest.mark.parametrize("action", [np.array([2]), np.array(2.0), 2.0, True, "2", 5], ids=repr)
def test_other_actions_are_refused_with_a_message(action):
    env = MinefieldEnv()
    env.reset(seed=1)
    with pytest.raises(ValueError, match="expected an integer in \\[0, 4\\]"):
        env.step(action)


CORNER = {"vehicle": (0, 0), "heading": 0, "target": (15, 15), "mines": []}


def test_a_time_out_keeps_the_true_mask_and_a_terminated_step_has_its_final_poses():
    env = MinefieldEnv(max_steps=1)
    _, info = env.reset(options={"layout": {**CORNER, "heading": 4}})  # facing south from a corner
    _, _, terminated, truncated, info = env.step(2)
    assert truncated and not terminated and info["outcome"] == "timeout"
    np.testing.assert_array_equal(info["action_mask"], env.action_masks())
    assert info["action_mask"].any()
    env = MinefieldEnv()
    env.reset(options={"layout": {"vehicle": (3, 3), "heading": 4, "target": (3, 9), "mines": [(3, 4)]}})
    _, _, terminated, _, info = env.step(2)
    assert terminated and info["outcome"] == "mine"
    assert env.cell == (3, 4) and info["action_mask"].all()  # facing south in the open: every move would stay on


def test_an_invalid_action_is_flagged():
    env = MinefieldEnv()
    _, info = env.reset(options={"layout": CORNER})  # at (0, 0) facing north: straight ahead leaves the field
    assert not info["action_mask"][2] and info["invalid_action"] is False
    _, _, _, _, info = env.step(2)
    assert info["invalid_action"] is True
    _, _, _, _, info = env.step(int(np.flatnonzero(info["action_mask"])[0]))
    assert info["invalid_action"] is False


@pytest.mark.parametrize("env_id", ["Minefield-v0", "MinefieldContinuous-v0"])
def test_registered_without_a_time_limit_of_its_own_the_horizon_is_the_environments(env_id):
    assert gym.spec(env_id).max_episode_steps is None
    assert gym.make(env_id).unwrapped.max_steps == 30


@pytest.mark.parametrize("steering", [[1.5], [-1.01], [np.nan]])
def test_continuous_steering_outside_the_box_is_refused(steering):
    env = MinefieldContinuousEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="values in \\[-1, 1\\]"):
        env.step(np.array(steering, dtype=np.float32))


@pytest.mark.parametrize(
    ("layout", "message"),
    [
        ({"vehicle": (1, 1), "target": (5, 5), "mines": None}, "mines=None"),
        ({"vehicle": (2.5, 3.9), "target": (5, 5)}, "pair of integers"),
        ({"vehicle": ("1", "2"), "target": (5, 5)}, "pair of integers"),
        ({"vehicle": (1, 1), "target": (5, 5), "mines": [(True, 2)]}, "pair of integers"),
    ],
    ids=["mines-none", "floats", "strings", "bools"],
)
def test_hand_layouts_with_wrong_types_are_refused(layout, message):
    with pytest.raises(MinefieldError, match=message):
        MinefieldEnv().reset(options={"layout": layout})


@pytest.mark.slow
def test_the_environment_loads_no_agent_and_no_drawing_library():
    import subprocess
    import sys

    code = (
        "import sys, gymnasium as gym, physics_minefield\n"
        "env = gym.make('Minefield-v0', render_mode=None); env.reset(seed=0); env.step(2)\n"
        "print(sorted(m for m in ('falcon_core', 'cv2', 'matplotlib', 'physics_minefield.lab') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def arguments(cls: type) -> list[str]:
    return [name for name in inspect.signature(cls.__init__).parameters if name != "self"]


@pytest.mark.slow
@fuzz(200)
@given(
    st.sampled_from(["Minefield-v0", "MinefieldContinuous-v0"]),
    st.data(),
)
def test_random_environment_arguments_are_refused_or_make_a_working_environment(env_id, data):
    names = arguments(MinefieldEnv if env_id == "Minefield-v0" else MinefieldContinuousEnv)
    kwargs = data.draw(st.dictionaries(st.sampled_from(names), VALUES, max_size=4))
    if "render_mode" in kwargs:  # gym.make itself reads it as a string before the environment is made
        kwargs["render_mode"] = data.draw(st.sampled_from([None, "rgb_array", "human", "x"]))
    if isinstance(kwargs.get("size"), int) and kwargs["size"] > 12:
        kwargs["size"] = 12  # a large field only costs time
    try:
        env = gym.make(env_id, **kwargs)
        obs, info = env.reset(seed=0)
    except MinefieldError:
        return
    assert env.observation_space.contains(obs)
    for _ in range(5):
        action = env.action_space.sample(mask=info["action_mask"] if env_id == "Minefield-v0" else None)
        obs, reward, terminated, truncated, info = env.step(action)
        assert env.observation_space.contains(obs) and np.isfinite(reward)
        if terminated or truncated:
            obs, info = env.reset()


def step_validly(env, env_id: str, info: dict, after: str) -> dict:
    """Take an action the environment must accept (the first allowed move, or no steering) and check what it
    returns; reset when the episode ends. Returns the info to take the next one from."""
    action = int(np.flatnonzero(info["action_mask"])[0]) if env_id == "Minefield-v0" else np.zeros(1, np.float32)
    obs, reward, terminated, truncated, info = env.step(action)
    assert env.observation_space.contains(obs) and np.isfinite(reward), f"a valid step after {after} gave {obs!r}"
    return env.reset(seed=0)[1] if terminated or truncated else info


def result_or_refusal(name: str, value, call, **kwargs):
    """What ``call(value)`` (or ``call(**kwargs)``) returns, or None when it is refused with a MinefieldError that
    names ``name=value``."""
    try:
        return call(**kwargs) if kwargs else call(value)
    except MinefieldError as error:
        assert f"{name}={value!r}" in str(error), f"the refusal of {name}={value!r} does not name it: {error}"
        return None


#: the fuzzed values, and None and {} (the reset options that work)
ACTIONS_OR_OPTIONS = st.lists(st.one_of(VALUES, st.none(), st.just({})), min_size=1, max_size=4)


@pytest.mark.slow
@fuzz(200)
@given(st.sampled_from(["Minefield-v0", "MinefieldContinuous-v0"]), ACTIONS_OR_OPTIONS)
def test_random_actions_and_reset_options_are_refused_or_work(env_id, actions):
    """Each random action and each random reset option is either refused with a MinefieldError naming it, or
    works (a step returns an observation of the space and a finite reward; a reset an observation of the space);
    either way the environment then takes a valid step, without a reset after a refusal."""
    env = gym.make(env_id)
    for value in actions:
        _, info = env.reset(seed=0)
        stepped = result_or_refusal("action", value, env.step)
        if stepped is not None:
            obs, reward, terminated, truncated, info = stepped
            assert env.observation_space.contains(obs), f"action={value!r} gave {obs!r}"
            assert np.isfinite(reward), f"action={value!r} gave the reward {reward!r}"
            if terminated or truncated:
                _, info = env.reset(seed=0)
        info = step_validly(env, env_id, info, f"action={value!r}")
        reset = result_or_refusal("options", value, env.reset, seed=0, options=value)
        if reset is not None:
            obs, info = reset
            assert env.observation_space.contains(obs), f"options={value!r} gave {obs!r}"
        step_validly(env, env_id, info, f"options={value!r}")
    # whatever was drawn, an action and reset options that are plainly wrong are refused by name, and the
    # environment still works after them
    _, info = env.reset(seed=0)
    assert result_or_refusal("action", "north", env.step) is None, "the action 'north' was taken"
    info = step_validly(env, env_id, info, "action='north'")
    assert result_or_refusal("options", "north", env.reset, seed=0, options="north") is None, "options='north' worked"
