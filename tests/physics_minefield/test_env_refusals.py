"""Bad arguments to the environments, refused with a MinefieldError naming them (each was accepted, coerced or
a traceback of another type before its fix), and the horizon that Gymnasium's wrappers read from the spec."""

import gymnasium as gym
import pytest
from gymnasium.wrappers import TimeAwareObservation

import physics_minefield  # noqa: F401  (registers the ids)
from physics_minefield import MinefieldContinuousEnv
from physics_minefield.errors import MinefieldError


@pytest.mark.parametrize(
    "env_id, kwargs, name",
    [
        ("Minefield-v0", {"noise": 5}, "noise=5"),
        ("MinefieldContinuous-v0", {"speed_control": "no"}, "speed_control='no'"),
        ("MinefieldContinuous-v0", {"speed_control": 1}, "speed_control=1"),
        ("MinefieldContinuous-v0", {"controller": "moves", "speed_control": True}, "speed_control=True"),
    ],
    ids=["noise-int", "speed_control-str", "speed_control-int", "moves-with-speed"],
)
def test_a_wrong_environment_argument_is_refused(env_id, kwargs, name):
    with pytest.raises(MinefieldError, match=f"{name} is not allowed"):
        gym.make(env_id, **kwargs)


def test_a_string_is_no_steering_action():
    env = MinefieldContinuousEnv()
    env.reset(seed=0)
    with pytest.raises(MinefieldError, match="action='0.5' is not allowed"):
        env.step("0.5")


@pytest.mark.parametrize("options, words", [({"layot": {}}, "unknown key 'layot'"), ("x", "options='x'")])
def test_reset_refuses_options_it_would_ignore(options, words):
    env = gym.make("Minefield-v0")
    with pytest.raises(MinefieldError, match=words):
        env.reset(seed=0, options=options)
    env.reset(seed=0, options={})  # an empty dict, as vector environments pass it, is no option


@pytest.mark.parametrize(
    "env_id, kwargs, horizon",
    [("Minefield-v0", {}, 30), ("Minefield-v0", {"max_steps": 12}, 12), ("MinefieldContinuous-v0", {}, 30)],
)
def test_wrappers_that_read_the_horizon_from_the_spec_work(env_id, kwargs, horizon):
    env = TimeAwareObservation(gym.make(env_id, **kwargs))
    assert env.max_timesteps == horizon == env.unwrapped.max_steps
    obs, _ = env.reset(seed=0)
    assert obs.shape == (env.unwrapped.observation_space.shape[0] + 1,)
    assert gym.make(env.spec).unwrapped.max_steps == horizon  # the spec makes the same environment again
