"""Drifting mines: every mine floats at a slow speed in a direction of its own, through the whole episode.

Run it in the lab:  minefield train --env examples/variants/drifting_mines.py:DriftingMines --env-arg drift=0.2
"""

import dataclasses
import math

import numpy as np

from physics_minefield import MinefieldContinuousEnv
from physics_minefield.layout import Layout, draw_layout
from physics_minefield.obstacles import Obstacle


class DriftingMines(MinefieldContinuousEnv):
    """The continuous world's five moves with the field's mines made moving circles (touching one is still a
    mine): each drifts at ``drift`` cells/s in a direction drawn with the field."""

    def __init__(self, drift: float = 0.2, **arguments: object) -> None:
        super().__init__(controller="moves", **arguments)
        if not 0.0 <= drift <= 1.0:
            raise ValueError(f"drift={drift!r} is not allowed: expected cells/s in [0, 1]")
        self.drift = drift
        self.floating: tuple = ()

    def draw_field(self, rng: np.random.Generator) -> Layout:
        layout = draw_layout(rng, self.size, self.n_mines)
        angles = rng.uniform(0.0, 2.0 * math.pi, len(layout.mines))
        self.floating = tuple(zip(layout.mines, angles))
        return dataclasses.replace(layout, mines=())  # no mine stands still

    def obstacles(self) -> tuple[Obstacle, ...]:
        return tuple(
            Obstacle((tuple(map(float, cell)),), 0.35, (self.drift * math.cos(a), self.drift * math.sin(a)), "mine")
            for cell, a in self.floating
        )
