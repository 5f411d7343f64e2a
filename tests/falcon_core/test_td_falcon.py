"""TD-FALCON (td_falcon.py): direct code access, action enumeration, bounded TD learning, validation, save and load,
and its parameters as a user sees them: every one an explicit, documented keyword, and get_params / set_params in
scikit-learn's convention."""

import inspect
import os

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from falcon_core import AgentFileError, FalconParameters, ParameterError, TDFalcon
from falcon_core.parameters import PARAMETER_NAMES
from falcon_core.presets import PRESETS


def corridor_episodes(agent: TDFalcon, episodes: int, length: int = 5, limit: int = 20) -> None:
    """A corridor of ``length`` cells, start at 0, reward 1 on reaching the last cell (delayed)."""

    def cell(c: int) -> np.ndarray:
        v = np.zeros(length)
        v[c] = 1.0
        return v

    for _ in range(episodes):
        c = 0
        for t in range(limit):
            a = agent.act(cell(c))
            nxt = max(0, c + (1 if a == 1 else -1))
            done = nxt == length - 1
            agent.learn(cell(c), a, 1.0 if done else 0.0, cell(nxt), done or t == limit - 1)
            c = nxt
            if done:
                break
        agent.exploration.step()


def corridor_policy(agent: TDFalcon, length: int = 5) -> list[int]:
    return [int(agent.act(np.eye(length)[c], explore=False)) for c in range(length - 1)]


@pytest.mark.parametrize(
    ("selection", "preset"), [("direct", "paper"), ("enumerate", "reference")], ids=["DA-paper", "AE-reference"]
)
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_learns_a_delayed_reward_corridor(selection, preset, seed):
    """Within 200 episodes the greedy policy is 'right' in every cell of a 5-cell corridor."""
    agent = TDFalcon(5, n_actions=2, selection=selection, preset=preset, seed=seed, complement_state="all")
    corridor_episodes(agent, 200)
    assert corridor_policy(agent) == [1, 1, 1, 1]


def test_direct_access_with_continuous_actions_reads_the_box_centre():
    agent = TDFalcon(2, action_dim=1, seed=0, preset="paper", rho=(0.5, 0.9, 0.5), complement_state="all")
    state = np.array([0.3, 0.7])
    for a in (0.40, 0.44):
        agent.learn(state, np.array([a]), 1.0, state, True)
    action = agent.act(state, explore=False)
    assert action.shape == (1,)
    assert agent.last_decision.node is not None
    assert 0.40 <= action[0] <= 0.44


def test_enumeration_refuses_continuous_actions():
    with pytest.raises(ParameterError, match="enumerat"):
        TDFalcon(3, action_dim=2, selection="enumerate")


def test_exactly_one_of_n_actions_and_action_dim():
    with pytest.raises(ParameterError, match="exactly one"):
        TDFalcon(3)
    with pytest.raises(ParameterError, match="exactly one"):
        TDFalcon(3, n_actions=2, action_dim=2)


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.tuples(st.floats(0.0, 1.0), st.booleans(), st.integers(0, 2)), min_size=1, max_size=40),
    st.sampled_from(["upper", "both", "none"]),
)
def test_bounded_q_stays_in_unit_interval(transitions, bound):
    agent = TDFalcon(2, n_actions=3, seed=0, bound=bound)
    for i, (reward, done, action) in enumerate(transitions):
        s = np.array([i % 3 / 2.0, 0.5])
        q = agent.learn(s, action, reward, s[::-1], done)
        assert 0.0 <= q <= 1.0
        assert 0.0 <= agent.q_value(s, action) <= 1.0
    w3 = agent.art.weights(2)
    assert np.all((w3 >= 0.0) & (w3 <= 1.0))


node_weights = st.lists(
    st.tuples(st.lists(st.floats(0.0, 1.0), min_size=6, max_size=6), st.integers(0, 2), st.floats(0.0, 1.0)),
    min_size=2,
    max_size=8,
)


@settings(max_examples=150, deadline=None)
@given(node_weights, st.lists(st.floats(0.0, 1.0), min_size=3, max_size=3))
def test_direct_access_principle(nodes, state):
    """DA never picks J when a K with the same action term has larger state and larger reward terms."""
    agent = TDFalcon(3, n_actions=3, seed=0, preset="paper", complement_state="all", rho=(0.0, 0.2, 0.5))
    w1 = np.array([n[0] for n in nodes] + [[1.0] * 6])
    w2 = np.array([np.eye(3)[n[1]] for n in nodes] + [[1.0] * 3])
    w3 = np.array([[n[2], 1.0 - n[2]] for n in nodes] + [[1.0, 1.0]])
    agent.art.set_weights([w1, w2, w3])
    agent.act(np.array(state), explore=False)
    j = agent.last_decision.node
    if j is None:
        return
    art, p = agent.art, agent.params
    x1 = art.code(0, state)
    state_term = np.minimum(w1, x1).sum(axis=1) / (p.alpha[0] + w1.sum(axis=1))
    action_term = w2.sum(axis=1) / (p.alpha[1] + w2.sum(axis=1))
    reward_term = w3[:, 0] / (p.alpha[2] + w3.sum(axis=1))
    n = len(nodes)
    for k in range(n):
        if k != j and np.isclose(action_term[k], action_term[j]):
            assert not (state_term[k] > state_term[j] and reward_term[k] > reward_term[j])


def test_save_and_load_make_the_same_decisions(tmp_path):
    rng = np.random.default_rng(0)
    agent = TDFalcon(4, n_actions=3, seed=5)
    for _ in range(300):
        s, s2 = rng.random(4), rng.random(4)
        agent.learn(s, int(agent.act(s)), float(rng.random() < 0.2), s2, bool(rng.random() < 0.1))
    path = tmp_path / "agent.npz"
    agent.save(path)
    umask = os.umask(0)
    os.umask(umask)
    assert path.stat().st_mode & 0o777 == 0o666 & ~umask  # an ordinary file, not the temporary file's 0600
    assert [p.name for p in tmp_path.iterdir()] == ["agent.npz"]
    twin = TDFalcon.load(path)
    assert twin.n_nodes == agent.n_nodes and twin.preset == agent.preset and twin.params == agent.params
    states = rng.random((200, 4))
    assert [int(agent.act(s)) for s in states] == [int(twin.act(s)) for s in states]
    assert agent.q_value(states[0], 1) == twin.q_value(states[0], 1)


def test_truncated_foreign_and_newer_files_are_refused(tmp_path):
    agent = TDFalcon(2, n_actions=2, seed=0)
    good = tmp_path / "a.npz"
    agent.save(good)
    truncated = tmp_path / "t.npz"
    truncated.write_bytes(good.read_bytes()[:200])
    with pytest.raises(AgentFileError, match="truncated, damaged or foreign"):
        TDFalcon.load(truncated)
    foreign = tmp_path / "f.npz"
    np.savez(foreign, x=np.zeros(3))
    with pytest.raises(AgentFileError, match="no header"):
        TDFalcon.load(foreign)
    import json

    with np.load(good) as data:
        arrays = dict(data)
    header = json.loads(str(arrays["header"]))
    header["format_version"] = 99
    arrays["header"] = np.array(json.dumps(header))
    newer = tmp_path / "n.npz"
    np.savez(newer, **arrays)
    with pytest.raises(AgentFileError, match="newer"):
        TDFalcon.load(newer)


@pytest.mark.parametrize(
    ("params", "name"),
    [
        ({"rho": (1.2, 0.2, 0.5)}, "rho"),
        ({"rho": (0.2, -0.1, 0.5)}, "rho"),
        ({"alpha": (0.0, 0.1, 0.1)}, "alpha"),
        ({"beta": (1.0, 1.5, 1.0)}, "beta"),
        ({"gamma": (-0.1, 0.5, 0.5)}, "gamma"),
        ({"gamma": (0, 0, 0)}, "gamma"),
        ({"learning_rate": 2.0}, "learning_rate"),
        ({"rho": (0.2, 0.2)}, "rho"),
        ({"no_such": 1}, "no_such"),
        ({"td_rule": "tdlambda"}, "td_rule"),
        ({"containment": 1.5}, "containment"),
    ],
    ids=[
        "rho-high",
        "rho-negative",
        "alpha-zero",
        "beta-high",
        "gamma-negative",
        "gamma-zero",
        "learning-rate",
        "rho-length",
        "unknown",
        "td-rule",
        "containment",
    ],
)
def test_invalid_parameters_name_the_parameter(params, name):
    with pytest.raises(ParameterError, match=name):
        TDFalcon(3, n_actions=2, **params)


@pytest.mark.parametrize(
    "state",
    [[0.1, 0.2], [0.1, np.nan, 0.3], [0.1, 1.2, 0.3], [-0.1, 0.2, 0.3]],
    ids=["wrong-length", "nan", "above-one", "below-zero"],
)
def test_invalid_states_raise_value_error(state):
    agent = TDFalcon(3, n_actions=2)
    with pytest.raises(ValueError, match="state"):
        agent.act(state)
    with pytest.raises(ValueError, match="state"):
        agent.learn(state, 0, 0.0, [0.1, 0.2, 0.3], False)


def test_invalid_actions_and_masks():
    agent = TDFalcon(2, n_actions=3)
    with pytest.raises(ValueError, match="action"):
        agent.learn([0.1, 0.2], 3, 0.0, [0.1, 0.2], True)
    with pytest.raises(ValueError, match="mask"):
        agent.act([0.1, 0.2], mask=[True, False])
    with pytest.raises(ValueError, match="no action"):
        agent.act([0.1, 0.2], mask=[False, False, False])


def test_mask_is_respected_when_exploring_and_exploiting():
    agent = TDFalcon(2, n_actions=5, seed=0, epsilon_start=1.0, epsilon_floor=1.0, epsilon_decay=0.0)
    mask = np.array([False, True, False, True, False])
    assert {int(agent.act([0.5, 0.5], mask)) for _ in range(200)} == {1, 3}
    greedy = TDFalcon(2, n_actions=5, seed=0, selection="enumerate", complement_state="all")
    greedy.learn([0.5, 0.5], 0, 1.0, [0.5, 0.5], True)  # action 0 looks best, but it is masked
    assert {int(greedy.act([0.5, 0.5], mask, explore=False)) for _ in range(50)} <= {1, 3}


def test_terminal_convention_lifts_q_on_success():
    """With max Q(s') = reward at the end, a success from Q 0.5 targets 0.85, not 0.625."""
    agent = TDFalcon(2, n_actions=2, preset="paper", complement_state="all")
    assert agent.learn([0.1, 0.2], 0, 1.0, [0.1, 0.2], True) == pytest.approx(0.85)
    zero = TDFalcon(2, n_actions=2, preset="paper", terminal="absorbing", complement_state="all")
    assert zero.learn([0.1, 0.2], 0, 1.0, [0.1, 0.2], True) == pytest.approx(0.625)
    direct = TDFalcon(2, n_actions=2, preset="paper", terminal="direct", complement_state="all")
    assert direct.learn([0.1, 0.2], 0, 1.0, [0.1, 0.2], True) == 1.0


@pytest.mark.parametrize("bound", ["upper", "both", "none"])
def test_which_bound_lets_a_q_of_one_fall(bound):
    """Q = 1 is a fixed point of the paper's bounded rule: Q + a TD (1 - Q) = 1 whatever TD is."""
    agent = TDFalcon(2, n_actions=2, preset="paper", complement_state="all", bound=bound, rho=(0.9, 0.2, 0.0))
    s = np.array([0.1, 0.2])
    agent.learn(s, 0, 1.0, s, True)
    w1, w2 = np.array(agent.art.weights(0)), np.array(agent.art.weights(1))
    agent.art.set_weights([w1, w2, np.array([[1.0, 0.0], [1.0, 1.0]])])  # the node now reads Q = 1
    # the next state is unknown (Q 0.5): TD = 0 + 0.9 * 0.5 - 1 = -0.55
    q = agent.learn(s, 0, 0.0, np.array([0.9, 0.9]), False)
    falls_to = 1.0 + 0.5 * (0.9 * 0.5 - 1.0)  # both: Q + a TD Q; none: Q + a TD (equal at Q = 1)
    assert q == pytest.approx(1.0 if bound == "upper" else falls_to)


def test_unbounded_rule():
    agent = TDFalcon(2, n_actions=2, preset="paper", bound="none", terminal="absorbing", complement_state="all")
    assert agent.learn([0.1, 0.2], 0, 1.0, [0.1, 0.2], True) == pytest.approx(0.75)


def test_paper_preset_is_exactly_spec_section_2():
    """The paper preset holds the paper's values (docs/explanation/method.md); no switch of the default leaks in."""
    p = TDFalcon(13, n_actions=5, preset="paper").params
    assert p.alpha == (0.1, 0.001, 0.001) and p.beta == (1.0, 1.0, 1.0)
    assert p.gamma == pytest.approx((1 / 3, 1 / 3, 1 / 3)) and p.rho == (0.25, 0.2, 0.5)
    assert (p.learning_rate, p.discount, p.initial_q) == (0.5, 0.9, 0.5)
    assert (p.epsilon_start, p.epsilon_decay, p.epsilon_floor) == (0.5, 0.0005, 0.005)
    assert p.complement_state == "all"  # the caller names the entries: on the minefield, the five sonar readings
    assert p.verify_margin is None and p.containment is None and p.q_window is None
    assert p.bound == "upper" and p.terminal == "bootstrap"
    assert p.learn_reward_choice and p.lookup_vigilance
    assert TDFalcon(13, n_actions=5, preset="paper", complement_state=(0, 1, 2, 3, 4)).art.channels[0].field_dim == 18


def test_default_presets():
    assert TDFalcon(13, n_actions=5).preset == "robust"
    assert TDFalcon(13, n_actions=5, selection="enumerate").preset == "reference"
    assert FalconParameters.build(dict(PRESETS["robust"]), {}).containment == 0.95
    assert TDFalcon(13, n_actions=5).params == FalconParameters()  # the defaults are what TDFalcon() runs


@pytest.mark.parametrize("preset", sorted(PRESETS))
def test_presets_round_trip_through_save_and_load(tmp_path, preset):
    actions = {"action_dim": 1} if preset in ("steering", "vehicle") else {"n_actions": 5}  # a lattice: continuous
    agent = TDFalcon(13, preset=preset, verify_margin=0.1, **actions)
    agent.save(tmp_path / "p.npz")
    twin = TDFalcon.load(tmp_path / "p.npz")
    assert twin.preset == preset and twin.params == agent.params


def test_the_signature_and_the_docstring_name_every_parameter():
    signature = inspect.signature(TDFalcon)
    doc = inspect.getdoc(TDFalcon)
    for name in PARAMETER_NAMES:
        assert signature.parameters[name].kind is inspect.Parameter.KEYWORD_ONLY
        assert f"\n    {name}: " in doc or f"\n{name}: " in doc.replace("    ", ""), name
    assert set(PARAMETER_NAMES) == {f for f in FalconParameters.__dataclass_fields__}


def test_get_params_rebuilds_an_agent_that_makes_the_same_decisions():
    agent = TDFalcon(4, n_actions=3, seed=5, preset="noisy", containment=0.9, loop_break=2)
    twin = TDFalcon(**agent.get_params())
    assert twin.params == agent.params and twin.get_params() == agent.get_params()
    rng = np.random.default_rng(0)
    for _ in range(200):
        state, following = rng.random(4), rng.random(4)
        action = agent.act(state)
        assert twin.act(state) == action
        reward = float(rng.random())
        assert agent.learn(state, action, reward, following, False) == twin.learn(
            state, action, reward, following, False
        )
    assert agent.n_nodes == twin.n_nodes > 1


def test_set_params_changes_an_untrained_agent_and_refuses_a_trained_one():
    agent = TDFalcon(2, n_actions=2, seed=0, preset="noisy")
    assert agent.set_params(rho=(0.5, 0.2, 0.75)) is agent
    assert agent.params.rho == (0.5, 0.2, 0.75) and agent.params.beta == (0.2, 1.0, 1.0)  # the preset's stay
    with pytest.raises(ParameterError, match="rho"):
        agent.set_params(rho=(2.0, 0.2, 0.75))
    state = np.array([0.3, 0.6])
    agent.learn(state, 0, 1.0, state, True)
    with pytest.raises(ParameterError, match="set_params is not allowed on an agent that has learned"):
        agent.set_params(discount=0.5)
