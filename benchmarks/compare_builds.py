"""The per-step cost of this source tree against an earlier commit's, built and measured side by side.

    python benchmarks/compare_builds.py e9d53ee            # rounds of both trees, alternating
    python benchmarks/compare_builds.py e9d53ee --rounds 3 --trials 1500

The earlier commit is checked out into a temporary git worktree and its kernel built there
(``python setup.py build_ext --inplace``); each round runs one process per tree that trains the
same DA agent (the ``robust`` preset, seed group 0, run 0) and times ``act`` + ``learn`` through the
public API at its trained size, one that does the same on the NumPy backend (after fewer trials),
and one that times the stock environments' ``step`` (random valid actions, the median over 20,000
steps, the best of three). Prints the medians and their ratios; writes
``benchmarks/compare_builds.json``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

MEASURE = """
import json, sys
sys.path.insert(0, {tree!r}); sys.path.insert(0, {tree!r} + "/benchmarks")
import falcon_core
assert falcon_core.__file__.startswith({tree!r}), falcon_core.__file__
from falcon_core import TDFalcon
from physics_minefield.lab.config import ExperimentConfig, resolved_params
from physics_minefield.lab.trials import run_seeds, run_trials
from run import steady_step_cost
config = ExperimentConfig(agent="da", trials={trials}, seed=0)
# the robust preset named: the same parameters in every version (the lab's grid default adds loop breaking since
# 0.4, whose cost benchmarks/run.py reports beside)
params = resolved_params("da", {{"preset": "robust"}}, config.env)
agent = TDFalcon(13, n_actions=5, seed=run_seeds(0, 0)[1], backend={backend!r}, **params)
_, trained = run_trials(config, 0, agent=agent)
print(json.dumps({{"nodes": trained.n_nodes, "us": min(steady_step_cost(trained) for _ in range(3))}}))
"""


MEASURE_ENV = """
import json, sys
sys.path.insert(0, {tree!r}); sys.path.insert(0, {tree!r} + "/benchmarks")
import numpy as np
import physics_minefield
assert physics_minefield.__file__.startswith({tree!r}), physics_minefield.__file__
from physics_minefield import MinefieldContinuousEnv, MinefieldEnv
from run import median_us, stepper
worlds = {{"discrete": MinefieldEnv(), "continuous": MinefieldContinuousEnv()}}
print(json.dumps({{name: min(median_us(stepper(env, np.random.default_rng(0)), 20000) for _ in range(3))
                  for name, env in worlds.items()}}))
"""


def measure(tree: Path, trials: int, template: str = MEASURE, backend: str = "compiled") -> dict:
    """One process: train in ``tree``'s code and time its steps (the best of three medians)."""
    code = template.format(tree=str(tree), trials=trials, backend=backend)
    out = subprocess.run([sys.executable, "-c", code], cwd=tempfile.gettempdir(), capture_output=True, text=True)
    if out.returncode:
        raise SystemExit(f"measuring {tree} failed:\n{out.stderr}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("commit", help="the earlier commit to compare with")
    parser.add_argument("--rounds", type=int, default=2, help="alternating rounds of both trees (default 2)")
    parser.add_argument("--trials", type=int, default=1500, help="training trials before timing (default 1500)")
    parser.add_argument(
        "--numpy-trials", type=int, default=300, help="training trials of the NumPy backend's agent (default 300)"
    )
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        old = Path(folder) / "old"
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(old), args.commit], check=True)
        try:
            subprocess.run(
                [sys.executable, "setup.py", "build_ext", "--inplace"], cwd=old, check=True, capture_output=True
            )
            rounds = [
                {
                    "old": measure(old, args.trials),
                    "new": measure(ROOT, args.trials),
                    "old_env": measure(old, 0, MEASURE_ENV),
                    "new_env": measure(ROOT, 0, MEASURE_ENV),
                    "old_numpy": measure(old, args.numpy_trials, backend="numpy"),
                    "new_numpy": measure(ROOT, args.numpy_trials, backend="numpy"),
                }
                for _ in range(args.rounds)
            ]
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(old)], check=False)
    old_us = statistics.median(r["old"]["us"] for r in rounds)
    new_us = statistics.median(r["new"]["us"] for r in rounds)
    steps = {
        world: {
            "old_us": statistics.median(r["old_env"][world] for r in rounds),
            "new_us": statistics.median(r["new_env"][world] for r in rounds),
        }
        for world in rounds[0]["new_env"]
    }
    numpy_old = statistics.median(r["old_numpy"]["us"] for r in rounds)
    numpy_new = statistics.median(r["new_numpy"]["us"] for r in rounds)
    result = {
        "commit": args.commit,
        "trials": args.trials,
        "rounds": rounds,
        "old_us": old_us,
        "new_us": new_us,
        "speed_up": old_us / new_us,
        "env_step": steps,
        "numpy_backend": {"trials": args.numpy_trials, "old_us": numpy_old, "new_us": numpy_new},
    }
    print(
        f"DA act + learn at {rounds[0]['new']['nodes']} nodes: {args.commit} {old_us:.2f} us, this tree "
        f"{new_us:.2f} us: {old_us / new_us:.2f}x"
    )
    print(
        f"DA act + learn on the NumPy backend at {rounds[0]['new_numpy']['nodes']} nodes: {args.commit} "
        f"{numpy_old:.1f} us, this tree {numpy_new:.1f} us: {numpy_new / numpy_old:.3f} of the earlier time"
    )
    for world, step in steps.items():
        print(
            f"{world} env.step: {args.commit} {step['old_us']:.2f} us, this tree {step['new_us']:.2f} us: "
            f"{step['new_us'] / step['old_us']:.3f} of the earlier time"
        )
    (ROOT / "benchmarks" / "compare_builds.json").write_text(json.dumps(result, indent=1) + "\n")


if __name__ == "__main__":
    main()
