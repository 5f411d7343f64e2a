"""Block summaries of trial records and their statistics over runs.

Means with Student's t intervals for the block tables, and the protocol of Agarwal et al.
(NeurIPS 2021, "Deep RL at the edge of the statistical precipice") for comparing arms: the
interquartile mean with stratified-bootstrap intervals, performance profiles and the
probability of improvement (SciPy's distributions and bootstrap).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

BLOCK_METRICS = ("success", "mine", "timeout", "normalized_steps", "nodes", "us_cycle", "us_agent", "return")
LATE_TRIALS = 1000  # the last trials of a run that its "late" figures summarize


def normalized_steps(trials: Sequence[dict]) -> float:
    """Over successful trials: sum of steps / sum of shortest distances (1.0 = shortest paths)."""
    wins = [t for t in trials if t["outcome"] == "success" and t["shortest_distance"] not in ("", None)]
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
        "return": sum(float(t.get("return") or 0.0) for t in trials) / n,  # results made before 0.4 kept none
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
    import scipy.stats  # SciPy is imported where a statistic is computed, not with the command line

    x = np.asarray([v for v in values if not math.isnan(v)], dtype=np.float64)
    if x.size == 0:
        return {"mean": math.nan, "std": math.nan, "ci95": math.nan, "min": math.nan, "max": math.nan, "n": 0}
    std = float(x.std(ddof=1)) if x.size > 1 else 0.0
    return {
        "mean": float(x.mean()),
        "std": std,
        "ci95": float(scipy.stats.t.ppf(0.975, x.size - 1)) * std / math.sqrt(x.size) if x.size > 1 else 0.0,
        "min": float(x.min()),
        "max": float(x.max()),
        "n": int(x.size),
    }


BOOTSTRAP_RESAMPLES = 2000  # resamples of every bootstrap interval
BOOTSTRAP_SEED = 0  # the bootstrap's own generator: a report is the same every time it is made


def iqm(values: Sequence[float]) -> float:
    """The interquartile mean: the mean of the middle half of the values (25% trimmed from each end)."""
    import scipy.stats  # SciPy is imported where a statistic is computed, not with the command line

    return float(scipy.stats.trim_mean(np.asarray(values, dtype=np.float64), 0.25))


def iqm_interval(groups: Sequence[Sequence[float]]) -> dict:
    """IQM over every value and its 95% stratified-bootstrap interval (Agarwal et al., NeurIPS 2021).

    Each inner sequence is one stratum (a task, or a seed group): the bootstrap resamples runs
    within each stratum, so every resample keeps each stratum's number of runs.
    """
    import scipy.stats

    strata = [np.asarray(g, dtype=np.float64) for g in groups if len(g)]
    pooled = np.concatenate(strata)
    if pooled.size < 2 or np.all(pooled == pooled[0]):
        value = float(pooled[0]) if pooled.size else math.nan
        return {"iqm": iqm(pooled) if pooled.size else math.nan, "low": value, "high": value, "n": int(pooled.size)}
    rng = np.random.default_rng(BOOTSTRAP_SEED)
    estimates = np.empty(BOOTSTRAP_RESAMPLES)
    for i in range(BOOTSTRAP_RESAMPLES):
        sample = np.concatenate([s[rng.integers(0, s.size, s.size)] for s in strata])
        estimates[i] = scipy.stats.trim_mean(sample, 0.25)
    low, high = np.percentile(estimates, [2.5, 97.5])
    return {"iqm": iqm(pooled), "low": float(low), "high": float(high), "n": int(pooled.size)}


def probability_of_improvement(x: Sequence[float], y: Sequence[float]) -> dict:
    """P(X > Y) + P(X = Y) / 2 of a run of arm x against a run of arm y, with a 95% bootstrap interval.

    The Mann-Whitney statistic over all pairs of runs, divided by their number (Agarwal et al.).
    """
    import scipy.stats

    a, b = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)

    def statistic(first: np.ndarray, second: np.ndarray, axis: int = -1) -> np.ndarray:
        greater = (first[..., :, None] > second[..., None, :]).mean(axis=(-2, -1))
        equal = (first[..., :, None] == second[..., None, :]).mean(axis=(-2, -1))
        return greater + 0.5 * equal

    point = float(statistic(a, b))
    if a.size < 2 or b.size < 2:
        return {"p": point, "low": math.nan, "high": math.nan}
    result = scipy.stats.bootstrap(
        (a, b),
        statistic,
        n_resamples=BOOTSTRAP_RESAMPLES,
        method="percentile",
        vectorized=True,
        rng=np.random.default_rng(BOOTSTRAP_SEED),
    )
    return {"p": point, "low": float(result.confidence_interval.low), "high": float(result.confidence_interval.high)}


def performance_profile(values: Sequence[float], thresholds: Sequence[float]) -> dict:
    """The fraction of runs scoring above each threshold, with 95% bootstrap bands (a performance profile)."""
    x = np.asarray(values, dtype=np.float64)
    taus = np.asarray(thresholds, dtype=np.float64)
    fraction = (x[:, None] > taus[None, :]).mean(axis=0)
    rng = np.random.default_rng(BOOTSTRAP_SEED)
    samples = x[rng.integers(0, x.size, (BOOTSTRAP_RESAMPLES, x.size))]
    boot = (samples[:, :, None] > taus[None, None, :]).mean(axis=1)
    low, high = np.percentile(boot, [2.5, 97.5], axis=0)
    return {"thresholds": taus.tolist(), "fraction": fraction.tolist(), "low": low.tolist(), "high": high.tolist()}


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
