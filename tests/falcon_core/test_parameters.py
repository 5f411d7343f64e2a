"""The agents' parameters (parameters.py and the constructors' checks): a value of the wrong type, a network larger
than the memory, a switch without effect in its mode or retired are refused in one line naming the parameter, and
random parameters either make a working agent or are refused. The tests of refusals failed before their fixes."""

import numpy as np
import pytest
from helpers.fuzz import ANY, FUZZ
from hypothesis import given
from hypothesis import strategies as st

from falcon_core import BPQLearner, Channel, FalconParameters, ParameterError, TDFalcon

PARAMETERS = [f.name for f in FalconParameters.__dataclass_fields__.values()]


@pytest.mark.parametrize(
    "make",
    [
        pytest.param(lambda: TDFalcon(13, n_actions=5, learning_rate=True), id="learning_rate=True"),
        pytest.param(lambda: TDFalcon(13, n_actions=5, discount="0.9"), id="discount-string"),
        pytest.param(lambda: TDFalcon(13, n_actions=5, complement_state=[1.9]), id="complement_state-1.9"),
        pytest.param(lambda: TDFalcon(13, n_actions=5, complement_state=[True]), id="complement_state-True"),
        pytest.param(lambda: BPQLearner(13, 5, learning_rate=True), id="bp-learning_rate=True"),
    ],
)
def test_a_parameter_of_the_wrong_type_is_refused_not_coerced(make):
    with pytest.raises(ParameterError, match="is not allowed"):
        make()


@pytest.mark.parametrize(
    "make, name",
    [
        (lambda: TDFalcon(10**9, n_actions=5), "state_dim=1000000000"),
        (lambda: TDFalcon(13, n_actions=10**9), "n_actions=1000000000"),
        (lambda: TDFalcon(13, action_dim=10**9), "action_dim=1000000000"),
        (lambda: Channel(10**9), "dim=1000000000"),
        (lambda: BPQLearner(10**9, 5), "state_dim=1000000000"),
    ],
)
def test_a_network_larger_than_the_memory_is_refused_before_it_is_allocated(make, name):
    with pytest.raises(ParameterError, match=f"{name} is not allowed: its arrays would take .* GiB"):
        make()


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


def test_the_exploration_lattice_is_refused_where_it_means_nothing():
    with pytest.raises(ParameterError, match="explore_lattice=5 has no effect with discrete actions"):
        TDFalcon(2, n_actions=3, explore_lattice=5)
    for bad in (1, 2.5, True):
        with pytest.raises(ParameterError, match="explore_lattice"):
            TDFalcon(2, action_dim=1, explore_lattice=bad)


@pytest.mark.parametrize(("name", "kept", "other"), [("td_rule", "q", "sarsa"), ("perfect_mismatch", False, True)])
def test_an_agent_saved_with_a_switch_retired_in_0_4_loads_only_with_the_value_it_now_has(tmp_path, name, kept, other):
    """Version 0.3 saved ``td_rule`` and ``perfect_mismatch`` with every agent: its files load, unless they used the
    value that is gone, which is refused in one line naming the version to install."""
    from falcon_core.io import AgentFileError, load_archive, save_archive

    agent = TDFalcon(3, n_actions=2, seed=4)
    state = np.array([0.2, 0.5, 0.9])
    agent.learn(state, agent.act(state), 1.0, state, True)
    agent.save(tmp_path / "now.npz")
    header, arrays = load_archive(tmp_path / "now.npz")
    for value, file in ((kept, "kept.npz"), (other, "other.npz")):
        old = {**header, "parameters": {**header["parameters"], name: value}}
        save_archive(tmp_path / file, {k: v for k, v in old.items() if not k.startswith("format")}, arrays)
    loaded = TDFalcon.load(tmp_path / "kept.npz")
    assert loaded.n_nodes == 1 and loaded.act(state, explore=False) == agent.act(state, explore=False)
    with pytest.raises(AgentFileError, match=rf"{name}={other!r}: .*version 0.4 removed.*install version 0.3"):
        TDFalcon.load(tmp_path / "other.npz")


@FUZZ
@given(st.dictionaries(st.sampled_from(PARAMETERS), ANY, max_size=4), st.sampled_from(["direct", "enumerate"]))
def test_random_parameters_are_refused_or_make_a_working_agent(overrides, selection):
    try:
        agent = TDFalcon(13, n_actions=5, selection=selection, seed=0, **overrides)
    except ParameterError:
        return
    state = np.full(13, 0.5)
    action = agent.act(state)
    assert 0.0 <= agent.learn(state, action, 1.0, state, True) <= 1.0
