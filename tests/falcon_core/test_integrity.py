"""Integrity of what an agent holds, where the compiled kernel is concerned: each test failed before its fix.

The compiled owner of the arrays refuses nodes and channels it does not hold, and any number of actions works the
same on both backends. (The tests of the NumPy owner, of saving and of the inputs are in test_node_arrays.py,
test_falcon_archive.py and test_inputs.py.)
"""

import numpy as np
import pytest
from helpers.agents import BACKENDS, growing_agent

from falcon_core import ParameterError, TDFalcon, backend
from falcon_core.bp_q import BPQLearner


@pytest.mark.skipif(backend() != "compiled", reason="the compiled kernel is not built")
def test_the_compiled_owner_refuses_nodes_and_channels_it_does_not_hold():
    nodes = growing_agent("compiled", 3).art.nodes
    rows = [np.zeros(2), np.array([1.0]), np.array([0.5, 0.5])]
    with pytest.raises(ParameterError, match="node 3 is not committed"):
        nodes.learn(3, rows)
    with pytest.raises(ParameterError, match="node -1 is not committed"):
        nodes.count_win(-1)
    with pytest.raises(ParameterError, match="channel 3 does not exist"):
        nodes.weights(3)
    with pytest.raises(ValueError, match=r"expected a writable C-contiguous float64 array of shape \(2,\)"):
        nodes.assign(0, 0, np.zeros(3))


@pytest.mark.parametrize("backend_name", BACKENDS)
def test_more_than_64_actions_work_the_same_on_both_backends(backend_name):
    agents = {b: TDFalcon(3, n_actions=100, seed=5, backend=b) for b in BACKENDS}
    rng = np.random.default_rng(0)
    for _ in range(200):
        state = rng.random(3)
        mask = rng.random(100) < 0.5
        mask[rng.integers(100)] = True
        actions = {b: a.act(state, mask) for b, a in agents.items()}
        assert len(set(actions.values())) == 1
        action = actions[BACKENDS[0]]
        assert mask[action]
        reward = float(rng.random() < 0.3)
        targets = {b: a.learn(state, action, reward, state, True) for b, a in agents.items()}
        assert len(set(targets.values())) == 1
    bp = BPQLearner(3, 100, seed=0, backend=backend_name)
    assert 0 <= bp.act(np.array([0.1, 0.2, 0.3])) < 100
