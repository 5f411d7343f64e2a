"""Block summaries of trial records and their statistics over runs (mean, spread, 95% interval)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

# two-sided 95% quantiles of Student's t for 1..30 degrees of freedom
_T975 = (
    12.706,
    4.303,
    3.182,
    2.776,
    2.571,
    2.447,
    2.365,
    2.306,
    2.262,
    2.228,
    2.201,
    2.179,
    2.160,
    2.145,
    2.131,
    2.120,
    2.110,
    2.101,
    2.093,
    2.086,
    2.080,
    2.074,
    2.069,
    2.064,
    2.060,
    2.056,
    2.052,
    2.048,
    2.045,
    2.042,
)
BLOCK_METRICS = ("success", "mine", "timeout", "normalized_steps", "nodes", "us_cycle", "us_agent")
LATE_TRIALS = 1000  # the last trials of a run that its "late" figures summarize


def normalized_steps(trials: Sequence[dict]) -> float:
    """Over successful trials: sum of steps / sum of shortest distances (1.0 = shortest paths)."""
    wins = [t for t in trials if t["outcome"] == "success"]
    shortest = sum(float(t["shortest_distance"]) for t in wins)
    return sum(int(t["steps"]) for t in wins) / shortest if shortest else math.nan


def summarize(trials: Sequence[dict]) -> dict:
    """Rates, normalized steps, final node count and mean cost per cycle of a group of trials."""
    n = len(trials)
    steps = sum(int(t["steps"]) for t in trials)
    outcomes = [t["outcome"] for t in trials]
    return {
        "trials": n,
        "success": outcomes.count("success") / n,
        "mine": outcomes.count("mine") / n,
        "timeout": outcomes.count("timeout") / n,
        "wall": outcomes.count("wall") / n,
        "normalized_steps": normalized_steps(trials),
        "nodes": int(trials[-1]["nodes"]),
        "us_cycle": sum(float(t["us_cycle"]) * int(t["steps"]) for t in trials) / steps if steps else math.nan,
        "us_agent": sum(float(t["us_agent"]) * int(t["steps"]) for t in trials) / steps if steps else math.nan,
    }


def blocks(trials: Sequence[dict], block: int) -> list[dict]:
    """Summaries of consecutive blocks of ``block`` trials (the last one may be shorter)."""
    out = []
    for index, start in enumerate(range(0, len(trials), block)):
        part = trials[start : start + block]
        out.append({"block": index, "first_trial": start + 1, "last_trial": start + len(part), **summarize(part)})
    return out


def interval(values: Sequence[float]) -> dict:
    """Mean, standard deviation, 95% confidence half-width (Student's t), min and max."""
    x = np.asarray([v for v in values if not math.isnan(v)], dtype=np.float64)
    if x.size == 0:
        return {"mean": math.nan, "std": math.nan, "ci95": math.nan, "min": math.nan, "max": math.nan, "n": 0}
    std = float(x.std(ddof=1)) if x.size > 1 else 0.0
    t = _T975[min(x.size - 1, len(_T975)) - 1] if x.size > 1 else 0.0
    t = t if x.size - 1 <= len(_T975) else 1.96
    return {
        "mean": float(x.mean()),
        "std": std,
        "ci95": t * std / math.sqrt(x.size) if x.size > 1 else 0.0,
        "min": float(x.min()),
        "max": float(x.max()),
        "n": int(x.size),
    }


def across_runs(per_run_blocks: Sequence[Sequence[dict]]) -> list[dict]:
    """For each block index: every metric's statistics over the runs."""
    out = []
    for index in range(min(len(b) for b in per_run_blocks)):
        rows = [b[index] for b in per_run_blocks]
        entry = {"block": index, "first_trial": rows[0]["first_trial"], "last_trial": rows[0]["last_trial"]}
        for metric in BLOCK_METRICS:
            entry[metric] = interval([float(r[metric]) for r in rows])
        out.append(entry)
    return out


def trials_to(trials: Sequence[dict], level: float, window: int) -> int | None:
    """The first trial at which the success over the last ``window`` trials reaches ``level`` (None: never)."""
    wins = np.cumsum([t["outcome"] == "success" for t in trials])
    for end in range(window, len(trials) + 1):
        if wins[end - 1] - (wins[end - window - 1] if end > window else 0) >= level * window:
            return end
    return None
