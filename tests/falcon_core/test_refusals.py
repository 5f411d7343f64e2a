"""Bad input to the agents, refused with a ParameterError or an AgentFileError that names it (each failed before
its fix: accepted, coerced, or a traceback of another type)."""

import json

import numpy as np
import pytest

from falcon_core import AgentFileError, BPQLearner, Channel, ParameterError, TDFalcon, load_agent

STATE = np.full(13, 0.5)


def discrete() -> TDFalcon:
    return TDFalcon(13, n_actions=5, seed=0)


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


def test_a_continuous_agent_refuses_a_mask_that_excludes_an_action_and_takes_an_all_valid_one():
    agent = TDFalcon(13, action_dim=1, seed=0)
    with pytest.raises(ParameterError, match="cannot exclude actions"):
        agent.act(STATE, mask=[1, 0, 0, 0, 0])
    action = agent.act(STATE, mask=np.ones(5, dtype=np.int8))  # the steering world's mask: every move allowed
    with pytest.raises(ParameterError, match="next_mask"):
        agent.learn(STATE, action, 0.0, STATE, False, next_mask=[0, 0, 1, 0, 0])


def rewrite(source, target, header=None, arrays=None):
    """Copy an agent archive with its header or arrays changed (a damaged file as a user may receive one)."""
    with np.load(source, allow_pickle=False) as data:
        content = {name: data[name] for name in data.files}
    meta = json.loads(str(content["header"]))
    if header:
        header(meta)
    if arrays:
        arrays(content)
    content["header"] = np.array(json.dumps(meta))
    np.savez(target, **content)
    return target


DAMAGES = {
    "no-parameters": ({"header": lambda h: h.pop("parameters")}, "lacks 'parameters'"),
    "bad-rng": ({"header": lambda h: h.__setitem__("rng_state", {"x": 1})}, "PCG64"),
    "bad-trial": ({"header": lambda h: h.__setitem__("trial", "x")}, "trial"),
    "string-weights": ({"arrays": lambda a: a.__setitem__("w0", np.array(["a"] * 3))}, "'w0'"),
    "held-out-of-range": ({"arrays": lambda a: a.__setitem__("held", np.array([999]))}, "'held'"),
    "negative-held": ({"arrays": lambda a: a.__setitem__("held", np.array([-1]))}, "'held'"),
    "bad-inserted": ({"arrays": lambda a: a.__setitem__("inserted_nodes", np.array([0, 1]))}, "inserted_w0"),
    "nan-weights": ({"arrays": lambda a: a.__setitem__("w0", np.full_like(a["w0"], np.nan))}, "NaN"),
    "weights-of-7": ({"arrays": lambda a: a.__setitem__("w2", np.full_like(a["w2"], 7.0))}, "outside"),
    "zero-rows": ({"arrays": lambda a: [a.__setitem__(f"w{k}", a[f"w{k}"][:0]) for k in range(3)]}, "rows"),
}


@pytest.mark.parametrize("damage", DAMAGES)
@pytest.mark.parametrize("loader", [load_agent, TDFalcon.load], ids=["load_agent", "TDFalcon.load"])
def test_a_damaged_agent_archive_is_an_agent_file_error_naming_the_file(tmp_path, damage, loader):
    agent = discrete()
    for _ in range(20):
        action = agent.act(STATE)
        agent.learn(STATE, action, 0.5, STATE, False)
    agent.save(tmp_path / "agent.npz")
    changes, words = DAMAGES[damage]
    path = rewrite(tmp_path / "agent.npz", tmp_path / "damaged.npz", **changes)
    with pytest.raises(AgentFileError, match=words) as error:
        loader(path)
    assert str(path) in str(error.value)


@pytest.mark.parametrize(
    "arrays", [lambda a: a.__setitem__("w1", np.full_like(a["w1"], np.nan)), lambda a: a.__setitem__("w1", a["w1"][:3])]
)
def test_a_damaged_bp_archive_is_an_agent_file_error(tmp_path, arrays):
    BPQLearner(13, 5, seed=0).save(tmp_path / "bp.npz")
    path = rewrite(tmp_path / "bp.npz", tmp_path / "damaged.npz", arrays=arrays)
    with pytest.raises(AgentFileError, match="'w1'"):
        load_agent(path)


@pytest.mark.parametrize("seed", [-1, "a", 1.5, True], ids=["negative", "string", "float", "bool"])
@pytest.mark.parametrize("make", [lambda s: TDFalcon(13, n_actions=5, seed=s), lambda s: BPQLearner(13, 5, seed=s)])
def test_a_seed_numpy_cannot_take_is_refused_naming_the_seed(make, seed):
    with pytest.raises(ParameterError, match=r"^seed=.* is not allowed: expected an integer in \[0, inf\]$"):
        make(seed)


def test_a_hidden_layer_larger_than_the_memory_is_refused_naming_hidden_not_state_dim():
    with pytest.raises(ParameterError, match="^hidden=1000000000 is not allowed: its arrays would take .* GiB"):
        BPQLearner(13, 5, hidden=10**9)


@pytest.mark.parametrize(
    "make, weights", [(discrete, ("w0", "w1", "w2")), (lambda: BPQLearner(13, 5, seed=0), ("w1",))]
)
def test_an_archive_whose_weights_were_rewritten_as_integers_is_refused(tmp_path, make, weights):
    agent = make()
    for _ in range(20):
        agent.learn(STATE, agent.act(STATE), 0.5, STATE, False)
    agent.save(tmp_path / "agent.npz")

    def as_integers(arrays):
        for name in weights:
            arrays[name] = arrays[name].astype(np.int64)  # 0 and 1: inside every bound the loader checks

    path = rewrite(tmp_path / "agent.npz", tmp_path / "integers.npz", arrays=as_integers)
    words = f"'{weights[0]}' holds int64 values, expected floating-point ones"
    with pytest.raises(AgentFileError, match=words) as error:
        load_agent(path)
    assert str(path) in str(error.value) and "\n" not in str(error.value)
