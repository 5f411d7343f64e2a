"""Record a fixed-seed trajectory of Minefield-v0 for the regression test of the environment step.

    python tests/helpers/record_trajectory.py   # rewrites tests/physics_minefield/data/trajectory.npz

The test replays the same actions and compares every observation, reward, mask and outcome,
so a faster step cannot change what the environment computes.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from physics_minefield.env import MinefieldEnv

STEPS = 20_000
OUTCOMES = ("", "success", "mine", "timeout", "wall")
PATH = Path(__file__).resolve().parents[1] / "physics_minefield" / "data" / "trajectory.npz"


def replay(actions: np.ndarray | None = None, seed: int = 0) -> dict[str, np.ndarray]:
    """Step the environment (drawing actions when none are given) and return what it reported."""
    env = MinefieldEnv()
    rng = np.random.default_rng(seed)
    obs, info = env.reset(seed=seed)
    record: dict[str, list] = {"actions": [], "obs": [obs], "rewards": [], "masks": [info["action_mask"]], "ends": []}
    for t in range(STEPS):
        if actions is not None:
            action = int(actions[t])
        elif rng.random() < 0.05:
            action = int(rng.integers(5))  # an invalid move now and then
        else:
            action = int(rng.choice(np.flatnonzero(info["action_mask"])))
        obs, reward, terminated, truncated, info = env.step(action)
        end = OUTCOMES.index(info.get("outcome", ""))
        record["actions"].append(action)
        record["rewards"].append(reward)
        record["ends"].append(end * 4 + 2 * terminated + truncated)
        if terminated or truncated:
            obs, info = env.reset()
        record["obs"].append(obs)
        record["masks"].append(info["action_mask"])
    return {
        "actions": np.array(record["actions"], dtype=np.int8),
        "obs": np.array(record["obs"], dtype=np.float32),
        "rewards": np.array(record["rewards"], dtype=np.float64),
        "masks": np.array(record["masks"], dtype=bool),
        "ends": np.array(record["ends"], dtype=np.int8),
    }


if __name__ == "__main__":
    np.savez_compressed(PATH, **replay())
    print(f"wrote {PATH} ({PATH.stat().st_size} bytes)")
