"""What the agents share (agent.py): the seed both TDFalcon and BPQLearner draw their random numbers from."""

import pytest

from falcon_core import BPQLearner, ParameterError, TDFalcon


@pytest.mark.parametrize("seed", [-1, "a", 1.5, True], ids=["negative", "string", "float", "bool"])
@pytest.mark.parametrize("make", [lambda s: TDFalcon(13, n_actions=5, seed=s), lambda s: BPQLearner(13, 5, seed=s)])
def test_a_seed_numpy_cannot_take_is_refused_naming_the_seed(make, seed):
    with pytest.raises(ParameterError, match=r"^seed=.* is not allowed: expected an integer in \[0, inf\]$"):
        make(seed)
