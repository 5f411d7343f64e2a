"""Tests of physics_minefield.lab.env_config: the environment's configuration and its world presets."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from falcon_core import TDFalcon
from falcon_core.presets import WORLD_PRESETS
from physics_minefield.lab.agents import make_agent, make_env
from physics_minefield.lab.config import ExperimentConfig
from physics_minefield.lab.env_config import EnvConfig
from physics_minefield.lab.rollout import to_env_action

#: each world preset and the lab's configuration of the world it is measured in
WORLDS = {
    "grid": EnvConfig(kind="discrete"),
    "grid-map": EnvConfig(kind="discrete", noise="sonar_gauss=1", sonar_filter="map"),
    "moves": EnvConfig(kind="continuous", controller="moves"),
    "steering": EnvConfig(kind="continuous"),
    "vehicle": EnvConfig(kind="continuous", controller="bicycle"),
}


def test_every_world_preset_has_a_world():
    assert set(WORLDS) == set(WORLD_PRESETS)


STEPS = 1000


@pytest.mark.parametrize("name", WORLD_PRESETS)
def test_a_world_preset_decides_as_the_lab_s_agent_for_1000_steps(name):
    config = ExperimentConfig(agent="da", env=WORLDS[name])
    assert config.resolved["preset"] == name  # the lab resolves the world to this name
    env = make_env(config)
    lab = make_agent(config, 7, env)
    space = env.action_space
    discrete = isinstance(space, gym.spaces.Discrete)
    actions = {"n_actions": int(space.n)} if discrete else {"action_dim": int(space.shape[0])}
    bare = TDFalcon(env.observation_space.shape[0], seed=7, preset=name, **actions)
    assert bare.params == lab.params
    obs, info = env.reset(seed=11)
    for _ in range(STEPS):
        mask = info.get("action_mask")
        chosen, again = lab.act(obs, mask), bare.act(obs, mask)
        assert np.array_equal(chosen, again)
        next_obs, reward, terminated, truncated, info = env.step(to_env_action(env, chosen))
        next_mask = None if terminated else info.get("action_mask")
        assert lab.learn(obs, chosen, reward, next_obs, terminated, next_mask, truncated=truncated) == bare.learn(
            obs, again, reward, next_obs, terminated, next_mask, truncated=truncated
        )
        obs = next_obs
        if terminated or truncated:
            lab.exploration.step()
            bare.exploration.step()
            obs, info = env.reset()
    assert lab.n_nodes == bare.n_nodes > 1


def test_a_user_s_value_wins_over_a_world_preset_and_what_depends_on_it_follows():
    moves = ExperimentConfig(
        agent="da", env=EnvConfig(kind="continuous", controller="moves"), params={"containment": None}
    )
    assert moves.resolved["containment"] is None and moves.resolved["lookup_containment"] is False
    agent = TDFalcon(13, n_actions=5, preset="moves", containment=None)
    assert agent.params.lookup_containment is False and agent.params.verify_margin == 0.4
