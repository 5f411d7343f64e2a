"""A TD-FALCON agent's archive (falcon_archive.py): what ``save`` writes is the live network at every capacity
boundary, it loads into an agent in lockstep with the one saved, and a damaged archive is an AgentFileError naming
the file. Each test failed before its fix."""

import numpy as np
import pytest
from helpers.agents import BACKENDS, STATE, discrete, growing_agent
from helpers.archives import rewrite

from falcon_core import AgentFileError, TDFalcon, load_agent


@pytest.mark.parametrize("nodes", [63, 64, 127, 128])
@pytest.mark.parametrize("backend_name", BACKENDS)
def test_save_and_load_across_capacity_boundaries_keep_the_live_arrays_and_the_lockstep(backend_name, nodes, tmp_path):
    agent = growing_agent(backend_name, nodes)
    agent.learn([0.0], 0, 1.0, [0.0], True)  # learning into a node, perhaps while the arrays grow
    path = tmp_path / "agent.npz"
    agent.save(path)
    with np.load(path) as saved:
        for k in range(3):
            live = agent.art.nodes.weights(k)
            np.testing.assert_array_equal(saved[f"w{k}"], live)
    loaded = TDFalcon.load(path)
    rng = np.random.default_rng(1)
    for _ in range(40):
        state = [float(rng.integers(0, 200)) / 1000]
        reward = float(rng.integers(0, 2))
        assert agent.learn(state, 0, reward, state, True) == loaded.learn(state, 0, reward, state, True)
        assert agent.act(state) == loaded.act(state)
    for k in range(3):
        np.testing.assert_array_equal(agent.art.weights(k), loaded.art.weights(k))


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
