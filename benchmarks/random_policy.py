"""Success, mine and time-out rates of a uniformly random valid-action policy on Minefield-v0.

python benchmarks/random_policy.py --episodes 2000 --seed 0
"""

from __future__ import annotations

import argparse

import numpy as np

from physics_minefield import MinefieldEnv


def random_policy_rates(episodes: int, seed: int) -> dict:
    """Rates of each outcome over ``episodes`` episodes (environment and policy seeded from ``seed``)."""
    env = MinefieldEnv()
    rng = np.random.default_rng(seed)
    counts = {"success": 0, "mine": 0, "timeout": 0}
    obs, info = env.reset(seed=seed)
    for episode in range(episodes):
        if episode:
            obs, info = env.reset()
        while True:
            obs, _, terminated, truncated, info = env.step(int(rng.choice(np.flatnonzero(info["action_mask"]))))
            if terminated or truncated:
                counts[info["outcome"]] += 1
                break
    return {k: v / episodes for k, v in counts.items()}


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int, default=2000)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    rates = random_policy_rates(args.episodes, args.seed)
    print(", ".join(f"{k} {v * 100:.1f}%" for k, v in rates.items()))
