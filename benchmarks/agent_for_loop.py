"""The README's loop with ``agent_for``, in each world, on seeds of your choice: what a user's own loop gets.

    python benchmarks/agent_for_loop.py grid,moves,rules,noise 9001-9030 --trials 3000 --workers 2

prints, per world, the mean success of trials 1-200 and of the last 1000 trials over the seeds, the worst
seed, the greedy success over fresh fields (``predict(deterministic=True)``) and the nodes, and writes
``benchmarks/agent_for_loop.json``. The lab never sees these seeds, so they are held out from every
choice the lab made.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import statistics
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
RULES = EXAMPLES / "minefield_rules.toml"
sys.path.insert(0, str(EXAMPLES))
from hand_loop import train  # noqa: E402  (the README's loop, written once)

#: each world: the Gymnasium id, its arguments, whether the agent starts from the example's rules, and the
#: parameters given to agent_for beside the lab's own ("grid-plain": the grid without breaking loops)
WORLDS = {
    "grid": ("Minefield-v0", {}, False, {}),
    "grid-plain": ("Minefield-v0", {}, False, {"loop_break": None}),
    "moves": ("MinefieldContinuous-v0", {"controller": "moves"}, False, {}),
    "rules": ("Minefield-v0", {}, True, {}),
    "noise": ("Minefield-v0", {"noise": "sonar_gauss=0.5"}, False, {}),
    "steering": ("MinefieldContinuous-v0", {}, False, {}),
}
GREEDY_EPISODES = 200


def one_seed(world: str, seed: int, trials: int) -> dict:
    """Train with the README's loop for ``trials`` trials from ``seed``; the seed's figures."""
    import physics_minefield  # noqa: F401  (registers the ids)
    from physics_minefield.lab import agent_for

    env_id, arguments, rules, overrides = WORLDS[world]
    env = gym.make(env_id, **arguments)
    agent = agent_for(env, seed=seed, rules=RULES if rules else None, **overrides)
    successes = train(agent, env, seed, trials)
    greedy = 0
    fresh = gym.make(env_id, **arguments)
    obs, info = fresh.reset(seed=seed + 1_000_003)
    for _ in range(GREEDY_EPISODES):
        start, done = True, False
        while not done:
            action, _ = agent.predict(obs, episode_start=np.array([start]), deterministic=True)
            obs, _, terminated, truncated, info = fresh.step(action)
            start, done = False, terminated or truncated
        greedy += info["outcome"] == "success"
        obs, info = fresh.reset()
    late = successes[-min(1000, trials) :]
    return {
        "seed": seed,
        "first_200": float(np.mean(successes[:200])),
        "late": float(np.mean(late)),
        "greedy": greedy / GREEDY_EPISODES,
        "nodes": agent.n_nodes,
    }


def seeds(text: str) -> list[int]:
    """``A-B`` or ``A,B,C``."""
    if "-" in text:
        low, high = (int(v) for v in text.split("-"))
        return list(range(low, high + 1))
    return [int(v) for v in text.split(",")]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("worlds", help=f"comma-separated, of {', '.join(WORLDS)}")
    parser.add_argument("seeds", type=seeds, help="A-B or A,B,C")
    parser.add_argument("--trials", type=int, default=3000)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", default=str(Path(__file__).with_name("agent_for_loop.json")))
    args = parser.parse_args()
    worlds = args.worlds.split(",")
    unknown = [w for w in worlds if w not in WORLDS]
    if unknown:
        parser.error(f"unknown world {unknown[0]!r}: expected {', '.join(WORLDS)}")
    results = {}
    with multiprocessing.get_context("spawn").Pool(args.workers) as pool:
        for world in worlds:
            rows = pool.starmap(one_seed, [(world, s, args.trials) for s in args.seeds])
            late = [r["late"] for r in rows]
            results[world] = {
                "trials": args.trials,
                "seeds": args.seeds,
                "first_200": statistics.mean(r["first_200"] for r in rows),
                "late": statistics.mean(late),
                "worst": min(late),
                "at_97": sum(v >= 0.97 for v in late),
                "greedy": statistics.mean(r["greedy"] for r in rows),
                "nodes_max": max(r["nodes"] for r in rows),
                "per_seed": rows,
            }
            r = results[world]
            print(
                f"{world}: trials 1-200 {100 * r['first_200']:.1f}%, late {100 * r['late']:.1f}% (worst "
                f"{100 * r['worst']:.1f}, {r['at_97']}/{len(rows)} at >= 97%), greedy {100 * r['greedy']:.1f}%, "
                f"nodes <= {r['nodes_max']}"
            )
    Path(args.out).write_text(json.dumps(results, indent=2) + "\n")


if __name__ == "__main__":
    main()
