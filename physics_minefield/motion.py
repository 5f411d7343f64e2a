"""The five-move controller of the paper: turn relative to the heading, then move one cell."""

from __future__ import annotations

from enum import IntEnum

import numpy as np

from physics_minefield.errors import MinefieldError
from physics_minefield.layout import HEADING_STEPS


class Move(IntEnum):
    """The discrete actions: a turn of (value - 2) octants relative to the heading, then one cell along it."""

    LEFT_90 = 0
    LEFT_45 = 1
    STRAIGHT = 2
    RIGHT_45 = 3
    RIGHT_90 = 4


TURN_AROUND = 4  # octants: the 180-degree turn made when no move is valid


def discrete_action(action: object, n: int) -> int:
    """An action as clients send it (int, NumPy integer, 0-d integer array) as an int in [0, n - 1]."""
    if isinstance(action, np.ndarray) and action.ndim == 0 and action.dtype.kind in "iu":
        action = action.item()
    if isinstance(action, (bool, np.bool_)) or not isinstance(action, (int, np.integer)) or not 0 <= action < n:
        raise MinefieldError(
            f"action={action!r} is not allowed: expected an integer in [0, {n - 1}] "
            "(a Python int, a NumPy integer or a 0-d integer array)"
        )
    return int(action)


def move_heading(heading: int, move: int) -> int:
    """The new absolute heading after ``move``."""
    return (heading + int(move) - 2) % 8


def valid_moves(cell: tuple[int, int], heading: int, size: int) -> np.ndarray:
    """Boolean mask of the moves whose destination stays on the field."""
    x, y = cell
    steps = (HEADING_STEPS[(heading + turn) % 8] for turn in range(-2, 3))
    return np.array([0 <= x + dx < size and 0 <= y + dy < size for dx, dy in steps])


def destination(cell: tuple[int, int], heading: int, move: int) -> tuple[tuple[int, int], int]:
    """The cell and heading a move leads to."""
    new_heading = move_heading(heading, move)
    dx, dy = HEADING_STEPS[new_heading]
    return (cell[0] + dx, cell[1] + dy), new_heading
