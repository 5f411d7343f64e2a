"""The owner of a network's node arrays (node_arrays.py, and the compiled ``NodeArrays`` that mirrors it): the
weights seen are the live ones while the arrays grow, the arrays make room before a commit, and writes that would
overrun them or name a node that is not committed are refused. Each test failed before its fix."""

import numpy as np
import pytest
from helpers.agents import BACKENDS, growing_agent

from falcon_core import ParameterError, backend


@pytest.mark.parametrize("backend_name", BACKENDS)
def test_a_learn_step_that_grows_the_arrays_without_a_commit_is_seen_by_the_weights(backend_name):
    """The reproduction of the stale views: node 0 learns a reward of 1 while the arrays grow."""
    agent = growing_agent(backend_name, 63)
    agent.learn([0.0], 0, 1.0, [0.0], True)
    assert agent.n_nodes == 63  # learned into node 0, no commit
    np.testing.assert_allclose(agent.art.weights(2)[0], [0.375, 0.1484375])


@pytest.mark.parametrize("backend_name", BACKENDS)
def test_an_agent_at_full_capacity_makes_room_before_it_commits(backend_name):
    agent = growing_agent(backend_name, 63)
    assert agent.art.capacity == 64
    agent.learn(np.array([0.5]), 0, 0.0, np.array([0.5]), True)  # a commit writes row 64: the arrays grow first
    assert agent.n_nodes == 64 and agent.art.capacity == 128
    np.testing.assert_array_equal(agent.art.weights(0)[63], [0.5, 0.5])
    np.testing.assert_array_equal(agent.art.weights(0)[64], [1.0, 1.0])


@pytest.mark.parametrize("backend_name", BACKENDS)
def test_the_owner_of_the_arrays_refuses_writes_that_would_overrun_them(backend_name):
    """Each backend's owner (the compiled ``NodeArrays`` or the NumPy one) checks what its Python interface is given."""
    agent = growing_agent(backend_name, 3)
    nodes = agent.art.nodes
    rows = [np.zeros(2), np.array([1.0]), np.array([0.5, 0.5])]
    with pytest.raises((ParameterError, ValueError), match="channel|shape"):
        nodes.commit(rows[:2])
    with pytest.raises((ParameterError, ValueError), match="shape"):
        nodes.learn(0, [np.zeros(5), rows[1], rows[2]])
    with pytest.raises(ParameterError, match="wins has 2 counts, expected 3"):
        nodes.set_wins([1, 2])
    with pytest.raises(ParameterError, match="weights"):
        nodes.replace([np.ones((2, 2)), np.ones((3, 1)), np.ones((2, 2))])
    assert agent.n_nodes == 3 and nodes.capacity == 64
    for view in (nodes.weights(0), nodes.norms(0), nodes.inverses(0), nodes.wins(), nodes.marks()):
        assert not view.flags.writeable  # every read is a read-only view: the owner alone writes


@pytest.mark.parametrize("backend_name", BACKENDS)
def test_both_owners_refuse_a_node_that_is_not_committed(backend_name):
    """The NumPy owner answers as the compiled one does, instead of writing into a free row."""
    nodes = growing_agent(backend_name, 3).art.nodes
    with pytest.raises(ParameterError, match="node 3 is not committed"):
        nodes.count_win(3)
    with pytest.raises(ParameterError, match="node 5 is not committed"):
        nodes.mark([0, 5], 1)
    with pytest.raises(ParameterError, match="node -1 is not committed"):
        nodes.assign(0, -1, np.zeros(2))
    assert list(nodes.marks()) == [0, 0, 0] and list(nodes.wins()) == [0, 0, 0]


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
