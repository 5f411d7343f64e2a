"""Moved to ``tests/helpers/commands.py``: kept for test files not yet importing ``helpers.commands``."""

from helpers.commands import TINY, run_main

__all__ = ["TINY", "run_main"]
