"""Random arguments for TDFalcon, BPQLearner, act and learn, and random damage to saved agents: every case either
works or is refused with the package's documented error (ParameterError; AgentFileError for a file). Derandomized,
so CI sees the same cases every run."""

import json

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from falcon_core import AgentFileError, BPQLearner, FalconParameters, ParameterError, TDFalcon, load_agent

FUZZ = settings(derandomize=True, max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])

#: values of every kind a caller may pass by mistake
ANY = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-3, 40),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=6),
    st.lists(st.one_of(st.integers(-2, 30), st.floats(-1, 2)), max_size=4),
    st.sampled_from(["all", "none", "direct", "upper", "both", "q", "terminal", "bootstrap", "absorbing"]),
)
PARAMETERS = [f.name for f in FalconParameters.__dataclass_fields__.values()]
VECTORS = st.one_of(
    ANY,
    st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=13, max_size=13).map(np.array),
    st.lists(st.floats(0, 1), min_size=13, max_size=13),
    st.lists(st.floats(0, 1), min_size=13, max_size=13).map(lambda v: np.array(v, dtype=np.float32)),
    st.lists(st.integers(-1, 2), min_size=5, max_size=5).map(lambda v: np.array(v, dtype=np.int8)),
    st.lists(st.booleans(), min_size=5, max_size=5),
)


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


SIZES = {"da": {"n_actions": 5}, "ae": {"n_actions": 5}, "continuous": {"action_dim": 2}}


@pytest.fixture(scope="module")
def archives(tmp_path_factory):
    """A saved DA agent with inserted rules and held marks, an AE agent and a BP learner, after some learning."""
    folder = tmp_path_factory.mktemp("archives")
    rng = np.random.default_rng(0)
    agents = {
        "da": TDFalcon(13, n_actions=5, seed=0, rule_hold=0.5),
        "ae": TDFalcon(13, n_actions=5, selection="enumerate", seed=0),
        "bp": BPQLearner(13, 5, seed=0),
    }
    for agent in agents.values():
        for _ in range(60):
            state = rng.random(13)
            action = agent.act(state)
            agent.learn(state, action, float(rng.random()), rng.random(13), bool(rng.random() < 0.2))
    from falcon_core import Rule

    agents["da"].insert_rules([Rule(((0.0, 0.5),) + ((0.0, 1.0),) * 12, 2, 0.9)])
    paths = {}
    for name, agent in agents.items():
        agent.save(folder / f"{name}.npz")
        paths[name] = folder / f"{name}.npz"
    return paths


def damaged(source, target, how, draw):
    """Write ``source`` damaged one way into ``target``."""
    data = source.read_bytes()
    if how == "truncate":
        target.write_bytes(data[: draw(st.integers(0, len(data) - 1))])
        return
    if how == "flip":
        raw = bytearray(data)
        for index in draw(st.lists(st.integers(0, len(raw) - 1), min_size=1, max_size=8)):
            raw[index] ^= draw(st.integers(1, 255))
        target.write_bytes(bytes(raw))
        return
    with np.load(source, allow_pickle=False) as archive:
        content = {name: archive[name] for name in archive.files}
    header = json.loads(str(content["header"]))
    if how == "header":
        key = draw(st.sampled_from(sorted(header)))
        if draw(st.booleans()):
            header.pop(key)
        else:
            header[key] = draw(st.one_of(ANY, st.dictionaries(st.text(max_size=4), ANY, max_size=3)))
    else:  # an array replaced by one of another kind, shape or range
        name = draw(st.sampled_from(sorted(k for k in content if k != "header")))
        shape = tuple(draw(st.lists(st.integers(0, 30), max_size=3)))
        dtype = draw(st.sampled_from([np.float64, np.float32, np.int64, np.uint8, np.bool_, "U2"]))
        fill = draw(st.sampled_from([0, 1, 7, -1, float("nan"), 0.5]))
        try:
            with np.errstate(invalid="ignore"):  # NaN into an integer array is damage too
                content[name] = np.full(shape, fill).astype(dtype)
        except (ValueError, OverflowError):
            content[name] = np.zeros(shape, dtype=dtype)
    content["header"] = np.array(json.dumps(header))
    with open(target, "wb") as handle:
        np.savez(handle, **content)


@FUZZ
@given(st.sampled_from(["da", "ae", "bp"]), st.sampled_from(["truncate", "flip", "header", "array"]), st.data())
def test_a_randomly_damaged_archive_loads_and_works_or_is_an_agent_file_error(archives, kind, how, data):
    target = archives[kind].with_name(f"damaged-{kind}-{how}.npz")
    damaged(archives[kind], target, how, data.draw)
    try:
        agent = load_agent(target)
    except AgentFileError as error:
        assert str(target) in str(error)
        return
    state = np.full(13, 0.5)
    action = agent.act(state)  # what loads must act and learn
    agent.learn(state, action, 0.0, state, True)
