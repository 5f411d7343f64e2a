"""The compiled loop memory (``falcon_core._falcon_kernel.LoopBreaker``) in lockstep with its reference
(``falcon_core.loops.LoopBreaker``): the same decisions, the same breaks and the same draws of the Generator, for
the same (state, action, mask) sequences, episode starts included."""

import numpy as np
import pytest

from falcon_core import TDFalcon
from falcon_core.backends import backend
from falcon_core.loops import LoopBreaker

pytestmark = pytest.mark.skipif(backend() != "compiled", reason="the compiled kernel is not built")


def compiled(length: int) -> object:
    from falcon_core import _falcon_kernel

    return _falcon_kernel.LoopBreaker(length)


def in_some_form(rng: np.random.Generator, row: np.ndarray) -> object:
    """A state as a float64 array, a list, a strided view, a 2-D array or (another state's bytes) float32."""
    form = rng.integers(10)
    if form == 0:
        return row.astype(np.float32)
    if form <= 3:
        return row.tolist()
    if form == 4:
        return np.repeat(row, 2)[::2]  # not contiguous: the reference's key is its tobytes()
    if form == 5:
        return row.reshape(1, -1).copy()
    return row.copy()


def mask_in_some_form(rng: np.random.Generator, n_actions: int) -> object:
    """A mask of valid actions (sometimes a single one, or none but the action taken), in the forms agents get."""
    valid = rng.random(n_actions) < rng.choice([0.3, 0.7, 1.0])
    form = rng.integers(5)
    if form == 0:
        return valid
    if form == 1:
        return valid.astype(np.int8)
    if form == 2:
        return valid.astype(int).tolist()
    if form == 3:
        return valid.astype(np.uint8)
    return None


@pytest.mark.parametrize("length", [1, 2, 3, 5])
@pytest.mark.parametrize("seed", range(4))
def test_the_compiled_memory_decides_and_draws_as_the_reference(length, seed):
    script = np.random.default_rng(seed)
    n_actions = int(script.integers(2, 7))
    pool = script.random((int(script.integers(2, 9)), int(script.integers(1, 5))))
    reference, twin = LoopBreaker(length), compiled(length)
    draws, twin_draws = np.random.default_rng(100 + seed), np.random.default_rng(100 + seed)
    cycle = [(int(script.integers(len(pool))), int(script.integers(n_actions))) for _ in range(script.integers(1, 5))]
    breaks = 0
    for step in range(3000):
        if script.random() < 0.03:  # an episode starts
            reference.begin()
            twin.begin()
        row, action = cycle[step % len(cycle)]  # mostly a loop, at times another pair
        if script.random() < 0.2:
            row, action = int(script.integers(len(pool))), int(script.integers(n_actions))
        state = in_some_form(script, pool[row])
        if script.random() < 0.5:
            action = np.int64(action)
        mask = mask_in_some_form(script, n_actions)
        expected = reference.decide(state, action, mask, draws)
        got = twin.decide(state, action, mask, twin_draws)
        assert got == expected, f"step {step}"
        assert twin.breaks == reference.breaks
        assert twin_draws.bit_generator.state == draws.bit_generator.state, f"step {step}"
        breaks += expected != action
    assert twin.length == reference.length == length
    assert breaks > 50 and twin.breaks >= breaks  # the sequences do break loops (and a break can keep the action)


def test_a_long_episode_of_distinct_states_grows_the_tables_and_begin_forgets_them():
    reference, twin = LoopBreaker(2), compiled(2)
    draws, twin_draws = np.random.default_rng(0), np.random.default_rng(0)
    states = np.random.default_rng(1).random((3000, 6))
    for _ in range(3):
        for step in range(6000):  # each state twice, on a cycle: the second pass repeats every run
            state = states[step % len(states)]
            assert twin.decide(state, step % 3, None, twin_draws) == reference.decide(state, step % 3, None, draws)
            mask = np.ones(3, dtype=bool)
            assert twin.decide(state, 1, mask, twin_draws) == reference.decide(state, 1, mask, draws)
        assert twin.breaks == reference.breaks > 0
        reference.begin()
        twin.begin()
    assert twin_draws.bit_generator.state == draws.bit_generator.state


def test_a_state_is_its_bytes_as_the_reference_keys_it():
    """The reference keys a state by ``tobytes()``: float32 and float64 readings of one state are two states."""
    for memory in (LoopBreaker(1), compiled(1)):
        rng = np.random.default_rng(0)
        state = np.array([0.25, 0.5])
        assert memory.decide(state, 0, [1, 1], rng) == 0
        assert memory.decide(state.astype(np.float32), 0, [1, 1], rng) == 0  # another state
        assert memory.decide(state.tolist(), 0, [1, 1], rng) == 1  # the same bytes as the float64 array
        assert memory.breaks == 1


def test_both_refuse_a_run_of_no_pairs_and_an_action_outside_the_mask():
    for make in (LoopBreaker, compiled):
        with pytest.raises(ValueError):
            make(0)
        memory, rng = make(1), np.random.default_rng(0)
        memory.decide([0.5], 4, [1, 1], rng)
        with pytest.raises(IndexError):
            memory.decide([0.5], 4, [1, 1], rng)  # the repeat asks the mask of an action it does not have


@pytest.mark.parametrize("selection", ["direct", "enumerate"])
def test_an_agent_takes_the_compiled_memory_with_the_compiled_backend_and_decides_as_with_the_reference(selection):
    agents = [
        TDFalcon(4, n_actions=5, selection=selection, seed=3, backend=name, loop_break=3)
        for name in ("numpy", "compiled")
    ]
    assert type(agents[0].loops) is LoopBreaker and type(agents[1].loops) is type(compiled(3))
    script = np.random.default_rng(7)
    pool = script.random((6, 4))
    state = pool[0]
    for step in range(1500):
        mask = script.random(5) < 0.8
        mask[script.integers(5)] = True
        actions = [agent.act(state, mask) for agent in agents]
        assert actions[0] == actions[1], f"step {step}"
        assert agents[0].last_decision.explored == agents[1].last_decision.explored
        next_state = pool[script.integers(len(pool))]
        end = bool(script.random() < 0.05)
        reward = float(script.random() < 0.3) if end else 0.0
        for agent in agents:
            agent.learn(state, actions[0], reward, next_state, end, np.ones(5, bool), truncated=step % 40 == 39)
        state = pool[script.integers(len(pool))] if end else next_state
    assert agents[1].loops.breaks == agents[0].loops.breaks > 0
    assert agents[0].n_nodes == agents[1].n_nodes
