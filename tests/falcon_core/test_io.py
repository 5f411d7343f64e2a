"""Agent files (io.py): whatever is wrong with a saved agent, truncated, flipped, or an array of another kind,
shape or range, loading it is an AgentFileError naming the file, or an agent that acts and learns. The test of
integer weights failed before its fix; the fuzz test is derandomized, so CI sees the same cases every run."""

import json

import numpy as np
import pytest
from helpers.agents import STATE, discrete
from helpers.archives import rewrite
from helpers.fuzz import ANY, FUZZ
from hypothesis import given
from hypothesis import strategies as st

from falcon_core import AgentFileError, BPQLearner, TDFalcon, load_agent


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
