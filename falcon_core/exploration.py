"""Exploration: the decaying epsilon-greedy schedule of the paper."""

from __future__ import annotations

from dataclasses import dataclass

from falcon_core.errors import ParameterError, check_range


@dataclass
class EpsilonSchedule:
    """Exploration rate that starts at ``start`` and falls by ``decay`` per trial to ``floor``."""

    start: float = 0.5  # probability of a random action in the first trial, in [0, 1]
    decay: float = 0.0005  # linear fall per trial, >= 0
    floor: float = 0.005  # lowest value, in [0, start]
    trial: int = 0  # trials completed so far

    def __post_init__(self) -> None:
        check_range("epsilon_start", self.start, 0.0, 1.0)
        check_range("epsilon_decay", self.decay, 0.0)
        check_range("epsilon_floor", self.floor, 0.0, 1.0)
        if self.floor > self.start:
            raise ParameterError(
                f"epsilon_floor={self.floor!r} is not allowed: expected at most epsilon_start={self.start!r}"
            )

    def __setattr__(self, name: str, value: object) -> None:
        """Keep ``value``, the exploration rate of the current trial, current whenever a field changes
        (a plain attribute, so that the compiled kernel reads it at the cost of one look-up)."""
        object.__setattr__(self, name, value)
        object.__setattr__(self, "value", max(self.floor, self.start - self.decay * self.trial))

    def step(self) -> float:
        """Advance by one trial and return the new rate."""
        self.trial += 1
        return self.value
