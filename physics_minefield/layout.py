"""Minefield layouts: the grid geometry, drawing a new field per trial, and hand-given layouts.

Cells are integer (x, y), x to the right and y downward; headings 0..7 run clockwise from
north (0 = N = decreasing y, 2 = E).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from physics_minefield.errors import Integer, MinefieldError, check

MIN_SIZE, MAX_SIZE = 4, 256  # cells a side
HEADING_VECTORS = np.array([(0, -1), (1, -1), (1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1)], dtype=np.int64)
Cell = tuple[int, int]


@dataclass(frozen=True)
class Layout:
    """One field: its size, the vehicle's start cell and heading, the target and the mines."""

    size: int  # cells a side, in [4, 256]
    vehicle: Cell
    heading: int  # 0..7 clockwise from north
    target: Cell
    mines: tuple[Cell, ...]


HEADING_STEPS = tuple((int(x), int(y)) for x, y in HEADING_VECTORS)
_OCTANT_OF_SIGNS = {step: index for index, step in enumerate(HEADING_STEPS)}


def octant(dx: float, dy: float) -> int:
    """Absolute octant 0..7 of the direction (dx, dy) from the signs of its components."""
    signs = ((dx > 0) - (dx < 0), (dy > 0) - (dy < 0))
    if signs == (0, 0):
        raise ValueError("octant of a zero vector is undefined")
    return _OCTANT_OF_SIGNS[signs]


def start_heading(vehicle: Cell, target: Cell) -> int:
    """The octant toward the target, with diagonals snapped to N or S (the paper's task)."""
    heading = octant(target[0] - vehicle[0], target[1] - vehicle[1])
    if heading in (1, 7):
        return 0
    if heading in (3, 5):
        return 4
    return heading


def chebyshev(a: Cell, b: Cell) -> int:
    """Moves needed between two cells when diagonal moves are allowed."""
    return max(abs(a[0] - b[0]), abs(a[1] - b[1]))


def check_field(size: int, n_mines: int) -> None:
    """Refuse a field size or mine count that cannot be drawn."""
    check("size", size, Integer(MIN_SIZE, MAX_SIZE))
    check("n_mines", n_mines, Integer(0, size * size - 2))


def draw_layout(rng: np.random.Generator, size: int, n_mines: int) -> Layout:
    """Draw a field: vehicle, then target, then the mines, uniformly on free cells (no path check)."""
    check_field(size, n_mines)
    cells = rng.choice(size * size, n_mines + 2, replace=False)
    vehicle = (int(cells[0] % size), int(cells[0] // size))
    target = (int(cells[1] % size), int(cells[1] // size))
    mines = tuple((int(c % size), int(c // size)) for c in cells[2:])
    return Layout(size, vehicle, start_heading(vehicle, target), target, mines)


def layout_from_options(spec: Mapping, size: int) -> Layout:
    """Build a hand-given layout, refusing cells off the field, overlaps and bad headings."""
    if not isinstance(spec, Mapping):
        raise MinefieldError(f"options['layout']={spec!r} is not allowed: expected a dict")
    unknown = sorted(set(spec) - {"vehicle", "heading", "target", "mines"})
    if unknown:
        raise MinefieldError(
            f"options['layout'] has unknown key {unknown[0]!r}: expected vehicle, heading, target, mines"
        )
    for key in ("vehicle", "target"):
        if key not in spec:
            raise MinefieldError(f"options['layout'] needs {key!r}: an (x, y) cell")

    def cell(name: str, value: object) -> Cell:
        pair = tuple(value) if isinstance(value, (tuple, list, np.ndarray)) else ()
        whole = all(isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_)) for v in pair)
        if len(pair) != 2 or not whole:
            raise MinefieldError(f"layout {name}={value!r} is not allowed: expected an (x, y) pair of integers")
        x, y = (int(v) for v in pair)
        if not (0 <= x < size and 0 <= y < size):
            raise MinefieldError(f"layout {name}={value!r} is off the field: x and y must lie in [0, {size - 1}]")
        return (x, y)

    vehicle = cell("vehicle", spec["vehicle"])
    target = cell("target", spec["target"])
    listed = spec.get("mines", ())
    if not isinstance(listed, (tuple, list)):
        raise MinefieldError(f"layout mines={listed!r} is not allowed: expected a list of (x, y) cells (may be empty)")
    mines = tuple(cell(f"mines[{i}]", m) for i, m in enumerate(listed))
    if vehicle == target:
        raise MinefieldError(f"layout target={target!r} overlaps the vehicle: they must be on different cells")
    occupied = {vehicle, target}
    for i, mine in enumerate(mines):
        if mine in occupied:
            raise MinefieldError(f"layout mines[{i}]={mine!r} overlaps the vehicle, the target or another mine")
        occupied.add(mine)
    heading = spec.get("heading")
    heading = start_heading(vehicle, target) if heading is None else check("layout heading", heading, Integer(0, 7))
    return Layout(size, vehicle, heading, target, mines)
