"""The test suite's shared setup.

Layout: ``tests/<package>/test_<module>.py``; helpers shared by several files live in the
``helpers`` package beside this file (``from helpers.commands import TINY, run_main``).

Tests that start a subprocess, run a command end to end, build the docs or take more than a few
seconds carry ``@pytest.mark.slow``: ``python -m pytest -q`` runs everything (as CI does),
``python -m pytest -q -m "not slow"`` is the quick loop.
"""

import sys
from pathlib import Path

TESTS = Path(__file__).resolve().parent
if str(TESTS) not in sys.path:  # pytest's pythonpath option does this too; kept for other runners
    sys.path.insert(0, str(TESTS))
