"""The example scripts run as their docstrings say (with fewer trials)."""

import re
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow  # a subprocess runs the script end to end

ROOT = Path(__file__).resolve().parent.parent


def test_the_hand_written_loop_reports_success_and_nodes_per_seed():
    script = ROOT / "examples" / "hand_loop.py"
    run = subprocess.run(
        [sys.executable, str(script), "dict(preset='robust')", "3,4", "1020"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert run.returncode == 0, run.stderr[-2000:]
    lines = run.stdout.strip().splitlines()
    assert [re.search(r"seed (\d+):", line).group(1) for line in lines] == ["3", "4"]
    for line in lines:
        success = float(re.search(r"after trial 1000 ([0-9.]+)", line).group(1))
        assert 0.5 < success <= 1.0  # 1000 trials of the default learn the task: well above chance
