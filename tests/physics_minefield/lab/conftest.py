"""Fixtures the lab's test files share."""

import pytest
from helpers.commands import TINY, run_main


@pytest.fixture(scope="session")
def saved(tmp_path_factory):
    """A DA agent and a steering agent trained a few trials by the lab, with their recorded worlds (read only:
    the tests that use them write elsewhere)."""
    root = tmp_path_factory.mktemp("saved")
    for name, world in (("grid", []), ("steer", ["--env", "continuous"])):
        args = ["train", "--trials", "20", "--evaluation-episodes", "0", "--out", str(root / name), *TINY, *world]
        assert run_main(args) == 0
    return root
