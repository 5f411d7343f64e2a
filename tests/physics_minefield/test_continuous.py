"""MinefieldContinuous-v0: API conformance, determinism, and collisions that come from the physics."""

import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import physics_minefield  # noqa: F401 - registers the environments
from falcon_core import TDFalcon
from physics_minefield import MinefieldContinuousEnv
from physics_minefield.errors import MinefieldError
from physics_minefield.lab.config import ExperimentConfig
from physics_minefield.lab.env_config import EnvConfig
from physics_minefield.lab.rollout import to_env_action
from physics_minefield.lab.stats import summarize
from physics_minefield.lab.trials import run_trials

STRAIGHT = np.array([0.0], dtype=np.float32)


def layout(vehicle, mines, target=(12, 12), heading=0):
    return {"layout": {"vehicle": vehicle, "heading": heading, "target": target, "mines": mines}}


def drive(env, action, limit=5):
    for _ in range(limit):
        obs, reward, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            break
    return info, terminated


@pytest.mark.parametrize(
    "kwargs",
    [{}, {"controller": "moves"}, {"speed_control": True}, {"bearing": "fine"}, {"bearing": "continuous"}],
    ids=["steering", "moves", "speed", "fine-bearing", "continuous-bearing"],
)
def test_check_env_passes_without_warnings(kwargs):
    with warnings.catch_warnings():  # making v0 notes that v1 exists (Gymnasium's notice of a newer version)
        warnings.filterwarnings(
            "ignore", message=".*MinefieldContinuous-v0 is out of date", category=DeprecationWarning
        )
        env = gym.make("MinefieldContinuous-v0", **kwargs).unwrapped
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env, skip_render_check=False)


def run(env, seed, episodes=20):
    rng = np.random.default_rng(seed)
    out = []
    env.reset(seed=seed)
    for e in range(episodes):
        obs, info = env.reset() if e else (None, None)
        while True:
            obs, reward, terminated, truncated, info = env.step(rng.uniform(-1, 1, 1).astype(np.float32))
            out.append((obs.copy(), reward))
            if terminated or truncated:
                out.append(info["outcome"])
                break
    return out


def test_same_seed_same_episodes():
    a, b = run(MinefieldContinuousEnv(), 3), run(MinefieldContinuousEnv(), 3)
    assert len(a) == len(b)
    for x, y in zip(a, b):
        if isinstance(x, str):
            assert x == y
        else:
            np.testing.assert_array_equal(x[0], y[0])
            assert x[1] == y[1]


def test_pickle_round_trip_mid_episode():
    env = MinefieldContinuousEnv()
    env.reset(seed=5)
    env.step(np.array([0.3], dtype=np.float32))
    twin = pickle.loads(pickle.dumps(env))
    for action in (-0.5, 0.2, 0.0, 0.7):
        a = env.step(np.array([action], dtype=np.float32))
        b = twin.step(np.array([action], dtype=np.float32))
        np.testing.assert_array_equal(a[0], b[0])
        assert a[1:4] == b[1:4]
        if a[2] or a[3]:
            break


def test_steered_straight_at_a_mine_hits_it():
    env = MinefieldContinuousEnv()
    env.reset(options=layout((3, 6), [(3, 3)]))
    info, terminated = drive(env, STRAIGHT)
    assert terminated and info["outcome"] == "mine"
    assert info["position"][1] == pytest.approx(3.5, abs=0.2)  # stopped at the contact, not at the centre


def test_steered_between_two_mines_a_cell_apart_passes():
    env = MinefieldContinuousEnv()
    env.reset(options=layout((3, 6), [(2, 3), (4, 3)]))
    info, terminated = drive(env, STRAIGHT, limit=4)
    assert not terminated and info["position"][1] == pytest.approx(2.0)


def test_wall_contact_ends_the_episode():
    env = MinefieldContinuousEnv()
    env.reset(options=layout((3, 1), []))
    info, terminated = drive(env, STRAIGHT)
    assert terminated and info["outcome"] == "wall"


def test_the_five_moves_run_in_the_physics_like_the_grid():
    env = MinefieldContinuousEnv(controller="moves")
    _, info = env.reset(options=layout((3, 5), [], target=(6, 2)))
    _, _, terminated, _, info = env.step(3)  # start heading N (NE snapped); +45 deg: NE to (4, 4)
    _, _, terminated, _, info = env.step(2)  # straight on NE: (5, 3), a diagonal move of sqrt(2)
    assert info["position"] == pytest.approx((5.0, 3.0)) and not terminated
    _, reward, terminated, _, info = env.step(2)
    assert terminated and info["outcome"] == "success" and reward == 1.0
    _, info = env.reset(options=layout((0, 0), [], heading=0))
    np.testing.assert_array_equal(info["action_mask"], [False, False, False, False, True])


def test_bad_arguments_are_refused():
    with pytest.raises(MinefieldError, match="substeps"):
        MinefieldContinuousEnv(substeps=1, speed=2.0)
    with pytest.raises(MinefieldError, match="controller"):
        MinefieldContinuousEnv(controller="joystick")
    env = MinefieldContinuousEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.step(np.array([np.nan], dtype=np.float32))


@pytest.mark.slow
def test_trained_continuous_da_beats_random_steering():
    """600 trials of DA with a continuous action channel, then greedy: far above uniform random steering."""
    config = ExperimentConfig(agent="da", trials=600, seed=1, env=EnvConfig(kind="continuous"))
    records, agent = run_trials(config, 0)
    assert isinstance(agent, TDFalcon) and agent.continuous
    env = MinefieldContinuousEnv()
    rng = np.random.default_rng(0)

    def rate(policy):
        env.reset(seed=123)
        wins = 0
        for _ in range(200):
            obs, info = env.reset()
            while True:
                obs, _, terminated, truncated, info = env.step(policy(obs))
                if terminated or truncated:
                    wins += info["outcome"] == "success"
                    break
        return wins / 200

    random_rate = rate(lambda obs: rng.uniform(-1, 1, 1).astype(np.float32))
    trained_rate = rate(lambda obs: to_env_action(env, agent.act(obs, explore=False)))
    assert trained_rate >= random_rate + 0.25 and summarize(records[-100:])["success"] > random_rate


@pytest.mark.slow
def test_the_continuous_study_runs_every_arm_in_the_continuous_world_with_its_controller(tmp_path):
    import json

    from physics_minefield.lab.experiments import Execution
    from physics_minefield.lab.studies.continuous import ARMS, continuous_study
    from physics_minefield.lab.studies.reproduce import folder_name

    base = ExperimentConfig(trials=6, runs=1, evaluation_episodes=2, env=EnvConfig(size=6, n_mines=2))
    text = continuous_study(tmp_path, base, execution=Execution(progress=False))
    for label, (agent, controller, params) in ARMS.items():
        assert f"| {label} |" in text
        config = json.loads((tmp_path / folder_name(label) / "config.json").read_text())["config"]
        assert (config["agent"], config["env"]["kind"], config["env"]["controller"]) == (
            agent,
            "continuous",
            controller,
        )
        assert config["params"] == params
    assert (tmp_path / "continuous.md").read_text() == text


def test_target_distance_adds_one_reading_that_grows_as_the_target_nears():
    from physics_minefield.continuous import MinefieldContinuousEnv

    plain, near = MinefieldContinuousEnv(), MinefieldContinuousEnv(target_distance=True)
    assert near.observation_space.shape[0] == plain.observation_space.shape[0] + 1
    obs, info = near.reset(seed=5)
    assert np.array_equal(obs[:-1], plain.reset(seed=5)[0])  # v0's observation, one entry more
    assert obs[-1] == pytest.approx(1.0 / max(info["shortest_distance"], 1.0), rel=1e-6)


def test_more_sonar_rays_are_named_by_angle_and_read_by_the_rule_and_the_lattice():
    from physics_minefield.continuous import MinefieldContinuousEnv
    from physics_minefield.lab.agents import feature_names
    from physics_minefield.lab.baselines import ScriptedAgent
    from physics_minefield.lab.config import resolved_params
    from physics_minefield.lab.env_config import EnvConfig

    env = MinefieldContinuousEnv(sonar_rays=9, sonar_range=24.0)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (9 + 8,) and len(env.scene().rays) == 9
    names = feature_names(env)
    assert names[:3] == ("sonar[-90]", "sonar[-67.5]", "sonar[-45]") and names[9] == "bearing=ahead"
    rule = ScriptedAgent(17, rays=9)
    blocked = np.zeros(17)
    blocked[4] = 1.0  # the ray straight ahead (of nine) reads an adjacent obstacle
    blocked[9] = 1.0  # the target straight ahead
    assert rule.act(blocked) != 2  # so the rule does not drive forward
    steering = EnvConfig(kind="continuous", sonar_rays=9)
    assert resolved_params("da", {}, steering)["explore_lattice"] == 9  # one random steering value a ray
    with pytest.raises(MinefieldError, match="sonar_rays=6"):
        MinefieldContinuousEnv(sonar_rays=6)


def test_v1_steers_on_the_continuous_bearing_and_v0_stays_as_it_was():
    v0, v1 = gym.make("MinefieldContinuous-v0"), gym.make("MinefieldContinuous-v1")
    assert v0.observation_space.shape == (13,) and v1.observation_space.shape == (7,)
    obs0, _ = v0.reset(seed=3)
    obs1, _ = v1.reset(seed=3)
    assert np.array_equal(obs0[:5], obs1[:5])  # the same field, the same sonar
    assert v1.unwrapped.bearing == "continuous" and v0.unwrapped.bearing == "octant"
    from physics_minefield.lab import agent_for

    agent = agent_for(v1, seed=0)
    assert agent.configuration.resolved["explore_lattice"] == 5 and agent.state_dim == 7
