"""Defects found by using falcon_core from outside: each test failed before its fix."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import falcon_core
from falcon_core import BPQLearner, Channel, FusionART, ParameterError, TDFalcon, load_agent
from falcon_core.presets import PRESETS

GRID = [0.0, 0.25, 0.5, 0.75, 1.0]


def fresh_activation(art: FusionART, k: int, coded: np.ndarray) -> dict:
    """Every node's overlap, match and containment recomputed from the weights (the equations)."""
    w = art.weights(k)
    overlap = np.minimum(w, coded).sum(axis=1)
    norm = coded.sum()
    match = overlap / norm if norm > 0 else np.ones_like(overlap)
    match[-1] = 1.0
    norms = w.sum(axis=1)
    fit = np.where(norms > 0, overlap / np.where(norms > 0, norms, 1.0), 1.0)
    term = (overlap / (art.channels[k].alpha + norms)) * art.channels[k].gamma
    return {"overlap": overlap, "match": match, "fit": fit, "term": term}


inputs = st.lists(st.sampled_from(GRID), min_size=3, max_size=3) | st.lists(
    st.floats(0.0, 1.0, allow_nan=False), min_size=3, max_size=3
)


@pytest.mark.slow
@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(inputs, st.sampled_from([[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]])), min_size=1, max_size=25))
def test_cached_activations_equal_a_fresh_recomputation_after_any_sequence(presentations):
    """Zero vectors, exact duplicates and grid values included: the cache never depends on its history."""
    art = FusionART([Channel(3, alpha=0.1, rho=0.6), Channel(2, alpha=0.1, rho=0.0)])
    probes = [art.code(0, [0.0, 0.0, 0.0]), art.code(0, [0.5, 0.5, 0.5])]
    for probe in probes:
        art.activation(0, probe)  # cached before the learning that follows
    for state, other in presentations:
        art.resonate([state, other])
        for coded in probes + [art.code(0, state)]:
            cached = art.activation(0, coded)
            expected = fresh_activation(art, 0, coded)
            for name in ("overlap", "match", "fit"):
                np.testing.assert_array_equal(getattr(cached, name), expected[name], err_msg=name)
            np.testing.assert_allclose(cached.term, expected["term"], rtol=1e-15)


def test_an_all_zero_input_resonates_with_its_node_after_learning():
    art = FusionART([Channel(3, alpha=0.1, rho=0.5), Channel(2, alpha=0.1, rho=0.0)])
    art.resonate([[0, 0, 0], [1, 0]])
    art.resonate([[0.2, 0.5, 0.9], [0, 1]])
    np.testing.assert_array_equal(art.match(0, art.code(0, [0, 0, 0])), [1.0, 1.0, 1.0])
    art.resonate([[0, 0, 0], [1, 0]])
    assert art.n_nodes == 2


def test_a_perfect_match_reads_exactly_one_after_learning():
    art = FusionART([Channel(1, alpha=0.1, rho=1.0)])
    art.resonate([[0.09]])
    art.resonate([[0.09]])
    assert art.n_nodes == 1
    assert art.match(0, art.code(0, [0.09]))[0] == 1.0


def test_an_empty_box_contains_every_input_in_fill_and_in_patch():
    art = FusionART([Channel(2, alpha=0.1, rho=0.0)])
    probe = art.code(0, [0.4, 0.6])
    art.activation(0, probe)
    art.resonate([[0.0, 0.0]])  # a node with |w| = 0, patched into the cached probe
    patched = art.activation(0, probe).fit[0]
    art.set_weights([np.array(art.weights(0))])  # clears the cache: the next look-up fills
    assert patched == art.activation(0, probe).fit[0] == 1.0


def test_star_import_works():
    namespace: dict = {}
    exec("from falcon_core import *", namespace)
    assert all(name in namespace for name in falcon_core.__all__)


def test_load_agent_reads_either_class(tmp_path):
    TDFalcon(3, n_actions=2, seed=0).save(tmp_path / "a.npz")
    BPQLearner(3, 2, seed=0).save(tmp_path / "b.npz")
    assert isinstance(load_agent(tmp_path / "a.npz"), TDFalcon)
    assert isinstance(load_agent(tmp_path / "b.npz"), BPQLearner)


@pytest.mark.parametrize("backend", ["compiled", "numpy"])
def test_bp_refuses_a_negative_action_and_a_nan_reward(backend):
    agent = BPQLearner(3, 5, seed=0, backend=backend)
    with pytest.raises(ParameterError, match="action=-1"):
        agent.q_value(np.zeros(3), -1)
    with pytest.raises(ParameterError, match="reward"):
        agent.learn(np.zeros(3), 1, float("nan"), np.zeros(3), False)


@pytest.mark.parametrize(
    ("make", "name"),
    [
        (lambda: BPQLearner(3, 2, bounded="yes"), "bounded"),
        (lambda: TDFalcon(3, n_actions=2, learn_reward_choice=1), "learn_reward_choice"),
        (lambda: TDFalcon(3, n_actions=2, lookup_vigilance=0.0), "lookup_vigilance"),
    ],
    ids=["bp-bounded-yes", "bounded-1", "lookup-vigilance-0.0"],
)
def test_switches_take_only_booleans(make, name):
    with pytest.raises(ParameterError, match=name):
        make()


@pytest.mark.parametrize("backend", ["compiled", "numpy"])
def test_the_state_cache_does_not_let_another_shape_through(backend):
    agent = TDFalcon(4, n_actions=2, seed=0, backend=backend)
    state = np.array([0.1, 0.2, 0.3, 0.4])
    agent.act(state)
    with pytest.raises(ParameterError, match="shape"):
        agent.act(state.reshape(2, 2))


@pytest.mark.parametrize("backend", ["compiled", "numpy"])
def test_learn_ignores_the_next_mask_at_a_terminal_step(backend):
    """A natural loop passes info["action_mask"] on every step; at the end it marks no action."""
    agent = TDFalcon(3, n_actions=2, seed=0, backend=backend)
    q = agent.learn(np.zeros(3), 1, 1.0, np.zeros(3), True, np.zeros(2, dtype=bool))
    assert q == 1.0


@pytest.mark.parametrize("preset", sorted(PRESETS))
def test_every_preset_runs_on_a_three_value_state(preset):
    """Presets know no task: nothing in them assumes the minefield's 13 values."""
    kwargs = {"action_dim": 1} if preset in ("continuous", "steering") else {"n_actions": 2}
    agent = TDFalcon(3, seed=0, preset=preset, **kwargs)
    state = np.array([0.2, 0.5, 0.9])
    action = agent.act(state)
    agent.learn(state, action, 1.0, state, True)
    assert agent.n_nodes == 1
    assert TDFalcon(3, n_actions=2).preset == "robust"


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"selection": "enumerate", "verify_margin": 0.25}, "verify_margin"),
        ({"selection": "enumerate", "containment": 0.9}, "containment"),
        ({"preset": "paper", "verify_tracking": False}, "unknown parameter 'verify_tracking'"),
        ({"td_rule": "sarsa"}, "unknown parameter 'td_rule'"),
        ({"perfect_mismatch": True}, "unknown parameter 'perfect_mismatch'"),
        ({"selection": "direct", "enumeration": "literal"}, "enumeration"),
        ({"lookup_containment": True, "containment": None}, "lookup_containment"),
    ],
    ids=[
        "verify-under-ae",
        "containment-under-ae",
        "retired-switch",
        "retired-sarsa",
        "retired-perfect-mismatch",
        "literal-under-da",
        "lookup-without-containment",
    ],
)
def test_a_switch_without_effect_in_its_mode_is_refused(kwargs, name):
    with pytest.raises(ParameterError, match=name):
        TDFalcon(13, n_actions=5, **kwargs)
