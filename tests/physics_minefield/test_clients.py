"""The environments as any Gymnasium client uses them: actions as clients send them, masks, noise, specs."""

import gymnasium as gym
import numpy as np
import pytest

import physics_minefield  # noqa: F401 - registers the environments
from physics_minefield import MinefieldContinuousEnv, MinefieldEnv
from physics_minefield.errors import MinefieldError

CORNER = {"vehicle": (0, 0), "heading": 0, "target": (15, 15), "mines": []}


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


def fields(env, seed: int, episodes: int = 20) -> list:
    """The layouts of consecutive episodes after reset(seed=seed), played with random valid moves."""
    rng = np.random.default_rng(0)
    out = []
    _, info = env.reset(seed=seed)
    for _ in range(episodes):
        out.append(env.layout)
        while True:
            mask = info.get("action_mask")
            if isinstance(env.action_space, gym.spaces.Discrete):
                action = int(rng.choice(np.flatnonzero(mask)))
            else:
                action = rng.uniform(-1, 1, env.action_space.shape).astype(np.float32)
            _, _, terminated, truncated, info = env.step(action)
            if terminated or truncated:
                break
        _, info = env.reset()
    return out


@pytest.mark.parametrize("noise", ["sonar_gauss=0.5", "sonar_dropout=0.3,bearing_flip=0.2", "sonar_echo=0.5"])
@pytest.mark.parametrize("kind", [MinefieldEnv, MinefieldContinuousEnv], ids=["discrete", "continuous"])
def test_noise_levels_see_the_same_fields_as_the_clean_run(kind, noise):
    """Noise draws from a generator of its own, so comparisons across levels are paired."""
    assert fields(kind(noise=noise), seed=7) == fields(kind(), seed=7)


def test_continuous_dropout_reads_zero():
    env = MinefieldContinuousEnv(noise="sonar_dropout=1")
    obs, _ = env.reset(seed=0)
    np.testing.assert_array_equal(obs[:5], 0.0)


@pytest.mark.parametrize("bearing", ["fine", "continuous"])
def test_bearing_flip_acts_on_the_fine_and_continuous_bearings(bearing):
    clean, noisy = (
        MinefieldContinuousEnv(bearing=bearing),
        MinefieldContinuousEnv(bearing=bearing, noise="bearing_flip=1"),
    )
    changed = 0
    for seed in range(20):
        changed += not np.array_equal(clean.reset(seed=seed)[0][5:], noisy.reset(seed=seed)[0][5:])
    assert changed >= 18  # a flip always moves the reading (a few may land back on an equal encoding)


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
