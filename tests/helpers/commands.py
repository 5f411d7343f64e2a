"""What the tests of the command line share: a tiny field and ``main`` with argparse's exits as codes."""

from physics_minefield.lab.cli import main

TINY = ["--size", "6", "--mines", "2", "--quiet"]  # a 6 x 6 field with 2 mines, no progress bars


def run_main(args: list[str]) -> int:
    """The exit code of ``minefield ARGS`` run in this process (argparse's own errors exit 2)."""
    try:
        return main(args)
    except SystemExit as exit_info:
        return int(exit_info.code)
