"""Tests of physics_minefield.lab.agents: the agent of a configuration and agent_for, the agent of any environment."""

import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import physics_minefield  # noqa: F401  (registers the ids)
from physics_minefield.lab import agent_for
from physics_minefield.lab.agents import env_config_of, make_agent, make_env
from physics_minefield.lab.config import ExperimentConfig
from physics_minefield.lab.env_config import EnvConfig
from physics_minefield.lab.rollout import to_env_action

WORLDS = {
    "grid": EnvConfig(),
    "grid-noise": EnvConfig(noise="sonar_gauss=0.5"),
    "grid-map": EnvConfig(noise="sonar_gauss=1", sonar_filter="map"),
    "moves": EnvConfig(kind="continuous", controller="moves"),
    "steering": EnvConfig(kind="continuous"),
}


@pytest.mark.parametrize("world", WORLDS)
def test_a_hand_loop_and_the_lab_make_the_same_decisions_for_1000_steps(world):
    config = ExperimentConfig(env=WORLDS[world])
    lab_env, hand_env = make_env(config), make_env(config)
    read = env_config_of(hand_env)  # the world read back from the environment makes the same environment
    assert env_config_of(make_env(ExperimentConfig(env=read))) == read
    lab = make_agent(config, 7, lab_env)
    hand = agent_for(hand_env, seed=7)
    assert dict(hand.configuration.resolved) == dict(config.resolved)
    obs, info = lab_env.reset(seed=3)
    hand_obs, hand_info = hand_env.reset(seed=3)
    for _ in range(1000):
        np.testing.assert_array_equal(obs, hand_obs)
        chosen = lab.act(obs, info["action_mask"])
        mine = to_env_action(lab_env, chosen)  # what the lab's episode loop does
        theirs = hand.act(hand_obs, hand_info["action_mask"])  # already the environment's action
        np.testing.assert_array_equal(mine, theirs)
        next_obs, reward, terminated, truncated, info = lab_env.step(mine)
        hand_next, _, _, _, hand_info = hand_env.step(theirs)
        mask = None if terminated else info["action_mask"]
        lab.learn(
            obs,
            chosen,
            reward,
            next_obs,
            terminated,
            mask,
            truncated=truncated,
        )
        hand.learn(hand_obs, theirs, reward, hand_next, terminated, mask, truncated=truncated)
        obs, hand_obs = next_obs, hand_next
        if terminated or truncated:
            lab.exploration.step()
            hand.exploration.step()
            obs, info = lab_env.reset()
            hand_obs, hand_info = hand_env.reset()
    assert lab.n_nodes == hand.n_nodes > 0


def test_the_world_decides_the_preset_and_rules_are_held():
    assert agent_for(gym.make("Minefield-v0")).configuration.resolved["preset"] == "grid"
    assert agent_for(gym.make("Minefield-v0", noise="sonar_gauss=0.5")).configuration.resolved["preset"] == "noisy"
    moves = agent_for(gym.make("MinefieldContinuous-v0", controller="moves")).configuration.resolved
    assert moves["containment"] == 0.99 and moves["lookup_containment"] is True
    ruled = agent_for(gym.make("Minefield-v0"), rules="examples/minefield_rules.toml")
    assert ruled.configuration.resolved["rule_hold"] == 0.6 and ruled.n_nodes == 9
    enumerating = agent_for(gym.make("Minefield-v0"), selection="enumerate", rho=(0.3, 0.2, 0.5))
    assert enumerating.selection == "enumerate" and enumerating.configuration.resolved["rho"] == [0.3, 0.2, 0.5]


def test_steering_actions_are_the_environment_s_own_and_learning_takes_them_back():
    env = gym.make("MinefieldContinuous-v0")
    agent = agent_for(env, seed=0)
    obs, info = env.reset(seed=0)
    actions = []
    for _ in range(200):
        action = agent.act(obs, info["action_mask"])
        assert env.action_space.contains(action)
        actions.append(float(action[0]))
        next_obs, reward, terminated, truncated, info = env.step(action)
        agent.learn(obs, action, reward, next_obs, terminated, info["action_mask"], truncated=truncated)
        obs = next_obs
        if terminated or truncated:
            obs, info = env.reset()
    assert min(actions) < -0.3 and max(actions) > 0.3  # both ways: the [0, 1] value was mapped onto [-1, 1]


def test_stable_baselines3_evaluates_and_vectorises_it_as_a_model():
    pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.evaluation import evaluate_policy

    env = gym.make("Minefield-v0")
    agent = agent_for(env, seed=0).learn(total_timesteps=3000)
    assert agent.exploration.trial > 50
    mean, _ = evaluate_policy(agent, env, n_eval_episodes=20)
    assert 0.0 <= mean <= 1.0
    vec = make_vec_env("Minefield-v0", n_envs=3, seed=0)
    actions, state = agent.predict(vec.reset(), deterministic=True)
    assert actions.shape == (3,) and state is None and all(0 <= a < 5 for a in actions)


def test_the_clean_grid_breaks_loops_and_predict_starts_each_episode_s_memory_afresh():
    env = gym.make("Minefield-v0")
    agent = agent_for(env, seed=0)
    assert agent.params.loop_break == 3  # the lab's default on the clean grid
    assert agent_for(gym.make("Minefield-v0", noise="sonar_gauss=0.5")).params.loop_break is None
    assert agent_for(gym.make("MinefieldContinuous-v0", controller="moves")).params.loop_break is None
    obs, _ = env.reset(seed=0)
    agent.predict(obs, deterministic=True)
    agent.predict(obs, deterministic=True)
    assert agent.loops.held == 2  # the episode's memory holds its decisions
    agent.predict(obs, episode_start=np.array([True]), deterministic=True)
    assert agent.loops.held == 1  # a new episode: only its own first decision
    batch = np.stack([obs, obs])
    agent.predict(batch, episode_start=np.array([True, True]), deterministic=True)
    agent.predict(batch, deterministic=True)
    assert [agent._memories[i].held for i in (0, 1)] == [2, 2]  # one memory a row of the batch
    assert type(agent._memories[0]) is type(agent.loops)  # of the agent's own kind


ROOT = Path(__file__).resolve().parents[3]


@pytest.mark.slow
def test_the_hand_loop_example_without_arguments_prints_its_usage():
    run = subprocess.run([sys.executable, str(ROOT / "examples" / "hand_loop.py")], capture_output=True, text=True)
    assert run.returncode == 1 and run.stderr.startswith("usage: ") and "Traceback" not in run.stderr
