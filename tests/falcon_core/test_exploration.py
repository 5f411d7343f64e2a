"""Exploration (exploration.py): the decaying epsilon-greedy schedule is the paper's, and a floor above the start is
refused."""

import pytest

from falcon_core import EpsilonSchedule, ParameterError


def test_epsilon_schedule_is_the_papers():
    schedule = EpsilonSchedule()
    assert schedule.value == 0.5
    for _ in range(100):
        schedule.step()
    assert schedule.value == pytest.approx(0.45)
    for _ in range(890):
        schedule.step()
    assert schedule.value == pytest.approx(0.005)
    schedule.step()
    assert schedule.value == 0.005
    with pytest.raises(ParameterError, match="epsilon_floor"):
        EpsilonSchedule(start=0.1, floor=0.2)
