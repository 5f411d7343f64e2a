"""The environment's own validation: one error type and a table of rules its arguments are checked against."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


class MinefieldError(ValueError):
    """An environment argument or option outside what is allowed; the message names it, the range and the value."""


class Constraint:
    """What an argument is checked against: the values it allows, and those values in an error's words."""

    def allowed(self) -> str:
        """The allowed values as an error message names them ("an integer in [4, 256]")."""
        raise NotImplementedError

    def accepts(self, value: object) -> bool:
        """Whether ``value`` is allowed (a bool is never a number here)."""
        raise NotImplementedError


@dataclass(frozen=True)
class Integer(Constraint):
    """An integer in [low, high] (None: unbounded)."""

    low: int | None = None
    high: int | None = None

    def allowed(self) -> str:
        return (
            f"an integer in [{'-inf' if self.low is None else self.low}, {'inf' if self.high is None else self.high}]"
        )

    def accepts(self, value: object) -> bool:
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
            return False
        return (self.low is None or value >= self.low) and (self.high is None or value <= self.high)


@dataclass(frozen=True)
class Real(Constraint):
    """A finite number in [low, high] ((low, high] with ``low_open``)."""

    low: float | None = None
    high: float | None = None
    low_open: bool = False

    def allowed(self) -> str:
        low = "-inf" if self.low is None else self.low
        high = "inf" if self.high is None else self.high
        return f"a number in {'(' if self.low_open else '['}{low}, {high}]"

    def accepts(self, value: object) -> bool:
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
            return False
        if not math.isfinite(value):
            return False
        if self.low is not None and (value < self.low or (self.low_open and value == self.low)):
            return False
        return self.high is None or value <= self.high


@dataclass(frozen=True)
class OneOf(Constraint):
    """One of a few named choices."""

    choices: tuple

    def allowed(self) -> str:
        return "one of " + ", ".join(repr(c) for c in self.choices)

    def accepts(self, value: object) -> bool:
        return isinstance(value, type(self.choices[0])) and value in self.choices


def check(name: str, value: object, rule: Constraint) -> object:
    """Return ``value`` when ``rule`` accepts it, else raise a MinefieldError naming the parameter."""
    if not rule.accepts(value):
        raise MinefieldError(f"{name}={value!r} is not allowed: expected {rule.allowed()}")
    return value
