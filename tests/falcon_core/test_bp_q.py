"""The backprop Q-learning baseline and the epsilon schedule."""

import numpy as np
import pytest

from falcon_core import BPQLearner, EpsilonSchedule, ParameterError, load_agent


def test_bp_learns_which_action_pays_in_each_state():
    """A two-state bandit: action 0 pays in state A, action 2 in state B (terminal, delayed = immediate)."""
    agent = BPQLearner(2, 3, seed=0)
    states = [np.array([1.0, 0.0]), np.array([0.0, 1.0])]
    best = [0, 2]
    rng = np.random.default_rng(0)
    for _ in range(3000):
        i = int(rng.integers(2))
        a = int(rng.integers(3))
        agent.learn(states[i], a, 1.0 if a == best[i] else 0.0, states[i], True)
    assert [agent.act(s, explore=False) for s in states] == best
    assert agent.q_value(states[0], 0) > agent.q_value(states[0], 1) + 0.3


def test_bp_save_and_load_make_the_same_decisions(tmp_path):
    agent = BPQLearner(4, 5, seed=3)
    rng = np.random.default_rng(1)
    for _ in range(200):
        s, s2 = rng.random(4), rng.random(4)
        agent.learn(s, agent.act(s), float(rng.random() < 0.3), s2, bool(rng.random() < 0.2))
    agent.save(tmp_path / "bp.npz")
    twin = load_agent(str(tmp_path / "bp.npz"))
    assert isinstance(twin, BPQLearner)
    states = rng.random((100, 4))
    assert [agent.act(s) for s in states] == [twin.act(s) for s in states]


@pytest.mark.parametrize(
    ("params", "name"),
    [({"hidden": 0}, "hidden"), ({"bp_rate": 0.0}, "bp_rate"), ({"momentum": 1.0}, "momentum"), ({"x": 1}, "x")],
    ids=["hidden", "rate", "momentum", "unknown"],
)
def test_bp_validation(params, name):
    with pytest.raises(ParameterError, match=name):
        BPQLearner(3, 2, **params)


def test_bp_rejects_bad_states_and_actions():
    agent = BPQLearner(3, 2)
    with pytest.raises(ValueError, match="state"):
        agent.act([0.1, 2.0, 0.3])
    with pytest.raises(ValueError, match="action"):
        agent.learn([0.1, 0.2, 0.3], 5, 0.0, [0.1, 0.2, 0.3], True)


def test_epsilon_schedule_is_the_papers():
    schedule = EpsilonSchedule()
    assert schedule.value == 0.5
    for _ in range(100):
        schedule.step()
    assert schedule.value == pytest.approx(0.45)
    for _ in range(890):
        schedule.step()
    assert schedule.value == pytest.approx(0.005)
    schedule.step()
    assert schedule.value == 0.005
    with pytest.raises(ParameterError, match="epsilon_floor"):
        EpsilonSchedule(start=0.1, floor=0.2)
