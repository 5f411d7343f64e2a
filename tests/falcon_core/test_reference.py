"""TD-FALCON's equations (docs/explanation/method.md, section 2) on a hand-built network, values computed by hand,
and each switch of direct code access on its per-step path (containment gating, verification, the Q window, the
learning choice, look-ups) changing what it should.

The same numbers must come out of both backends: the NumPy reference reads as the equations and
the compiled kernel must agree with it (the lockstep tests check the two on long runs). The complement coding,
exploration lattice, noisy preset and retired switches are tested in test_coding.py, test_equations.py,
test_presets.py and test_parameters.py.
"""

import numpy as np
import pytest
from helpers.agents import BACKENDS, network

from falcon_core import TDFalcon
from falcon_core.reference import Reference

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


# The switches of direct code access, on hand-built networks

STATE = np.array([0.6, 0.4])  # coded with both entries complemented: (0.6, 0.4, 0.4, 0.6)


def test_containment_gating_excludes_a_node_whose_box_does_not_contain_the_input():
    # node 0: a box that misses the input on entry 0 (lower corner 0.7 > 0.6), high Q, action 1
    # node 1: a box containing the input, lower Q, action 2
    nodes = [([0.7, 0.0, 0.0, 0.0], 1, 0.9), ([0.5, 0.3, 0.3, 0.5], 2, 0.6)]
    for containment, expected in ((None, 0), (0.95, 1)):
        agent = TDFalcon(
            2, n_actions=3, preset="paper", complement_state="all", rho=(0.0, 0.2, 0.5), containment=containment
        )
        network(agent, nodes)
        agent.act(STATE, explore=False)
        assert agent.last_decision.node == expected


def test_verification_resets_a_winner_whose_lookup_is_below_its_readout_minus_d():
    # node 0: general, Q 0.9, action 0. node 1: specific to this state, action 0, Q 0.2: the look-up
    # Q(s, 0) finds node 1 (no reward in the look-up choice). node 2: contained, action 1, Q 0.6.
    nodes = [([0.1, 0.1, 0.1, 0.1], 0, 0.9), ([0.6, 0.4, 0.4, 0.6], 0, 0.2), ([0.5, 0.3, 0.3, 0.5], 1, 0.6)]
    plain = TDFalcon(2, n_actions=3, preset="paper", complement_state="all", rho=(0.0, 0.2, 0.5))
    network(plain, nodes)
    assert plain.act(STATE, explore=False) == 0 and plain.last_decision.node == 0
    for margin, node in ((0.25, 2), (0.8, 0)):
        agent = TDFalcon(
            2, n_actions=3, preset="paper", complement_state="all", rho=(0.0, 0.2, 0.5), verify_margin=margin
        )
        network(agent, nodes)
        agent.act(STATE, explore=False)
        assert agent.last_decision.node == node  # 0.2 < 0.9 - 0.25 resets node 0; 0.2 >= 0.9 - 0.8 keeps it


def test_q_window_makes_a_new_node_for_a_clearly_worse_target():
    state = np.array([0.6, 0.4])
    for window, grows in ((None, False), ((-0.10, 0.20), True)):
        agent = TDFalcon(
            2,
            n_actions=2,
            preset="paper",
            complement_state="all",
            rho=(0.25, 0.2, 0.5),
            q_window=window,
            terminal="absorbing",
        )
        agent.learn(state, 0, 1.0, state, True)  # from Q 0.5 to 0.625: one node
        assert agent.n_nodes == 1
        agent.learn(state, 0, 0.0, state, True)  # target 0.625 - 0.5 * 0.625 * 0.375 = 0.51: 0.115 lower
        assert (agent.n_nodes == 2) is grows


def test_reference_learning_choice_leaves_the_reward_out():
    """With the reward channel out of the learning choice, the learning winner ignores Q distance."""
    state = np.array([0.6, 0.4])
    agent = TDFalcon(2, n_actions=2, preset="paper", complement_state="all", learn_reward_choice=False)
    network(agent, [([0.6, 0.4, 0.4, 0.6], 0, 0.3), ([0.6, 0.4, 0.4, 0.6], 0, 0.7)])
    Reference(agent.art, agent.params, agent.inputs, True, agent.rng, agent.exploration)._learn(
        agent.art.code(0, state), np.eye(2)[0], 0.72
    )  # both resonate; the first by index learns
    np.testing.assert_allclose(agent.art.weights(2)[:2, 0], [0.3, 0.7])  # min(0.3, 0.72) leaves node 0 at 0.3
    np.testing.assert_allclose(agent.art.weights(2)[0, 1], 0.28)


def test_a_verification_reset_raises_the_state_vigilance():
    """A rejected node with state match 0.95 raises the vigilance past node 2 (match 0.8): node 1 wins."""
    nodes = [([0.6, 0.4, 0.4, 0.5], 0, 0.9), ([0.6, 0.4, 0.4, 0.6], 0, 0.2), ([0.5, 0.3, 0.3, 0.5], 1, 0.6)]
    agent = TDFalcon(2, n_actions=3, preset="paper", complement_state="all", verify_margin=0.25)
    network(agent, nodes)
    agent.act(STATE, explore=False)
    assert agent.last_decision.node == 1


def test_lookups_with_and_without_vigilance():
    """A look-up winner whose state match (0.5) fails rho 0.9 gives the initial Q only when vigilance is on."""
    nodes = [([0.3, 0.2, 0.2, 0.3], 0, 0.8)]
    values = {}
    for vigilance in (True, False):
        agent = TDFalcon(
            2, n_actions=3, preset="paper", complement_state="all", rho=(0.9, 0.2, 0.5), lookup_vigilance=vigilance
        )
        network(agent, nodes)
        values[vigilance] = agent.q_value(STATE, 0)
    assert values == {True: 0.5, False: 0.8}


@pytest.mark.parametrize("backend", ["compiled", "numpy"])
def test_continuous_verification_rejects_a_steering_whose_looked_up_q_is_too_low(backend):
    """Node 0 (general, Q 1) proposes 0.2; the look-up of 0.2 lands on node 1 (specific, Q 0): node 0 is reset."""
    w1 = np.array([[0.2, 0.2], [0.4, 0.4], [1.0, 1.0]])  # node 0 holds the states 0.2-0.8, node 1 those 0.4-0.6
    w2 = np.array([[0.2, 0.8], [0.2, 0.8], [1.0, 1.0]])  # both steer 0.2
    w3 = np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 1.0]])
    winners = {}
    for margin in (None, 0.25, 1.0):
        agent = TDFalcon(
            1, action_dim=1, seed=0, preset="continuous", rho=(0.3, 0.95, 0.75), verify_margin=margin, backend=backend
        )
        agent.art.set_weights([w1, w2, w3])
        agent.act(np.array([0.5]), explore=False)
        winners[margin] = agent.last_decision.node
    assert winners[None] == 0 and winners[0.25] != 0 and winners[1.0] == 0


@pytest.mark.parametrize("backend_name", BACKENDS)
def test_a_continuous_lookup_through_containing_boxes_skips_a_box_that_misses_the_state(backend_name):
    """Q(0.5, 0.5): node 0's state box [0.55, 0.7] misses 0.5 (containment 0.94) but wins the choice
    (0.842 against 0.8); node 1's box [0.2, 0.8] holds it. Both propose the action box [0.4, 0.6]."""
    expected = {False: 0.9, True: 0.3}
    for lookup_containment, q in expected.items():
        agent = TDFalcon(
            1,
            action_dim=1,
            backend=backend_name,
            rho=(0.2, 0.5, 0.75),
            complement_state="all",
            lookup_containment=lookup_containment,
        )
        w1 = np.array([[0.55, 0.3], [0.2, 0.2], [1.0, 1.0]])
        w2 = np.array([[0.4, 0.4], [0.4, 0.4], [1.0, 1.0]])
        w3 = np.array([[0.9, 0.1], [0.3, 0.7], [1.0, 1.0]])
        agent.art.set_weights([w1, w2, w3])
        assert agent.q_value([0.5], [0.5]) == pytest.approx(q)
