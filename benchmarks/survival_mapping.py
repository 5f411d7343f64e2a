"""Which map of a survival task's reward suits a bounded-Q learner: ``agent_for`` on CartPole-v1 (a reward of 1 at
every step, the episode cut at 500) with the reward learned as it comes (``range``) or times 1 - discount
(``discounted``), at the default state vigilance and at a finer one.

    python benchmarks/survival_mapping.py --seeds 0-2 --steps 50000 --workers 2

prints, per arm, the mean greedy return over 20 episodes after training (and each seed's), the nodes and the
microseconds per step, and writes ``benchmarks/survival_mapping.json``. CartPole's unbounded velocities are
scaled by bounds measured from random steps, as the lab does for any world.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import statistics
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

#: bounds tighter than the measured ones: the cart's position and the pole's angle where an episode ends, the two
#: velocities where a balancing policy keeps them
TIGHT = [[-2.4, 2.4], [-2.0, 2.0], [-0.21, 0.21], [-2.0, 2.0]]
#: each arm: the parameters given to agent_for
ARMS = {
    "range": {},
    "discounted": {"reward_mapping": "discounted"},
    "range, rho 0.9": {"rho": (0.9, 0.2, 0.75)},
    "discounted, rho 0.9": {"reward_mapping": "discounted", "rho": (0.9, 0.2, 0.75)},
    "discounted, rho 0.9, discount 0.99": {"reward_mapping": "discounted", "rho": (0.9, 0.2, 0.75), "discount": 0.99},
    "range, rho 0.9, discount 0.99, tight": {"rho": (0.9, 0.2, 0.75), "discount": 0.99, "obs_bounds": TIGHT},
    "discounted, rho 0.9, discount 0.99, tight": {
        "reward_mapping": "discounted",
        "rho": (0.9, 0.2, 0.75),
        "discount": 0.99,
        "obs_bounds": TIGHT,
    },
}
GREEDY_EPISODES = 20


def one(arm: str, seed: int, steps: int) -> dict:
    """Train one agent for ``steps`` steps and play it greedily on fresh episodes."""
    import physics_minefield  # noqa: F401
    from physics_minefield.lab import agent_for

    env = gym.make("CartPole-v1")
    agent = agent_for(env, seed=seed, **ARMS[arm])
    start = time.perf_counter()
    agent.learn(total_timesteps=steps)
    seconds = time.perf_counter() - start
    returns = []
    obs, _ = env.reset(seed=10_000 + seed)
    for _ in range(GREEDY_EPISODES):
        done, total = False, 0.0
        agent.agent.begin_episode()
        while not done:
            action, _ = agent.predict(obs, deterministic=True)
            obs, reward, terminated, truncated, _ = env.step(action)
            total += reward
            done = terminated or truncated
        returns.append(total)
        obs, _ = env.reset()
    return {"arm": arm, "seed": seed, "greedy": float(np.mean(returns)), "nodes": agent.n_nodes,
            "us_step": seconds / steps * 1e6}  # fmt: skip


def seeds(text: str) -> list[int]:
    low, _, high = text.partition("-")
    return list(range(int(low), int(high or low) + 1))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=seeds, default=seeds("0-2"))
    parser.add_argument("--steps", type=int, default=50_000)
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--arms", default=";".join(ARMS), help="the arms to run, by name, separated by ;")
    args = parser.parse_args()
    chosen = [arm.strip() for arm in args.arms.split(";")]
    calls = [(arm, seed, args.steps) for arm in chosen for seed in args.seeds]
    with multiprocessing.get_context("spawn").Pool(args.workers) as pool:
        results = pool.starmap(one, calls)
    table = {}
    for arm in chosen:
        rows = [r for r in results if r["arm"] == arm]
        table[arm] = {
            "greedy_mean": statistics.mean(r["greedy"] for r in rows),
            "greedy_per_seed": [round(r["greedy"], 1) for r in rows],
            "nodes_mean": statistics.mean(r["nodes"] for r in rows),
            "us_step_median": statistics.median(r["us_step"] for r in rows),
        }
        t = table[arm]
        print(
            f"{arm:38s} greedy return {t['greedy_mean']:6.1f} {t['greedy_per_seed']}  nodes {t['nodes_mean']:6.0f}  "
            f"{t['us_step_median']:6.1f} us/step"
        )
    out = Path(__file__).with_suffix(".json")
    earlier = json.loads(out.read_text()) if out.exists() else {}
    if earlier.get("seeds") == args.seeds and earlier.get("steps") == args.steps:  # the same runs: arms added
        table = {**earlier["arms"], **table}
    out.write_text(json.dumps({"seeds": args.seeds, "steps": args.steps, "arms": table}, indent=2) + "\n")


if __name__ == "__main__":
    main()
