"""Tests of physics_minefield.lab.stats: the statistics of runs."""

import numpy as np
import pytest
import scipy.stats

from physics_minefield.lab.stats import (
    interval,
    iqm,
    iqm_interval,
    performance_profile,
    probability_of_improvement,
)


def test_the_iqm_is_the_mean_of_the_middle_half():
    assert iqm([0, 1, 2, 3, 4, 5, 6, 100]) == pytest.approx(3.5)  # 2, 3, 4, 5: the outliers do not count


@pytest.mark.slow
def test_the_bootstrap_interval_of_the_iqm_covers_the_truth_and_shrinks_with_runs():
    rng = np.random.default_rng(1)
    narrow = iqm_interval([rng.uniform(0, 1, 4000)])
    assert narrow["low"] < 0.5 < narrow["high"] and narrow["high"] - narrow["low"] < 0.03  # IQM of U(0,1) is 0.5
    wide = iqm_interval([rng.uniform(0, 1, 40)])
    assert wide["high"] - wide["low"] > narrow["high"] - narrow["low"]


@pytest.mark.slow
def test_the_bootstrap_is_stratified_by_seed_group():
    """Two groups of constant runs: every resample keeps each group's count, so the IQM cannot move."""
    result = iqm_interval([[0.2] * 10, [0.8] * 10])
    assert result["iqm"] == pytest.approx(0.5)
    assert result["low"] == pytest.approx(0.5) and result["high"] == pytest.approx(0.5)


def test_probability_of_improvement_on_known_cases():
    assert probability_of_improvement([0.9, 0.95, 0.99], [0.1, 0.2, 0.3])["p"] == 1.0
    assert probability_of_improvement([0.5, 0.5], [0.5, 0.5])["p"] == 0.5  # ties count half
    x, y = [0.1, 0.4, 0.8], [0.2, 0.3, 0.9]
    expected = scipy.stats.mannwhitneyu(x, y).statistic / 9
    p = probability_of_improvement(x, y)
    assert p["p"] == pytest.approx(expected) and p["low"] <= p["p"] <= p["high"]


def test_a_performance_profile_counts_runs_above_each_threshold():
    profile = performance_profile([0.5, 0.9, 0.99, 1.0], [0.0, 0.5, 0.95, 1.0])
    assert profile["fraction"] == [1.0, 0.75, 0.5, 0.0]
    assert all(lo <= f <= hi for lo, f, hi in zip(profile["low"], profile["fraction"], profile["high"]))


def test_the_t_interval_uses_scipys_quantiles():
    values = [0.1, 0.4, 0.35, 0.8, 0.5]
    half = scipy.stats.t.ppf(0.975, 4) * np.std(values, ddof=1) / np.sqrt(5)
    assert interval(values)["ci95"] == pytest.approx(half)
