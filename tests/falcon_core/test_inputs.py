"""What a caller hands an agent (inputs.py): states, masks, actions, rewards and Gymnasium's flags are taken in the
forms a natural loop passes them, refused in one line naming the argument otherwise, and random calls of act, learn
and q_value either work or are refused. The tests of refusals failed before their fixes (accepted, coerced, or a
traceback of another type)."""

import numpy as np
import pytest
from helpers.agents import BACKENDS, STATE, discrete
from helpers.fuzz import ANY, FUZZ
from hypothesis import given
from hypothesis import strategies as st

from falcon_core import BPQLearner, ParameterError, TDFalcon

VECTORS = st.one_of(
    ANY,
    st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=13, max_size=13).map(np.array),
    st.lists(st.floats(0, 1), min_size=13, max_size=13),
    st.lists(st.floats(0, 1), min_size=13, max_size=13).map(lambda v: np.array(v, dtype=np.float32)),
    st.lists(st.integers(-1, 2), min_size=5, max_size=5).map(lambda v: np.array(v, dtype=np.int8)),
    st.lists(st.booleans(), min_size=5, max_size=5),
)


@pytest.mark.parametrize("agent", [discrete, lambda: BPQLearner(13, 5, seed=0)], ids=["da", "bp"])
@pytest.mark.parametrize(
    "call, name",
    [
        (lambda a: a.act(STATE.astype(complex)), "state"),
        (lambda a: a.act(["0.5"] * 13), "state"),
        (lambda a: a.act(STATE, mask=[0, 2, 1, 0, 0]), "mask"),
        (lambda a: a.act(STATE, mask=np.array([0, 2, 1, 0, 0], dtype=np.int8)), "mask"),
        (lambda a: a.act(STATE, mask=[-1, 0, 0, 0, 0]), "mask"),
        (lambda a: a.learn(STATE, 0, "1", STATE, True), "reward"),
        (lambda a: a.learn(STATE, 0, True, STATE, True), "reward"),
        (lambda a: a.learn(STATE, 0, 0.0, STATE, "no"), "terminated"),
        (lambda a: a.learn(STATE, 0, 0.0, STATE, None), "terminated"),
        (lambda a: a.learn(STATE, 0, 0.0, STATE, False, truncated="yes"), "truncated"),
        (lambda a: a.learn(STATE, 0, 0.0, np.full(13, np.nan), True), "next_state"),
        (lambda a: a.learn(STATE, 0, 0.0, np.full(3, 0.5), True), "next_state"),
    ],
    ids=lambda v: v if isinstance(v, str) else "",
)
def test_act_and_learn_refuse_inputs_they_would_have_coerced(agent, call, name):
    with pytest.raises(ParameterError, match=name):
        call(agent())


def test_numpy_booleans_and_zero_one_flags_are_still_accepted():
    agent = discrete()
    assert 0.0 <= agent.learn(STATE, 0, 0.0, STATE, np.bool_(False), truncated=np.int64(1)) <= 1.0


@pytest.mark.parametrize("backend", ["compiled", "numpy"])
def test_the_state_cache_does_not_let_another_shape_through(backend):
    agent = TDFalcon(4, n_actions=2, seed=0, backend=backend)
    state = np.array([0.1, 0.2, 0.3, 0.4])
    agent.act(state)
    with pytest.raises(ParameterError, match="shape"):
        agent.act(state.reshape(2, 2))


@pytest.mark.parametrize("backend_name", BACKENDS)
@pytest.mark.parametrize("reward", [1.5, -0.1, float("nan"), float("inf"), "high"])
def test_rewards_outside_the_unit_interval_are_refused_and_change_nothing(backend_name, reward):
    agent = TDFalcon(2, n_actions=3, seed=0, backend=backend_name)
    state = np.array([0.2, 0.7])
    with pytest.raises(ParameterError, match=r"reward=.* is not allowed: expected a number in \[0, 1\]"):
        agent.learn(state, 0, reward, state, True)
    assert agent.n_nodes == 0


@pytest.mark.parametrize("backend_name", BACKENDS)
def test_int8_masks_as_gymnasium_samples_them_are_taken(backend_name):
    agent = TDFalcon(2, n_actions=5, seed=0, backend=backend_name)
    mask = np.array([0, 0, 1, 0, 0], dtype=np.int8)
    assert all(agent.act(np.array([0.3, 0.4]), mask) == 2 for _ in range(20))


@pytest.mark.parametrize("backend", ["compiled", "numpy"])
def test_learn_ignores_the_next_mask_at_a_terminal_step(backend):
    """A natural loop passes info["action_mask"] on every step; at the end it marks no action."""
    agent = TDFalcon(3, n_actions=2, seed=0, backend=backend)
    q = agent.learn(np.zeros(3), 1, 1.0, np.zeros(3), True, np.zeros(2, dtype=bool))
    assert q == 1.0


def test_a_continuous_agent_refuses_a_mask_that_excludes_an_action_and_takes_an_all_valid_one():
    agent = TDFalcon(13, action_dim=1, seed=0)
    with pytest.raises(ParameterError, match="cannot exclude actions"):
        agent.act(STATE, mask=[1, 0, 0, 0, 0])
    action = agent.act(STATE, mask=np.ones(5, dtype=np.int8))  # the steering world's mask: every move allowed
    with pytest.raises(ParameterError, match="next_mask"):
        agent.learn(STATE, action, 0.0, STATE, False, next_mask=[0, 0, 1, 0, 0])


SIZES = {"da": {"n_actions": 5}, "ae": {"n_actions": 5}, "continuous": {"action_dim": 2}}


@pytest.mark.slow
@FUZZ
@given(
    st.sampled_from(["da", "ae", "continuous", "bp"]),
    st.lists(st.tuples(st.sampled_from(["act", "learn", "q_value"]), st.lists(VECTORS, min_size=6, max_size=6))),
)
def test_random_calls_of_act_learn_and_q_value_are_refused_or_work(kind, calls):
    if kind == "bp":
        agent = BPQLearner(13, 5, seed=0)
    else:
        agent = TDFalcon(13, seed=0, selection="enumerate" if kind == "ae" else "direct", **SIZES[kind])
    for verb, (state, mask, reward, next_state, terminated, truncated) in calls:
        try:
            if verb == "act":
                agent.act(state, mask)
            elif verb == "learn":
                action = agent.act(np.full(13, 0.5))
                q = agent.learn(state, action, reward, next_state, terminated, mask, truncated=truncated)
                assert 0.0 <= q <= 1.0 or kind == "bp"
            else:
                agent.q_value(state, mask)
        except ParameterError:
            continue
