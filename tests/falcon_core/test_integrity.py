"""Integrity of what an agent holds and saves: each test failed before its fix.

Saved weights equal the live ones on both backends across every capacity boundary, the
owner of the arrays refuses writes that would overrun them, rewards outside [0, 1] are refused, any
number of actions works on both backends, and a hand-built agent complement-codes its state.
"""

import numpy as np
import pytest

from falcon_core import ParameterError, TDFalcon, backend
from falcon_core.bp_q import BPQLearner

BACKENDS = ["numpy"] + (["compiled"] if backend() == "compiled" else [])


def _growing_agent(backend_name: str, nodes: int) -> TDFalcon:
    """An agent with ``nodes`` committed nodes, one per distinct state (state vigilance 1)."""
    agent = TDFalcon(
        1, n_actions=1, seed=0, preset="paper", complement_state="all", rho=(1.0, 0.0, 0.0), backend=backend_name
    )
    for i in range(nodes):
        agent.learn([i / 1000], 0, 0.0, [i / 1000], True)
    assert agent.n_nodes == nodes
    return agent


@pytest.mark.parametrize("backend_name", BACKENDS)
def test_a_learn_step_that_grows_the_arrays_without_a_commit_is_seen_by_the_weights(backend_name):
    """The reproduction of the stale views: node 0 learns a reward of 1 while the arrays grow."""
    agent = _growing_agent(backend_name, 63)
    agent.learn([0.0], 0, 1.0, [0.0], True)
    assert agent.n_nodes == 63  # learned into node 0, no commit
    np.testing.assert_allclose(agent.art.weights(2)[0], [0.375, 0.1484375])


@pytest.mark.parametrize("nodes", [63, 64, 127, 128])
@pytest.mark.parametrize("backend_name", BACKENDS)
def test_save_and_load_across_capacity_boundaries_keep_the_live_arrays_and_the_lockstep(backend_name, nodes, tmp_path):
    agent = _growing_agent(backend_name, nodes)
    agent.learn([0.0], 0, 1.0, [0.0], True)  # learning into a node, perhaps while the arrays grow
    path = tmp_path / "agent.npz"
    agent.save(path)
    with np.load(path) as saved:
        for k in range(3):
            live = agent.art.nodes.weights(k)
            np.testing.assert_array_equal(saved[f"w{k}"], live)
    loaded = TDFalcon.load(path)
    rng = np.random.default_rng(1)
    for _ in range(40):
        state = [float(rng.integers(0, 200)) / 1000]
        reward = float(rng.integers(0, 2))
        assert agent.learn(state, 0, reward, state, True) == loaded.learn(state, 0, reward, state, True)
        assert agent.act(state) == loaded.act(state)
    for k in range(3):
        np.testing.assert_array_equal(agent.art.weights(k), loaded.art.weights(k))


@pytest.mark.parametrize("backend_name", BACKENDS)
def test_rules_and_insert_rules_read_the_live_weights(backend_name):
    agent = _growing_agent(backend_name, 63)
    agent.learn([0.0], 0, 1.0, [0.0], True)
    q_of_node_0 = agent.rules()[0].q
    assert q_of_node_0 == pytest.approx(0.375)
    agent.insert_rules([])  # writes the network back: the learned node must survive
    np.testing.assert_allclose(agent.art.weights(2)[0], [0.375, 0.1484375])


@pytest.mark.parametrize("backend_name", BACKENDS)
def test_the_owner_of_the_arrays_refuses_writes_that_would_overrun_them(backend_name):
    """Each backend's owner (the compiled ``NodeArrays`` or the NumPy one) checks what its Python interface is given."""
    agent = _growing_agent(backend_name, 3)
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


@pytest.mark.skipif(backend() != "compiled", reason="the compiled kernel is not built")
def test_the_compiled_owner_refuses_nodes_and_channels_it_does_not_hold():
    nodes = _growing_agent("compiled", 3).art.nodes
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
def test_an_agent_at_full_capacity_makes_room_before_it_commits(backend_name):
    agent = _growing_agent(backend_name, 63)
    assert agent.art.capacity == 64
    agent.learn(np.array([0.5]), 0, 0.0, np.array([0.5]), True)  # a commit writes row 64: the arrays grow first
    assert agent.n_nodes == 64 and agent.art.capacity == 128
    np.testing.assert_array_equal(agent.art.weights(0)[63], [0.5, 0.5])
    np.testing.assert_array_equal(agent.art.weights(0)[64], [1.0, 1.0])


@pytest.mark.parametrize("backend_name", BACKENDS)
@pytest.mark.parametrize("reward", [1.5, -0.1, float("nan"), float("inf"), "high"])
def test_rewards_outside_the_unit_interval_are_refused_and_change_nothing(backend_name, reward):
    agent = TDFalcon(2, n_actions=3, seed=0, backend=backend_name)
    state = np.array([0.2, 0.7])
    with pytest.raises(ParameterError, match=r"reward=.* is not allowed: expected a number in \[0, 1\]"):
        agent.learn(state, 0, reward, state, True)
    assert agent.n_nodes == 0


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


@pytest.mark.parametrize("backend_name", BACKENDS)
def test_int8_masks_as_gymnasium_samples_them_are_taken(backend_name):
    agent = TDFalcon(2, n_actions=5, seed=0, backend=backend_name)
    mask = np.array([0, 0, 1, 0, 0], dtype=np.int8)
    assert all(agent.act(np.array([0.3, 0.4]), mask) == 2 for _ in range(20))


@pytest.mark.parametrize("selection", ["direct", "enumerate"])
def test_a_hand_built_agent_complement_codes_its_whole_state_under_every_preset(selection):
    """The lab passes the minefield's sonar indices; a user's own agent must not lose complement coding."""
    for preset in ("robust", "paper", "reference", "noisy"):
        if selection == "enumerate" and preset != "reference":
            continue
        agent = TDFalcon(13, n_actions=5, selection=selection, preset=preset)
        assert agent.art.channels[0].field_dim == 26, preset


@pytest.mark.parametrize("backend_name", BACKENDS)
def test_both_owners_refuse_a_node_that_is_not_committed(backend_name):
    """The NumPy owner answers as the compiled one does, instead of writing into a free row."""
    nodes = _growing_agent(backend_name, 3).art.nodes
    with pytest.raises(ParameterError, match="node 3 is not committed"):
        nodes.count_win(3)
    with pytest.raises(ParameterError, match="node 5 is not committed"):
        nodes.mark([0, 5], 1)
    with pytest.raises(ParameterError, match="node -1 is not committed"):
        nodes.assign(0, -1, np.zeros(2))
    assert list(nodes.marks()) == [0, 0, 0] and list(nodes.wins()) == [0, 0, 0]
