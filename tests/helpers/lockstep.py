"""The two backends side by side: play an agent on an environment, and compare two networks to rounding."""

from __future__ import annotations

import numpy as np

from falcon_core import TDFalcon


def play(agent: TDFalcon, env, trials: int, seed: int) -> tuple[list, list]:
    """Train ``agent`` on ``env``; return every action and every learned Q."""
    actions, targets = [], []
    obs, info = env.reset(seed=seed)
    continuous = not hasattr(env.action_space, "n")
    for trial in range(trials):
        if trial:
            obs, info = env.reset()
        while True:
            action = agent.act(obs, info.get("action_mask"))
            actions.append(np.asarray(action).tolist())
            env_action = (2.0 * np.asarray(action) - 1.0).astype(np.float32) if continuous else action
            nxt, reward, terminated, truncated, info = env.step(env_action)
            done = terminated or truncated
            mask = None if terminated else info.get("action_mask")
            targets.append(agent.learn(obs, action, reward, nxt, terminated, mask, truncated=truncated))
            obs = nxt
            if done:
                break
        agent.exploration.step()
    return actions, targets


#: the kernel sums left to right where NumPy sums pairwise: weights and norms agree to rounding
WEIGHT_TOLERANCE = 1e-12


def assert_same_networks(a: TDFalcon, b: TDFalcon) -> None:
    assert a.n_nodes == b.n_nodes
    for k in range(3):
        np.testing.assert_allclose(a.art.weights(k), b.art.weights(k), rtol=0, atol=WEIGHT_TOLERANCE)
        np.testing.assert_allclose(a.art.norms(k), b.art.norms(k), rtol=0, atol=WEIGHT_TOLERANCE)
