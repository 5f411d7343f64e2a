"""How often each sonar filter misreads what is adjacent, under Gaussian sonar noise, over a random walk.

    python benchmarks/filter_accuracy.py                 # 200 episodes per cell (about a minute)
    python benchmarks/filter_accuracy.py --episodes 50

A noisy environment and a clean one play the same fields (the same seeds) with the same random
valid moves; at every step each of the five rays is compared: an adjacent obstacle (a clean
reading of 1) that the filtered reading does not show as adjacent is a miss, a farther one
that it shows as adjacent a false alarm. Prints the two rates for no filter, the line filter
over 3 readings and the map filter at each sigma; writes benchmarks/filter_accuracy.json.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from physics_minefield import MinefieldEnv

FILTERS = {"none": 1, "line 3": 3, "map": "map"}


def rates(sigma: float, sonar_filter: int | str, episodes: int) -> dict:
    """The miss and false-alarm rates of the adjacent reading, over ``episodes`` random-walk episodes."""
    noisy = MinefieldEnv(noise=f"sonar_gauss={sigma}", sonar_filter=sonar_filter)
    clean = MinefieldEnv()
    rng = np.random.default_rng(1)
    miss = alarm = adjacent = farther = 0
    for episode in range(episodes):
        seen, _ = noisy.reset(seed=episode)
        truth, info = clean.reset(seed=episode)
        for _ in range(clean.max_steps):
            near, said = truth[:5] == 1.0, seen[:5] == 1.0
            miss += int((near & ~said).sum())
            alarm += int((~near & said).sum())
            adjacent += int(near.sum())
            farther += int((~near).sum())
            action = int(rng.choice(np.flatnonzero(info["action_mask"])))
            seen, *_ = noisy.step(action)
            truth, _, terminated, truncated, info = clean.step(action)
            if terminated or truncated:
                break
    return {"adjacent_read_free": miss / adjacent, "free_read_adjacent": alarm / farther, "rays": adjacent + farther}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--out", default="benchmarks/filter_accuracy.json")
    args = parser.parse_args()
    table = {}
    print("sigma  filter   adjacent read as free %   free read as adjacent %")
    for sigma in (0.5, 1.0, 2.0):
        for label, sonar_filter in FILTERS.items():
            cell = rates(sigma, sonar_filter, args.episodes)
            table[f"{sigma:g} {label}"] = cell
            print(
                f"{sigma:5g}  {label:7s}  {cell['adjacent_read_free'] * 100:23.1f}   "
                f"{cell['free_read_adjacent'] * 100:23.1f}"
            )
    Path(args.out).write_text(json.dumps({"episodes": args.episodes, "cells": table}, indent=2) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
