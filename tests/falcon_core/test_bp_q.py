"""The backprop Q-learning baseline (bp_q.py): it learns, saves and loads, refuses bad parameters, inputs and
damaged archives in one line naming them."""

import numpy as np
import pytest
from helpers.archives import rewrite

from falcon_core import AgentFileError, BPQLearner, ParameterError, load_agent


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


@pytest.mark.parametrize("backend", ["compiled", "numpy"])
def test_bp_refuses_a_negative_action_and_a_nan_reward(backend):
    agent = BPQLearner(3, 5, seed=0, backend=backend)
    with pytest.raises(ParameterError, match="action=-1"):
        agent.q_value(np.zeros(3), -1)
    with pytest.raises(ParameterError, match="reward"):
        agent.learn(np.zeros(3), 1, float("nan"), np.zeros(3), False)


def test_a_hidden_layer_larger_than_the_memory_is_refused_naming_hidden_not_state_dim():
    with pytest.raises(ParameterError, match="^hidden=1000000000 is not allowed: its arrays would take .* GiB"):
        BPQLearner(13, 5, hidden=10**9)


@pytest.mark.parametrize(
    "arrays", [lambda a: a.__setitem__("w1", np.full_like(a["w1"], np.nan)), lambda a: a.__setitem__("w1", a["w1"][:3])]
)
def test_a_damaged_bp_archive_is_an_agent_file_error(tmp_path, arrays):
    BPQLearner(13, 5, seed=0).save(tmp_path / "bp.npz")
    path = rewrite(tmp_path / "bp.npz", tmp_path / "damaged.npz", arrays=arrays)
    with pytest.raises(AgentFileError, match="'w1'"):
        load_agent(path)
