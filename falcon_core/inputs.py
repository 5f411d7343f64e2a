"""The checks of what a caller hands an agent: states, masks, actions and rewards, written once.

Both backends answer a wrong input with the error these raise: the NumPy reference runs every
input through them; the compiled kernel accepts inputs already in its form at C speed and hands
the others here, which converts them or names what is wrong.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from falcon_core.errors import ParameterError, RewardRangeError, check_unit_vector, fail


def check_mask(mask: object, n_actions: int, name: str) -> np.ndarray:
    """A valid-action mask as ``n_actions`` booleans (None: every action), at least one of them True."""
    if mask is None:
        return np.ones(n_actions, dtype=bool)
    valid = mask if isinstance(mask, np.ndarray) and mask.dtype == bool else np.asarray(mask)
    if valid.shape != (n_actions,) or valid.dtype.kind not in "biu":
        raise fail(name, mask, f"{n_actions} booleans, one per action")
    if valid.dtype.kind != "b" and not np.all((valid == 0) | (valid == 1)):
        raise fail(name, mask, f"{n_actions} booleans (or 0/1 values), one per action")
    if not valid.any():
        raise ParameterError(f"{name} marks no action as valid: at least one action must be allowed")
    return np.ascontiguousarray(valid, dtype=bool)


def check_reward(reward: object) -> float:
    """The reward as a float in [0, 1], or the error: the bounded Q rule learns values in [0, 1] only."""
    try:
        value = float("nan") if isinstance(reward, (str, bytes, bool, np.bool_)) else float(reward)  # type: ignore
    except (TypeError, ValueError):
        value = float("nan")
    if not 0.0 <= value <= 1.0:
        raise RewardRangeError(
            f"reward={reward!r} is not allowed: expected a number in [0, 1] (TD-FALCON's Q values and rewards lie "
            "in [0, 1]); declare the range the world's rewards lie in with reward_range=(low, high)",
            reward,
        )
    return value


def reward_map(
    reward_range: tuple[float, float] | None, mapping: str, discount: float
) -> Callable[[object], float] | None:
    """The map of a world's reward into the [0, 1] the agent learns: ``(r - low) / (high - low)`` over the declared
    ``reward_range``, times ``1 - discount`` under ``mapping="discounted"`` (a per-step reward then keeps the
    discounted return in [0, 1]); None when rewards are learned as they come (no range, ``mapping="range"``)."""
    if reward_range is None and mapping == "range":
        return None
    low, high = (0.0, 1.0) if reward_range is None else reward_range
    scale = (1.0 - discount if mapping == "discounted" else 1.0) / (high - low)

    def mapped(reward: object) -> float:
        try:
            value = float("nan") if isinstance(reward, (str, bytes, bool, np.bool_)) else float(reward)  # type: ignore
        except (TypeError, ValueError):
            value = float("nan")
        if not low <= value <= high:
            raise RewardRangeError(
                f"reward={reward!r} is not allowed: expected a number in [{low:g}, {high:g}], the declared "
                "reward_range",
                reward,
                (low, high),
            )
        return (value - low) * scale

    return mapped


def check_flag(name: str, value: object) -> bool:
    """Gymnasium's ``terminated`` or ``truncated`` as a bool: True, False, NumPy's booleans or 0/1, nothing else
    (a string such as "no" would otherwise read as True, and None as False)."""
    if value is True or value is False:
        return value
    if isinstance(value, np.bool_) or (isinstance(value, (int, np.integer)) and value in (0, 1)):
        return bool(value)
    raise fail(name, value, "True or False")


def check_no_exclusion(name: str, mask: object) -> None:
    """Refuse a mask that excludes an action where none can be excluded (continuous actions): one whose
    entries are not all valid. An all-valid mask (the environment's moves, every one allowed) says nothing."""
    try:
        allowed = np.asarray(mask)
        every = allowed.dtype.kind in "biu" and bool(np.all(allowed == 1))
    except (TypeError, ValueError):
        every = False
    if not every:
        raise fail(name, mask, "None or every entry valid: a continuous agent cannot exclude actions")


class Inputs:
    """The checks for one agent's shapes: ``state_dim`` raw state values, and ``n_actions`` discrete
    actions or an ``action_dim``-long continuous action (exactly one of the two is given)."""

    def __init__(self, state_dim: int, n_actions: int | None, action_dim: int | None) -> None:
        self.state_dim = state_dim
        self.n_actions = n_actions
        self.action_dim = action_dim

    def state(self, state: object, name: str = "state") -> np.ndarray:
        """The raw state as a contiguous float64 vector of numbers in [0, 1]."""
        return np.ascontiguousarray(check_unit_vector(name, state, self.state_dim))

    def mask(self, mask: object, name: str = "mask") -> np.ndarray:
        """The valid-action mask as booleans (discrete actions)."""
        return check_mask(mask, self.n_actions, name)

    def action(self, action: object, name: str = "action") -> int | np.ndarray:
        """A discrete action as an int in range, or a continuous one as a float64 vector in [0, 1]."""
        if self.action_dim is not None:
            return np.ascontiguousarray(check_unit_vector(name, action, self.action_dim))
        allowed = f"an integer in [0, {self.n_actions - 1}]"
        if isinstance(action, (bool, np.bool_)) or not isinstance(action, (int, np.integer)):
            raise fail(name, action, allowed)
        if not 0 <= action < self.n_actions:
            raise fail(name, action, allowed)
        return int(action)

    reward = staticmethod(check_reward)
