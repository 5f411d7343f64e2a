"""What the NumPy backend's activation cache saves: DA act + learn with its hits and with every look-up recomputed.

    python benchmarks/activation_cache.py            # 300 training trials, five alternating rounds
    python benchmarks/activation_cache.py --rounds 3

Trains one DA agent on the NumPy backend (the ``robust`` preset, seed group 0, run 0), then times
``act`` + ``learn`` through the public API in alternating rounds, once as it is and once with the
cache's look-up made to miss every time (each input's activations computed afresh, as without a
cache). Prints the medians and their ratio; writes ``benchmarks/activation_cache.json``.
"""

from __future__ import annotations

import argparse
import json
import statistics
from pathlib import Path

from run import steady_step_cost

from falcon_core import TDFalcon
from falcon_core.activation_cache import ActivationCache
from physics_minefield.lab.config import ExperimentConfig, resolved_params
from physics_minefield.lab.trials import run_seeds, run_trials

HERE = Path(__file__).resolve().parent


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=300, help="training trials before timing (default 300)")
    parser.add_argument("--rounds", type=int, default=5, help="alternating rounds (default 5)")
    parser.add_argument("--steps", type=int, default=1500, help="timed steps a round and arm (default 1500)")
    args = parser.parse_args()
    config = ExperimentConfig(agent="da", trials=args.trials, seed=0)
    params = resolved_params("da", {"preset": "robust"}, config.env)
    agent = TDFalcon(13, n_actions=5, seed=run_seeds(0, 0)[1], backend="numpy", **params)
    _, trained = run_trials(config, 0, agent=agent)
    find = ActivationCache.find
    times: dict[str, list[float]] = {"cached": [], "recomputed": []}
    try:
        for _ in range(args.rounds):
            ActivationCache.find = find
            times["cached"].append(steady_step_cost(trained, args.steps))
            ActivationCache.find = lambda self, key: -1  # every input misses: its activations are computed again
            times["recomputed"].append(steady_step_cost(trained, args.steps))
    finally:
        ActivationCache.find = find
    medians = {arm: statistics.median(values) for arm, values in times.items()}
    ratio = medians["recomputed"] / medians["cached"]
    print(
        f"NumPy backend, DA act + learn at {trained.n_nodes} nodes: {medians['cached']:.1f} us with the cache, "
        f"{medians['recomputed']:.1f} us with every activation recomputed ({ratio:.2f}x)"
    )
    result = {"nodes": trained.n_nodes, "rounds": times, "median_us": medians, "ratio": ratio, **vars(args)}
    (HERE / "activation_cache.json").write_text(json.dumps(result, indent=1) + "\n")


if __name__ == "__main__":
    main()
