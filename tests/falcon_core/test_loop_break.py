"""Loops broken at decision time (``loop_break``): a repeated run of (state, action) pairs within an episode is
replaced by a random other valid action, and the memory ends with the episode."""

import pytest

from falcon_core import ParameterError, TDFalcon
from falcon_core.backends import backend

BACKENDS = ["numpy"] + (["compiled"] if backend() == "compiled" else [])
S, T = [0.2, 0.8], [0.7, 0.1]


def greedy_agent(backend_name: str, loop_break: int | None) -> TDFalcon:
    """An agent that never explores and has learned that action 0 pays from S and from T."""
    agent = TDFalcon(
        2, n_actions=3, seed=1, backend=backend_name, epsilon_start=0.0, epsilon_floor=0.0, loop_break=loop_break
    )
    for state in (S, T):
        agent.learn(state, 0, 1.0, state, True)
    assert agent.act(S) == 0 and agent.act(T) == 0  # without a memory of repeats the greedy choice is 0
    agent.begin_episode()
    return agent


@pytest.mark.parametrize("backend_name", BACKENDS)
def test_a_repeated_pair_takes_another_valid_action_and_an_episode_end_forgets(backend_name):
    agent = greedy_agent(backend_name, 1)
    assert agent.act(S) == 0
    assert not agent.last_decision.explored
    second = agent.act(S)
    assert second in (1, 2) and agent.last_decision == (None, None, True)  # a random step, reported as explored
    assert agent.act(S, mask=[1, 0, 1]) == 2  # the only valid action other than the repeated one
    assert agent.act(S, mask=[1, 0, 0]) == 0  # no other valid action: the choice stands
    agent.learn(S, 0, 0.0, T, False, truncated=True)  # the episode ends (a time-out)
    assert agent.act(S) == 0  # a new episode: nothing is a repeat
    assert agent.loops.breaks == 2


@pytest.mark.parametrize("backend_name", BACKENDS)
def test_a_run_of_two_pairs_breaks_only_a_cycle(backend_name):
    agent = greedy_agent(backend_name, 2)
    # S, T, S: each run of two pairs is new ((S,0),(T,0)), ((T,0),(S,0)); the same state twice is no loop yet
    assert [agent.act(S), agent.act(T), agent.act(S)] == [0, 0, 0]
    assert agent.act(T) != 0  # ((S,0),(T,0)) again: the cycle S, T, S, T is broken
    agent.begin_episode()
    assert [agent.act(S), agent.act(T)] == [0, 0]


def test_loop_break_is_refused_where_it_cannot_act():
    with pytest.raises(ParameterError, match="loop_break=0 is not allowed"):
        TDFalcon(2, n_actions=3, loop_break=0)
    with pytest.raises(ParameterError, match="loop_break=2 is not allowed with continuous actions"):
        TDFalcon(2, action_dim=1, loop_break=2)


@pytest.mark.parametrize("backend_name", BACKENDS)
def test_saving_keeps_the_parameter_and_not_the_episode(backend_name, tmp_path):
    agent = greedy_agent(backend_name, 1)
    agent.act(S)
    agent.save(tmp_path / "a.npz")
    loaded = TDFalcon.load(tmp_path / "a.npz")
    assert loaded.params.loop_break == 1 and loaded.act(S) == 0  # a loaded agent starts an episode afresh
    assert agent.act(S) != 0  # while the saved one still remembers its episode
