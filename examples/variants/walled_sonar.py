"""A long-range sonar of nine rays in a field with two walls: polygon obstacles and a placement rule of its own.

Run it in the lab:  minefield train --env examples/variants/walled_sonar.py:WalledField --runs 2
"""

import numpy as np

from physics_minefield import MinefieldContinuousEnv
from physics_minefield.layout import Layout, draw_layout
from physics_minefield.obstacles import Obstacle


class WalledField(MinefieldContinuousEnv):
    """The continuous world's five moves with a sonar of nine rays reaching 24 cells, and two walls that split
    the field; nothing is placed on a wall."""

    WALLS = (((2.5, 4.5), (9.5, 4.5), (9.5, 5.5), (2.5, 5.5)), ((6.5, 10.5), (13.5, 10.5), (13.5, 11.5), (6.5, 11.5)))

    def __init__(self, **arguments: object) -> None:
        super().__init__(controller="moves", sonar_rays=9, sonar_range=24.0, **arguments)

    def obstacles(self) -> tuple[Obstacle, ...]:
        return tuple(Obstacle(wall) for wall in self.WALLS)

    def on_wall(self, cell: tuple[int, int]) -> bool:
        x, y = cell
        return any(a[0] < x < b[0] and a[1] < y < c[1] for a, b, c, _ in self.WALLS)

    def draw_field(self, rng: np.random.Generator) -> Layout:
        while True:
            layout = draw_layout(rng, self.size, self.n_mines)
            cells = [layout.vehicle, layout.target, *layout.mines]
            if not any(self.on_wall(tuple(int(v) for v in cell)) for cell in cells):
                return layout
