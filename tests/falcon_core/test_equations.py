"""The equations every NumPy path shares (equations.py), as both backends apply them: the lattice a random
continuous action is drawn on."""

import numpy as np
import pytest

from falcon_core import TDFalcon


@pytest.mark.parametrize("backend", ["compiled", "numpy"])
def test_exploration_on_a_lattice_draws_only_its_points(backend):
    """``explore_lattice=5``: every random steering, explored or for a state no node holds, is 0, 0.25, ... 1."""
    s = np.array([0.5])
    for kwargs in ({"epsilon_start": 1.0, "epsilon_floor": 1.0}, {"epsilon_start": 0.0, "epsilon_floor": 0.0}):
        lattice = TDFalcon(1, action_dim=1, seed=0, explore_lattice=5, backend=backend, **kwargs)
        draws = {float(lattice.act(s)[0]) for _ in range(200)}  # no node is committed: every action is random
        assert draws == {0.0, 0.25, 0.5, 0.75, 1.0}
    uniform = TDFalcon(1, action_dim=1, seed=0, backend=backend, epsilon_start=1.0, epsilon_floor=1.0)
    assert len({float(uniform.act(s)[0]) for _ in range(200)}) == 200
