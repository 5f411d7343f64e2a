"""Rules out of a network and into one (rules.py): exact intervals read from the live weights, round trips,
refusals."""

import numpy as np
import pytest
from helpers.agents import BACKENDS, growing_agent

from falcon_core import ParameterError, TDFalcon
from falcon_core.rules import parse_rules

NAMES = ("near", "far", "side=left", "side=right")
MOVES = ("stay", "go")


def hand_built() -> TDFalcon:
    """Two nodes over a 4-value state ('near' and the side complement-coded, 'far' not)."""
    agent = TDFalcon(4, n_actions=2, seed=0, preset="paper", complement_state=(0, 2, 3))
    # coded state: near, far, left, right, 1-near, 1-left, 1-right
    w1 = np.array(
        [
            [0.2, 0.0, 1.0, 0.0, 0.4, 0.0, 1.0],  # near in [0.2, 0.6], far any, side = left
            [0.0, 0.3, 0.0, 0.0, 0.0, 0.0, 0.0],  # near any, far >= 0.3, side any
            np.ones(7),
        ]
    )
    w2 = np.array([[0.0, 1.0], [1.0, 0.0], [1.0, 1.0]])
    w3 = np.array([[0.93, 0.07], [0.25, 0.5], [1.0, 1.0]])
    agent.art.set_weights([w1, w2, w3], wins=[1204, 3])
    return agent


def test_rules_hold_the_nodes_intervals_action_and_q_with_complement_coding_undone():
    rules = hand_built().rules(NAMES, MOVES)
    assert len(rules) == 2
    first, second = rules
    assert first.intervals == ((0.2, 0.6), (0.0, 1.0), (1.0, 1.0), (0.0, 0.0))
    assert (first.action, first.q, first.wins) == (1, 0.93, 1204)
    assert str(first) == "IF 0.2 <= near <= 0.6 AND side in {left} THEN go (Q 0.93, won 1,204 times)"
    assert second.intervals == ((0.0, 1.0), (0.3, 1.0), (0.0, 1.0), (0.0, 1.0))
    assert str(second) == "IF far >= 0.3 THEN stay (Q 0.25, won 3 times)"  # full-range features left out


def test_feature_ranges_leave_out_bounds_that_say_nothing():
    rule = hand_built().rules(NAMES, MOVES, ((0.2, 1.0), (0.0, 1.0), (0.0, 1.0), (0.0, 1.0)))[0]
    assert rule.conditions()[0] == "near <= 0.6"


@pytest.mark.parametrize("backend", ["compiled", "numpy"])
def test_inserted_rules_rebuild_the_network_and_its_decisions(backend):
    rng = np.random.default_rng(0)
    trained = TDFalcon(4, n_actions=3, seed=1, backend=backend)
    for _ in range(400):
        s = rng.random(4)
        a = trained.act(s)
        trained.learn(s, a, float(rng.random() < 0.5), rng.random(4), bool(rng.random() < 0.3))
    fresh = TDFalcon(4, n_actions=3, seed=1, backend=backend)
    fresh.insert_rules(trained.rules())
    assert fresh.n_nodes == trained.n_nodes > 5
    for k in range(3):
        np.testing.assert_array_equal(fresh.art.weights(k), trained.art.weights(k))
    fresh.rng.bit_generator.state = trained.rng.bit_generator.state  # the same draws for random ties
    states = rng.random((1000, 4))
    decisions = [(trained.act(s, explore=False), trained.last_decision.node) for s in states]
    assert decisions == [(fresh.act(s, explore=False), fresh.last_decision.node) for s in states]


def test_saved_agents_keep_their_win_counts(tmp_path):
    agent = hand_built()
    agent.save(tmp_path / "a.npz")
    assert TDFalcon.load(tmp_path / "a.npz").wins.tolist() == [1204, 3]


TABLE = {"if": {"near": [0.0, 0.5], "side": ["left"]}, "then": "go", "q": 0.8}


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"if": {"nearr": [0.0, 0.5]}}, "rule 2: unknown feature 'nearr'"),
        ({"if": {"near": [0.6, 0.5]}}, "rule 2: near interval \\[0.6, 0.5\\] is empty"),
        ({"q": 1.5}, "rule 2: q = 1.5 is not allowed"),
        ({"then": "jump"}, "rule 2: then = 'jump' is not allowed"),
        ({"if": {"side": ["up"]}}, "rule 2: side value 'up' is not allowed"),
        ({"if": {"near": 0.5}}, "rule 2: near = 0.5 is not allowed"),
        ({"when": 1}, "rule 2: unknown key 'when'"),
    ],
    ids=["unknown-feature", "empty-interval", "q-range", "unknown-action", "unknown-category", "not-a-pair", "key"],
)
def test_a_malformed_rule_is_refused_by_name_and_nothing_is_inserted(change, message):
    agent = TDFalcon(4, n_actions=2, seed=0, preset="paper", complement_state=(0, 2, 3))
    with pytest.raises(ParameterError, match=message):
        agent.insert_rules(parse_rules({"rule": [TABLE, {**TABLE, **change}]}, NAMES, MOVES))
    assert agent.n_nodes == 0


def test_an_upper_bound_on_a_feature_that_is_not_complement_coded_is_refused():
    agent = TDFalcon(4, n_actions=2, seed=0, preset="paper", complement_state=(0, 2, 3))
    rules = parse_rules({"rule": [TABLE, {"if": {"far": [0.0, 0.5]}, "then": "go"}]}, NAMES, MOVES)
    with pytest.raises(ParameterError, match="rule 2: far <= 0.5 needs that feature complement-coded"):
        agent.insert_rules(rules)
    assert agent.n_nodes == 0


def test_a_rules_file_with_one_bad_rule_inserts_nothing(tmp_path):
    from falcon_core import load_rules

    path = tmp_path / "rules.toml"
    path.write_text(
        '[[rule]]\nif = { near = [0.0, 0.5] }\nthen = "go"\n\n[[rule]]\nif = { near = [0.9, 0.1] }\nthen = "go"\n'
    )
    with pytest.raises(ParameterError, match="rule 2"):
        load_rules(path, NAMES, MOVES)
    path.write_text("[[rule]]\nif = {\n")
    with pytest.raises(ParameterError, match="not valid TOML"):
        load_rules(path, NAMES, MOVES)


@pytest.mark.parametrize("backend", ["numpy", "compiled"])
def test_the_fate_of_each_inserted_rule_is_known_and_saved(backend, tmp_path):
    """Node 0 wins and learns (refined), node 1 wins without learning (unchanged), node 2 never wins."""
    source = hand_built()
    rules = source.rules(NAMES, MOVES)
    agent = TDFalcon(
        4, n_actions=2, seed=0, preset="paper", complement_state=(0, 2, 3), rho=(0.0, 0.2, 0.5), backend=backend
    )
    extra = rules[1].__class__(**{**rules[1].__dict__, "q": 0.1})  # a third, low-Q copy of rule 2
    agent.insert_rules([rules[0], rules[1], extra])
    near_left = np.array([0.4, 0.1, 1.0, 0.0])  # inside node 0's box only
    far_right = np.array([0.9, 0.8, 0.0, 1.0])  # outside node 0's box: node 1 wins over its low-Q copy
    assert agent.act(near_left, explore=False) == 1 and agent.last_decision.node == 0
    assert agent.act(far_right, explore=False) == 0 and agent.last_decision.node == 1
    agent.learn(near_left, 1, 0.0, near_left, True)  # a failure at node 0's state: its Q moves
    assert agent.rule_fates() == [(0, "refined"), (1, "unchanged"), (2, "abandoned")]
    path = tmp_path / "agent.npz"
    agent.save(path)
    assert TDFalcon.load(path).rule_fates() == agent.rule_fates()
    assert TDFalcon(4, n_actions=2).rule_fates() == []  # nothing inserted, nothing to tell


@pytest.mark.parametrize("backend_name", BACKENDS)
def test_rules_and_insert_rules_read_the_live_weights(backend_name):
    agent = growing_agent(backend_name, 63)
    agent.learn([0.0], 0, 1.0, [0.0], True)
    q_of_node_0 = agent.rules()[0].q
    assert q_of_node_0 == pytest.approx(0.375)
    agent.insert_rules([])  # writes the network back: the learned node must survive
    np.testing.assert_allclose(agent.art.weights(2)[0], [0.375, 0.1484375])
