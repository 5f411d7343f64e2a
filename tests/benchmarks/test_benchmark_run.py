"""The benchmark script's smoke mode (its quick mode on the smallest samples) runs to the end through the package.

Before the fix it drove the kernel directly past 256 nodes over stale arrays and crashed with a
segmentation fault (or glibc's heap-corruption abort) in 4 of 4 runs. Nothing here asserts a
timing: the figures are checked for being there and finite, not for their size.
"""

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow  # a subprocess runs the script end to end

ROOT = Path(__file__).resolve().parents[2]


def test_quick_benchmark_runs_and_writes_finite_figures(tmp_path):
    out = tmp_path / "results.json"
    run = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "run.py"), "--smoke", "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=600,
        cwd=tmp_path,
    )
    assert run.returncode == 0, run.stderr[-3000:]
    result = json.loads(out.read_text())
    assert result["quick"] is True and result["smoke"] is True
    trained = result["trained"]
    assert {key.split(" (")[0] for key in trained} == {"DA robust", "DA paper", "AE shared pass", "AE literal", "BP"}
    for row in trained.values():
        assert row["nodes"] > 0 and math.isfinite(row["agent_us_median"])
    assert all(math.isfinite(v) and v > 0 for v in result["ratios"].values())
    assert (tmp_path / "growth.png").stat().st_size > 0
