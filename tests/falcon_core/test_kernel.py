"""The compiled kernel against the NumPy backend: lockstep on the minefield, edge cases, fallback."""

import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from helpers.agents import BACKENDS
from helpers.lockstep import assert_same_networks, play

from falcon_core import BPQLearner, TDFalcon, backend
from falcon_core.backends import _falcon_kernel
from physics_minefield.continuous import MinefieldContinuousEnv
from physics_minefield.env import MinefieldEnv

pytestmark = pytest.mark.skipif(
    _falcon_kernel is None and os.environ.get("FALCON_REQUIRE_KERNEL") != "1",
    reason="the compiled kernel is not built",
)


def test_the_kernel_is_built_where_it_is_required():
    """CI sets FALCON_REQUIRE_KERNEL=1, so a build that silently fell back to NumPy fails here."""
    assert backend() == "compiled"


LOCKSTEP = {
    "paper": dict(preset="paper"),
    "robust": dict(preset="robust"),
    "reference": dict(preset="reference", selection="enumerate"),
    "continuous": dict(preset="continuous", action_dim=1),
}
SWITCHES = {
    "verify-reset": dict(preset="robust", verify_margin=0.25),
    "unbounded-no-lookup-vigilance": dict(preset="robust", bound="none", lookup_vigilance=False),
    "unbounded-absorbing": dict(preset="paper", bound="none", terminal="absorbing"),
    "slow-learning-ae": dict(preset="reference", selection="enumerate", beta=(0.5, 1.0, 0.5), lookup_vigilance=True),
    "bound-both": dict(preset="robust", bound="both"),
    "lookup-containment-verification": dict(preset="robust", lookup_containment=True, verify_margin=0.25),
    "lookup-containment-ae-free": dict(preset="noisy", lookup_containment=True),
    "timeout-bootstrap": dict(preset="robust", timeout="bootstrap"),
    "loop-break": dict(preset="robust", loop_break=2),
    "continuous-verification": dict(preset="continuous", action_dim=1, verify_margin=0.1),
    "continuous-containment": dict(preset="continuous", action_dim=1, containment=0.9),
    "continuous-lattice-verification": dict(preset="continuous", action_dim=1, explore_lattice=5, verify_margin=0.1),
    "continuous-lookup-containment-verification": dict(
        preset="continuous", action_dim=1, explore_lattice=5, verify_margin=0.1, lookup_containment=True
    ),
}


def make(kwargs: dict, backend_name: str) -> tuple[TDFalcon, object]:
    kwargs = dict(kwargs)
    if "action_dim" in kwargs:
        env = MinefieldContinuousEnv()
        agent = TDFalcon(env.observation_space.shape[0], seed=3, backend=backend_name, **kwargs)
    else:
        env = MinefieldEnv()
        agent = TDFalcon(13, n_actions=5, seed=3, backend=backend_name, **kwargs)
    return agent, env


@pytest.mark.slow
@pytest.mark.parametrize("name", list(LOCKSTEP), ids=list(LOCKSTEP))
def test_backends_make_the_same_decisions_over_300_minefield_trials(name):
    """Same seeds: the same actions, the same Q targets bit for bit, the same nodes, weights to rounding."""
    compiled, env_c = make(LOCKSTEP[name], "compiled")
    reference, env_n = make(LOCKSTEP[name], "numpy")
    actions_c, targets_c = play(compiled, env_c, 300, seed=5)
    actions_n, targets_n = play(reference, env_n, 300, seed=5)
    assert actions_c == actions_n
    assert targets_c == targets_n
    assert compiled.n_nodes > 10
    assert_same_networks(compiled, reference)


@pytest.mark.slow
@pytest.mark.parametrize("name", list(SWITCHES), ids=list(SWITCHES))
def test_backends_agree_on_every_switch(name):
    """Switches no preset uses run the same in both backends."""
    compiled, env_c = make(SWITCHES[name], "compiled")
    reference, env_n = make(SWITCHES[name], "numpy")
    assert play(compiled, env_c, 120, seed=7) == play(reference, env_n, 120, seed=7)
    assert_same_networks(compiled, reference)


@pytest.mark.parametrize("backend_name", ["compiled", "numpy"])
def test_an_all_zero_state_resonates_with_the_node_it_made(backend_name):
    """|x| = 0 gives match 1: presenting the same zero state again learns into the same node."""
    agent = TDFalcon(3, n_actions=2, seed=0, preset="paper", complement_state="none", backend=backend_name)
    zero = np.zeros(3)
    for _ in range(6):
        agent.learn(zero, 1, 0.0, zero, True)
    assert agent.n_nodes == 1


@pytest.mark.parametrize("backend_name", ["compiled", "numpy"])
def test_a_match_exactly_at_the_vigilance_resonates(backend_name):
    """State match 0.5 against rho 0.5 passes (the test is >=), so no second node is made."""
    agent = TDFalcon(
        2, n_actions=2, seed=0, preset="paper", complement_state="none", rho=(0.5, 0.2, 0.0), backend=backend_name
    )
    agent.learn(np.array([1.0, 0.0]), 0, 1.0, np.zeros(2), True)
    agent.learn(np.array([1.0, 1.0]), 0, 1.0, np.zeros(2), True)  # |x ^ w| / |x| = 1 / 2
    assert agent.n_nodes == 1
    np.testing.assert_array_equal(agent.art.weights(0)[0], [1.0, 0.0])
    agent.learn(np.array([1.0, 1.0]), 0, 1.0, np.zeros(2), True)
    assert agent.n_nodes == 1


@pytest.mark.parametrize("backend_name", ["compiled", "numpy"])
def test_a_perfect_match_under_vigilance_one_resonates(backend_name):
    """With rho = 1 only an exact match resonates, and a learned state matches itself exactly."""
    agent = TDFalcon(
        1, n_actions=2, seed=0, preset="paper", complement_state="all", rho=(1.0, 0.2, 0.5), backend=backend_name
    )
    for _ in range(3):
        agent.learn(np.array([0.09]), 1, 1.0, np.array([0.5]), True)
    assert agent.n_nodes == 1
    agent.learn(np.array([0.1]), 1, 1.0, np.array([0.5]), True)
    assert agent.n_nodes == 2


@pytest.mark.parametrize("backend_name", ["compiled", "numpy"])
def test_ties_go_to_the_lowest_node_and_tied_actions_are_drawn_at_random(backend_name):
    """Two identical nodes: the first wins; a node with two equal actions yields both over many draws."""
    agent = TDFalcon(2, n_actions=3, seed=0, preset="paper", complement_state="all", backend=backend_name)
    coded = np.array([0.5, 0.5, 0.5, 0.5])
    w2 = np.array([[1.0, 0.0, 1.0], [1.0, 0.0, 1.0], [1.0, 1.0, 1.0]])
    w3 = np.array([[0.9, 0.1], [0.9, 0.1], [1.0, 1.0]])
    agent.art.set_weights([np.vstack([coded, coded, np.ones(4)]), w2, w3])
    picked = {agent.act(np.array([0.5, 0.5]), explore=False) for _ in range(60)}
    assert agent.last_decision.node == 0
    assert picked == {0, 2}


def test_kernel_overlaps_equal_numpys_sums_to_rounding():
    """The kernel's |x ^ w| agree with NumPy's pairwise sums to rounding, for short and long inputs alike."""
    rng = np.random.default_rng(0)
    for dim in (1, 2, 5, 7, 8, 9, 13, 16, 26, 100, 128, 129, 300, 1000):
        weights = rng.random((50, dim))
        weights[rng.random(weights.shape) < 0.3] = 1.0 / 3.0
        x = rng.random(dim)
        expected = np.minimum(weights, x).sum(axis=1)
        np.testing.assert_allclose(_falcon_kernel.overlaps(x, weights), expected, rtol=4 * dim * 2.0**-53, atol=0)


@pytest.mark.slow
def test_bp_backends_agree_within_rounding():
    """The BP kernel and the NumPy BP choose the same actions and learn the same targets (to 1e-12)."""
    runs = []
    for name in ("compiled", "numpy"):
        agent, env = BPQLearner(13, 5, seed=2, backend=name), MinefieldEnv()
        runs.append(play(agent, env, 150, seed=4))
    assert runs[0][0] == runs[1][0]
    np.testing.assert_allclose(runs[0][1], runs[1][1], rtol=0, atol=1e-12)


def test_invalid_inputs_reach_the_same_errors_through_the_kernel():
    agent = TDFalcon(13, n_actions=5, seed=0)
    with pytest.raises(ValueError, match="state has values outside"):
        agent.act(np.full(13, 2.0))
    with pytest.raises(ValueError, match="reward"):
        agent.learn(np.zeros(13), 1, float("nan"), np.zeros(13), False)
    with pytest.raises(ValueError, match="next_mask marks no action"):
        agent.learn(np.zeros(13), 1, 0.0, np.zeros(13), False, np.zeros(5, dtype=bool))
    assert agent.n_nodes == 0  # nothing was learned from a refused transition
    assert agent.act([0.5] * 13, [True] * 5) in range(5)  # lists are converted, not refused


def run_python(code: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True, check=True)


@pytest.mark.slow
def test_import_falcon_core_loads_no_task_or_drawing_library():
    out = run_python(
        """
        import sys
        import falcon_core
        print(sorted(m for m in ("pymunk", "cv2", "matplotlib", "gymnasium", "physics_minefield") if m in sys.modules))
        """
    )
    assert out.stdout.strip() == "[]"


@pytest.mark.slow
def test_without_the_extension_auto_falls_back_to_numpy_with_one_warning():
    out = run_python(
        """
        import sys, warnings
        class NoKernel:
            def find_spec(self, name, path=None, target=None):
                if name.startswith("falcon_core._") and name.endswith("_kernel"):
                    raise ImportError("simulated: extension not built")
        sys.meta_path.insert(0, NoKernel())
        import numpy as np
        import falcon_core
        from falcon_core import TDFalcon, ParameterError
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            agents = [TDFalcon(3, n_actions=2, seed=0), TDFalcon(3, n_actions=2, seed=1)]
        a = agents[0].act(np.array([0.1, 0.2, 0.3]))
        agents[0].learn(np.array([0.1, 0.2, 0.3]), a, 1.0, np.zeros(3), True)
        try:
            TDFalcon(3, n_actions=2, backend="compiled")
        except ParameterError as error:
            refused = "not available" in str(error)
        print(falcon_core.backend(), agents[0].backend, len(caught), agents[0].n_nodes, refused)
        """
    )
    assert out.stdout.split() == ["numpy", "numpy", "1", "1", "True"]


@pytest.mark.parametrize("backend_name", BACKENDS)
def test_more_than_64_actions_work_the_same_on_both_backends(backend_name):
    agents = {b: TDFalcon(3, n_actions=100, seed=5, backend=b) for b in BACKENDS}
    rng = np.random.default_rng(0)
    for _ in range(200):
        state = rng.random(3)
        mask = rng.random(100) < 0.5
        mask[rng.integers(100)] = True
        actions = {b: a.act(state, mask) for b, a in agents.items()}
        assert len(set(actions.values())) == 1
        action = actions[BACKENDS[0]]
        assert mask[action]
        reward = float(rng.random() < 0.3)
        targets = {b: a.learn(state, action, reward, state, True) for b, a in agents.items()}
        assert len(set(targets.values())) == 1
    bp = BPQLearner(3, 100, seed=0, backend=backend_name)
    assert 0 <= bp.act(np.array([0.1, 0.2, 0.3])) < 100
