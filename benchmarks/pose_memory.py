"""A prototype: a loop memory keyed on where the vehicle has been, by path integration of the agent's own moves.

    python benchmarks/pose_memory.py --arms none,pose,cells --runs 10 --workers 2
    python benchmarks/pose_memory.py --arms none,pose --no-rules
    python benchmarks/pose_memory.py --seeds 9026,9029        # the README loop's seeds (agent_for_loop.py's)

The agent is the README's: ``agent_for(gymnasium.make("Minefield-v0"), seed=..., rules=examples/minefield_rules.toml)``
(``--no-rules``: without rules, the lab's grid preset with its loop breaking), trained by the README's loop for
3000 trials on the seeds of the lab's seed group 0 (``run_seeds(0, run)``, runs 0 to ``--runs`` - 1), or on the
README loop's seeds (``--seeds``: the seed of the agent and of the first field, as benchmarks/agent_for_loop.py
seeds them). The arm ``pose`` keeps, within an episode, the pose the agent reckons from its own moves alone (it
starts at (0, 0), heading 0; a move turns it by (move - 2) octants and advances it one cell along its new
heading, as the five moves are defined) and never the simulator's: a decision that would repeat a (pose, move)
pair already taken in the episode takes a random other valid move instead (``falcon_core.loops.LoopBreaker`` with
runs of one pair, fed the reckoned pose in place of the observation, drawing from the agent's Generator);
``pose2`` the same with runs of two pairs.
``cells``: a decision whose move leads to a reckoned cell already visited in the episode takes a random other
valid move to a cell not visited, if there is one. ``none`` is the loop as the README writes it. Prints per arm
the mean success of trials 1-200 and of the last 1000, the worst run, the greedy success on 200 fresh fields
(without the memory) and the nodes; writes ``benchmarks/pose_memory.json``.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import statistics
from pathlib import Path

import gymnasium as gym
import numpy as np

from physics_minefield.layout import HEADING_STEPS  # the five moves' geometry: one cell along each heading

HERE = Path(__file__).resolve().parent
RULES = HERE.parent / "examples" / "minefield_rules.toml"
TRIALS = 3000
GREEDY_EPISODES = 200


def destination(x: int, y: int, heading: int, move: int) -> tuple[int, int]:
    """The reckoned cell a move leads to."""
    step = HEADING_STEPS[(heading + move - 2) % 8]
    return x + step[0], y + step[1]


def unvisited_move(
    x: int, y: int, heading: int, move: int, mask: np.ndarray, visited: set, rng: np.random.Generator
) -> int:
    """``move``, or, when it leads to a reckoned cell already visited in the episode, a random other valid move
    to a cell not visited (``move`` itself when there is none)."""
    if destination(x, y, heading, move) not in visited:
        return move
    others = [a for a in range(len(mask)) if mask[a] and a != move and destination(x, y, heading, a) not in visited]
    return others[rng.integers(len(others))] if others else move


def one_run(arm: str, run: int, rules: bool, readme_seed: bool = False) -> dict:
    """Train the README's agent on group 0's run ``run`` (``readme_seed``: on the README loop's seed ``run``) with the
    arm's memory; the run's figures."""
    import physics_minefield  # noqa: F401  (registers the ids)
    from falcon_core.loops import LoopBreaker
    from physics_minefield.lab import agent_for
    from physics_minefield.lab.trials import run_seeds

    env_seed, agent_seed = (run, run) if readme_seed else run_seeds(0, run)
    env = gym.make("Minefield-v0")
    agent = agent_for(env, seed=agent_seed, rules=RULES if rules else None)
    memory = LoopBreaker(2 if arm == "pose2" else 1) if arm.startswith("pose") else None
    obs, info = env.reset(seed=env_seed)
    successes, breaks = [], 0
    for _ in range(TRIALS):
        x = y = heading = 0
        visited = {(0, 0)}
        if memory is not None:
            memory.begin()
        done = False
        while not done:
            mask = info["action_mask"]
            action = agent.act(obs, mask)
            if memory is not None:
                chosen = action
                action = memory.decide(np.array([x, y, heading], dtype=np.float64), action, mask, agent.rng)
                breaks += action != chosen
            elif arm == "cells":
                chosen = action
                action = unvisited_move(x, y, heading, action, mask, visited, agent.rng)
                breaks += action != chosen
            next_obs, reward, terminated, truncated, info = env.step(action)
            heading = (heading + int(action) - 2) % 8
            x, y = x + HEADING_STEPS[heading][0], y + HEADING_STEPS[heading][1]
            visited.add((x, y))
            done = terminated or truncated
            agent.learn(obs, action, reward, next_obs, terminated, info["action_mask"], truncated=truncated)
            obs = next_obs
        successes.append(info["outcome"] == "success")
        agent.exploration.step()
        obs, info = env.reset()
    greedy = 0
    fresh = gym.make("Minefield-v0")
    obs, info = fresh.reset(seed=env_seed + 1_000_003)
    for _ in range(GREEDY_EPISODES):
        start, done = True, False
        while not done:
            action, _ = agent.predict(obs, episode_start=np.array([start]), deterministic=True)
            obs, _, terminated, truncated, info = fresh.step(action)
            start, done = False, terminated or truncated
        greedy += info["outcome"] == "success"
        obs, info = fresh.reset()
    return {
        "run": run,
        "first_200": float(np.mean(successes[:200])),
        "late": float(np.mean(successes[-1000:])),
        "greedy": greedy / GREEDY_EPISODES,
        "nodes": agent.n_nodes,
        "breaks": int(breaks),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--arms", default="none,pose", help="comma-separated, of none, pose, pose2, cells")
    parser.add_argument("--runs", type=int, default=10)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--seeds", default="", help="A,B,...: the README loop's seeds instead of group 0's runs")
    parser.add_argument("--no-rules", action="store_true", help="a fresh agent, without the example rules")
    parser.add_argument("--out", type=Path, default=HERE / "pose_memory.json")
    args = parser.parse_args()
    arms = args.arms.split(",")
    unknown = [a for a in arms if a not in ("none", "pose", "pose2", "cells")]
    if unknown:
        parser.error(f"unknown arm {unknown[0]!r}: expected none, pose, pose2 or cells")
    seeds = [int(s) for s in args.seeds.split(",") if s]
    runs = seeds or list(range(args.runs))
    results = {}
    with multiprocessing.get_context("spawn").Pool(args.workers) as pool:
        for arm in arms:
            rows = pool.starmap(one_run, [(arm, r, not args.no_rules, bool(seeds)) for r in runs])
            late = [r["late"] for r in rows]
            results[arm] = {
                "rules": not args.no_rules,
                "first_200": statistics.mean(r["first_200"] for r in rows),
                "late": statistics.mean(late),
                "worst": min(late),
                "greedy": statistics.mean(r["greedy"] for r in rows),
                "nodes_max": max(r["nodes"] for r in rows),
                "per_run": rows,
            }
            r = results[arm]
            print(
                f"{arm}: trials 1-200 {100 * r['first_200']:.1f}%, late {100 * r['late']:.2f}% (worst "
                f"{100 * r['worst']:.1f}), greedy {100 * r['greedy']:.1f}%, nodes <= {r['nodes_max']}"
            )
    args.out.write_text(json.dumps(results, indent=2) + "\n")


if __name__ == "__main__":
    main()
