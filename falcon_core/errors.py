"""The one error type of the package's parameter checks, and the helpers that raise it."""

from __future__ import annotations

import math
import os
from collections.abc import Sequence

import numpy as np


class ParameterError(ValueError):
    """A parameter or input outside what is allowed; the message names it, the range and the value."""


class RewardRangeError(ParameterError):
    """A reward outside the range the agent was told its world's rewards lie in (``reward_range``)."""

    def __init__(self, message: str, reward: object = None, reward_range: tuple[float, float] = (0.0, 1.0)) -> None:
        super().__init__(message)
        self.reward, self.reward_range = reward, reward_range

    def __reduce__(self) -> tuple:
        return type(self), (str(self), self.reward, self.reward_range)


def fail(name: str, value: object, allowed: str) -> ParameterError:
    """Build the error for parameter ``name``: what was received and what is allowed."""
    return ParameterError(f"{name}={value!r} is not allowed: expected {allowed}")


def check_range(
    name: str,
    value: float,
    low: float | None = None,
    high: float | None = None,
    *,
    low_open: bool = False,
    high_open: bool = False,
) -> float:
    """Return ``value`` as a float if it is a finite number in the stated interval, else raise."""
    left = "(" if low_open else "["
    right = ")" if high_open else "]"
    allowed = f"a number in {left}{'-inf' if low is None else low}, {'inf' if high is None else high}{right}"
    if isinstance(value, (bool, np.bool_, str, bytes)):
        raise fail(name, value, allowed)  # True is not 1.0 and "0.5" is not 0.5: the caller's input is wrong
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise fail(name, value, allowed) from None
    if math.isnan(number):
        raise fail(name, value, allowed)
    if low is not None and (number < low or (low_open and number == low)):
        raise fail(name, value, allowed)
    if high is not None and (number > high or (high_open and number == high)):
        raise fail(name, value, allowed)
    return number


def check_int(name: str, value: object, low: int | None = None, high: int | None = None) -> int:
    """Return ``value`` if it is an integer in [low, high], else raise."""
    allowed = f"an integer in [{'-inf' if low is None else low}, {'inf' if high is None else high}]"
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise fail(name, value, allowed)
    if (low is not None and value < low) or (high is not None and value > high):
        raise fail(name, value, allowed)
    return int(value)


def check_choice(name: str, value: object, choices: Sequence[object]) -> object:
    """Return ``value`` if it is one of ``choices``, else raise."""
    if value not in choices:
        raise fail(name, value, "one of " + ", ".join(repr(c) for c in choices))
    return value


def check_unit_vector(name: str, value: object, length: int) -> np.ndarray:
    """Return ``value`` as a float64 array of ``length`` entries in [0, 1], else raise."""
    allowed = f"a sequence of {length} numbers in [0, 1]"
    try:
        array = np.asarray(value)
    except (TypeError, ValueError):
        raise fail(name, value, allowed) from None
    if array.dtype.kind not in "biuf":  # complex, strings, objects: never silently cast to a real number
        raise fail(name, value, allowed)
    array = array.astype(np.float64, copy=False)
    if array.shape != (length,):
        raise ParameterError(f"{name} has shape {array.shape}, expected ({length},): {length} numbers in [0, 1]")
    if not np.all(np.isfinite(array)):
        raise ParameterError(f"{name} contains NaN or infinity: {array.tolist()}; expected numbers in [0, 1]")
    if array.min() < 0.0 or array.max() > 1.0:
        raise ParameterError(
            f"{name} has values outside [0, 1] (min {array.min():g}, max {array.max():g}): "
            f"expected numbers in [0, 1]; scale the input first"
        )
    return array


def check_memory(name: str, value: object, nbytes: int) -> None:
    """Refuse a size whose arrays would not fit in this machine's memory, before any is allocated (a
    NumPy allocation of more than the memory is not refused by the system: the process is killed)."""
    try:
        total = os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (AttributeError, ValueError, OSError):
        return  # a system that does not tell: nothing to compare with
    if nbytes > total:
        raise ParameterError(
            f"{name}={value!r} is not allowed: its arrays would take {nbytes / 2**30:.1f} GiB, more than this "
            f"machine's {total / 2**30:.1f} GiB of memory"
        )
