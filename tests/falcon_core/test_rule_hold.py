"""Inserted rules that hold (``rule_hold``): exploited while their Q holds, never widened, released when failing.

Every test runs on both backends, on a one-feature state (coded (s, 1 - s)) and two actions.
"""

import numpy as np
import pytest

from falcon_core import Rule, TDFalcon
from falcon_core.backends import backend

BACKENDS = ["numpy"] + (["compiled"] if backend() == "compiled" else [])
RULE = Rule(intervals=((0.2, 0.4),), action=1, q=0.9)  # IF s in [0.2, 0.4] THEN action 1, Q 0.9


def agent(backend_name: str, **params) -> TDFalcon:
    a = TDFalcon(1, n_actions=2, seed=0, backend=backend_name, epsilon_start=1.0, epsilon_decay=0.0, **params)
    a.insert_rules([RULE])
    return a


@pytest.mark.parametrize("backend_name", BACKENDS)
def test_a_held_rule_is_exploited_at_every_exploring_step(backend_name):
    held = agent(backend_name, rule_hold=0.6)
    assert held.art.held.tolist() == [True]
    assert {held.act([0.3]) for _ in range(40)} == {1}  # epsilon 1: every step explores, the rule answers
    assert held.last_decision.node == 0 and not held.last_decision.explored
    assert held.wins.tolist() == [40]
    ordinary = agent(backend_name)  # rule_hold None: the inserted node is an ordinary one
    assert {ordinary.act([0.3]) for _ in range(40)} == {0, 1}
    assert {held.act([0.8]) for _ in range(40)} == {0, 1}  # outside the rule's box: exploration as usual


@pytest.mark.parametrize("backend_name", BACKENDS)
def test_a_rule_that_keeps_succeeding_is_never_widened(backend_name):
    """Successes in states beside the box are learned by new nodes; without the hold the rule's box grows.

    Held, the rule learns the targets of its own action in its box as they come (its Q becomes 1 here);
    an ordinary node's Q is the low end of its reward box and stays 0.9.
    """
    for hold, expected_box, q in ((0.6, [0.2, 0.6], 1.0), (None, [0.2, 0.55], 0.9)):
        a = agent(backend_name, rule_hold=hold, rho=(0.0, 0.2, 0.75), containment=None)
        for s in (0.3, 0.45, 0.35, 0.25):
            a.learn([s], 1, 1.0, [s], True)
        np.testing.assert_allclose(a.art.weights(0)[0], expected_box)
        assert a.art.weights(2)[0][0] == pytest.approx(q)
        assert a.n_nodes == (2 if hold else 1)


@pytest.mark.parametrize("backend_name", BACKENDS)
def test_a_rule_that_keeps_failing_loses_its_hold_for_good(backend_name):
    a = agent(backend_name, rule_hold=0.6, q_window=None)
    targets = [a.learn([0.3], 1, 0.0, [0.9], False) for _ in range(20)]  # TD steps towards 0.9 * 0.5
    assert targets[0] < 0.9 and targets[-1] < 0.6
    assert not a.art.held.any()
    assert {a.act([0.3]) for _ in range(40)} == {0, 1}  # explored again
    a.learn([0.3], 1, 1.0, [0.3], True)
    assert not a.art.held.any()


@pytest.mark.parametrize("backend_name", BACKENDS)
def test_holds_are_saved_and_loaded(backend_name, tmp_path):
    a = agent(backend_name, rule_hold=0.6)
    a.insert_rules([Rule(intervals=((0.7, 0.9),), action=0, q=0.8)])
    assert a.art.held.tolist() == [True, True]  # a second insertion keeps the first one's hold
    a.save(tmp_path / "a.npz")
    loaded = TDFalcon.load(tmp_path / "a.npz")
    assert loaded.art.held.tolist() == [True, True]
    assert [loaded.act([0.3]) for _ in range(5)] == [a.act([0.3]) for _ in range(5)]


@pytest.mark.slow
@pytest.mark.skipif(backend() != "compiled", reason="the compiled kernel is not built")
def test_both_backends_hold_and_release_the_shipped_rules_in_lockstep():
    """The nine rules of examples/minefield_rules.toml under the knowledge preset, over 150 minefield trials."""
    from pathlib import Path

    from helpers.lockstep import assert_same_networks, play

    from falcon_core import load_rules
    from physics_minefield import MinefieldEnv
    from physics_minefield.lab.agents import action_names, feature_names

    env = MinefieldEnv()
    path = Path(__file__).resolve().parents[2] / "examples" / "minefield_rules.toml"
    rules = load_rules(path, feature_names(env), action_names(env))
    runs = []
    for name in BACKENDS:
        a = TDFalcon(13, n_actions=5, seed=3, backend=name, preset="knowledge")
        a.insert_rules(rules)
        runs.append((a, play(a, MinefieldEnv(), 150, seed=5)))
    (compiled, played_c), (reference, played_n) = runs
    assert played_c == played_n
    assert_same_networks(compiled, reference)
    assert compiled.art.held.tolist() == reference.art.held.tolist()
    assert 0 < compiled.art.held.sum() < len(rules) + compiled.n_nodes
