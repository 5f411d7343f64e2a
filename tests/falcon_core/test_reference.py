"""TD-FALCON's equations (docs/explanation/method.md, section 2) on a hand-built network, values computed by hand.

The same numbers must come out of both backends: the NumPy reference reads as the equations and
the compiled kernel must agree with it (the lockstep tests check the two on long runs).
"""

import numpy as np
import pytest

from falcon_core import TDFalcon
from falcon_core.backends import backend

BACKENDS = ["numpy"] + (["compiled"] if backend() == "compiled" else [])
PARAMS = dict(
    alpha=(0.1, 0.1, 0.1),
    gamma=(1.0, 1.0, 1.0),
    rho=(0.0, 0.5, 0.75),
    containment=None,
    q_window=None,
    learning_rate=0.5,
    discount=0.9,
    complement_state="all",
)
S, S_NEXT = [0.3], [0.6]  # coded: (0.3, 0.7) and (0.6, 0.4)


def agent(backend_name: str, **overrides) -> TDFalcon:
    """Node 0: state box [0.2, 0.4], action 0, Q 0.8; node 1: box [0.5, 0.7], action 1, Q 0.3."""
    a = TDFalcon(1, n_actions=2, seed=0, backend=backend_name, **{**PARAMS, **overrides})
    w1 = np.array([[0.2, 0.6], [0.5, 0.3], [1.0, 1.0]])
    w2 = np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 1.0]])
    w3 = np.array([[0.8, 0.2], [0.3, 0.7], [1.0, 1.0]])
    a.art.set_weights([w1, w2, w3])
    return a


@pytest.mark.parametrize("backend_name", BACKENDS)
def test_direct_code_access_takes_the_highest_choice_over_three_channels(backend_name):
    # T_0 = 0.8/0.9 + 1/1.1 + 0.8/1.1 = 2.525; T_1 = 0.6/0.9 + 1/1.1 + 0.3/1.1 = 1.848; uncommitted 4/2.1 = 1.905
    a = agent(backend_name)
    assert a.act(S, explore=False) == 0
    assert a.last_decision.node == 0 and a.last_decision.q == pytest.approx(0.8)
    assert a.wins.tolist() == [1, 0]  # the winner's decision is counted


@pytest.mark.parametrize("backend_name", BACKENDS)
def test_q_lookup_reads_the_node_that_resonates_with_state_and_action(backend_name):
    # Q(S, 1): T_0 = 0.889 + 0, T_1 = 0.667 + 1/1.1 = 1.576, uncommitted 0.476 + 0.476: node 1, Q 0.3
    a = agent(backend_name)
    assert a.q_value(S, 1) == pytest.approx(0.3)
    assert a.q_value(S, 0) == pytest.approx(0.8)


@pytest.mark.parametrize("backend_name", BACKENDS)
@pytest.mark.parametrize("bound, expected", [("upper", 0.792), ("both", 0.768)])
def test_the_td_step_and_its_bound(backend_name, bound, expected):
    """TD = r + 0.9 max Q(S') - Q = 0 + 0.9 * 0.8 - 0.8 = -0.08 (max Q(S') by a DA search: node 0).

    "upper": Q + 0.5 TD (1 - Q) = 0.792; "both" (TD < 0): Q + 0.5 TD Q = 0.768. The target is learned
    into node 0 (choice 2.700, reward match 0.992 >= 0.75), whose reward box becomes its min with it.
    """
    a = agent(backend_name, bound=bound)
    assert a.learn(S, 0, 0.0, S_NEXT, False) == pytest.approx(expected)
    assert a.n_nodes == 2
    np.testing.assert_allclose(a.art.weights(2)[0], [expected, 0.2])
    np.testing.assert_allclose(a.art.weights(0)[0], [0.2, 0.6])  # (0.3, 0.7) already inside the box


@pytest.mark.parametrize("backend_name", BACKENDS)
def test_a_terminal_step_sets_q_to_the_reward_and_commits_where_nothing_resonates(backend_name):
    """Q := r = 1 for (S, 1): node 0 fails the action vigilance (0 < 0.5), node 1 the reward vigilance
    (|(1, 0) ^ (0.3, 0.7)| = 0.3 < 0.75), so the uncommitted node takes (S, onehot(1), (1, 0))."""
    a = agent(backend_name)
    assert a.learn(S, 1, 1.0, S_NEXT, True) == 1.0
    assert a.n_nodes == 3
    np.testing.assert_allclose([a.art.weights(k)[2] for k in range(3)], [[0.3, 0.7], [0.0, 1.0], [1.0, 0.0]])
    assert a.q_value(S, 1) == 1.0


@pytest.mark.parametrize("backend_name", BACKENDS)
def test_a_time_out_is_a_terminal_failure_or_a_bootstrapped_step(backend_name):
    """timeout="terminal" (the paper's): a truncated step sets Q := r = 0; "bootstrap": the TD step, 0.792."""
    assert agent(backend_name).learn(S, 0, 0.0, S_NEXT, False, truncated=True) == 0.0
    assert agent(backend_name, timeout="bootstrap").learn(S, 0, 0.0, S_NEXT, False, truncated=True) == (
        pytest.approx(0.792)
    )
