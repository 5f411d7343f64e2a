"""The named parameter sets (presets.py): each knows no task and complement-codes the whole state, and the noisy
preset's slow state learning and two-sided bound do what they are for."""

import numpy as np
import pytest
from helpers.agents import network

from falcon_core import TDFalcon
from falcon_core.presets import PRESETS

STATE = np.array([0.6, 0.4])  # coded with both entries complemented: (0.6, 0.4, 0.4, 0.6)


@pytest.mark.parametrize("preset", sorted(PRESETS))
def test_every_preset_runs_on_a_three_value_state(preset):
    """Presets know no task: nothing in them assumes the minefield's 13 values."""
    kwargs = {"action_dim": 1} if preset in ("continuous", "steering", "vehicle") else {"n_actions": 2}
    agent = TDFalcon(3, seed=0, preset=preset, **kwargs)
    state = np.array([0.2, 0.5, 0.9])
    action = agent.act(state)
    agent.learn(state, action, 1.0, state, True)
    assert agent.n_nodes == 1
    assert TDFalcon(3, n_actions=2).preset == "robust"


@pytest.mark.parametrize("selection", ["direct", "enumerate"])
def test_a_hand_built_agent_complement_codes_its_whole_state_under_every_preset(selection):
    """The lab passes the minefield's sonar indices; a user's own agent must not lose complement coding."""
    for preset in ("robust", "paper", "reference", "noisy"):
        if selection == "enumerate" and preset != "reference":
            continue
        agent = TDFalcon(13, n_actions=5, selection=selection, preset=preset)
        assert agent.art.channels[0].field_dim == 26, preset


@pytest.mark.parametrize("backend", ["numpy", "compiled"])
def test_the_noisy_preset_moves_a_state_box_a_fifth_of_the_way_toward_a_new_sample(backend):
    """Slow state learning (beta 0.2): one misread sample cannot stretch a node's box all the way to it."""
    lows = {}
    for preset in ("robust", "noisy"):
        agent = TDFalcon(2, n_actions=2, preset=preset, seed=0, backend=backend)
        agent.learn([0.5, 0.5], 0, 1.0, [0.5, 0.5], True)  # commits node 0 at the point (0.5, 0.5), Q 1
        agent.learn([0.0, 0.5], 0, 1.0, [0.0, 0.5], True)  # the same outcome from a state outside its box
        assert agent.n_nodes == 1
        lows[preset] = agent.art.weights(0)[0].copy()
    np.testing.assert_allclose(lows["robust"], [0.0, 0.5, 0.5, 0.5])  # fast learning: the box reaches 0
    np.testing.assert_allclose(lows["noisy"], [0.4, 0.5, 0.5, 0.5])  # a fifth of the way: 0.5 -> 0.4
    assert agent.params.containment == 0.96


@pytest.mark.parametrize("backend", ["numpy", "compiled"])
def test_under_the_noisy_preset_a_node_whose_q_reached_one_can_still_lose_it(backend):
    """The two-sided bound: a failure lowers a Q of 1, which the paper's bound (robust) leaves at 1."""
    q = {}
    for preset in ("robust", "noisy"):
        agent = TDFalcon(2, n_actions=2, preset=preset, seed=0, backend=backend, q_window=None)
        network(agent, [([0.5, 0.3, 0.3, 0.5], 1, 1.0)])  # a box holding STATE, action 1, Q 1
        agent.learn(STATE, 1, 0.0, STATE, False)  # no reward, and the next state is worth Q 1: TD -0.1
        assert agent.n_nodes == 1
        q[preset] = agent.q_value(STATE, 1)
    assert q["robust"] == 1.0
    assert q["noisy"] == pytest.approx(0.95)  # Q + a TD Q = 1 + 0.5 (0 + 0.9 x 1 - 1) x 1
