"""The parameters of a TD-FALCON agent as one frozen, checked dataclass."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from falcon_core.errors import ParameterError, check_choice, check_range


def _triple(name: str, value: object, low: float, high: float | None, low_open: bool = False) -> tuple:
    try:
        items = tuple(float(v) for v in value)  # type: ignore[union-attr]
    except (TypeError, ValueError):
        raise ParameterError(f"{name}={value!r} is not allowed: expected 3 numbers (state, action, reward)") from None
    if len(items) != 3:
        raise ParameterError(f"{name}={value!r} is not allowed: expected 3 numbers (state, action, reward)")
    for channel, item in zip(("state", "action", "reward"), items):
        check_range(f"{name}[{channel}]", item, low, high, low_open=low_open)
    return items


@dataclass(frozen=True)
class FalconParameters:
    """Every setting of a TD-FALCON agent (SPEC sections 2 and 5); checked on construction."""

    alpha: tuple = (0.1, 0.001, 0.001)  # choice parameters (state, action, reward), > 0
    beta: tuple = (1.0, 1.0, 1.0)  # learning rates, in [0, 1]
    gamma: tuple = (1 / 3, 1 / 3, 1 / 3)  # choice contributions, >= 0, not all zero
    rho: tuple = (0.25, 0.2, 0.5)  # baseline vigilances, in [0, 1]
    learning_rate: float = 0.5  # TD learning rate alpha of eq 10, in [0, 1]
    discount: float = 0.9  # TD discount gamma of eq 10, in [0, 1]
    initial_q: float = 0.5  # Q of a state-action pair nothing is known about, in [0, 1]
    td_rule: str = "q"  # "q" (Q-learning, max over next actions) or "sarsa"
    bounded: bool = True  # bounded update Q + a TD (1 - Q) (eq 10), else Q + a TD
    terminal_value: str = "reward"  # max Q(s') at a terminal step: "reward" (1 at the goal) or "zero"
    terminal_rule: str = "bootstrap"  # at a terminal step: "bootstrap" (eq 10 with terminal_value) or
    #   "direct" (Q := the terminal reward, as the reference code's Java port does)
    learn_reward_choice: bool = True  # reward channel in the learning choice (the Java port: False)
    lookup_vigilance: bool = True  # state and action vigilance in Q look-ups (the Java port: False)
    complement_state: Any = "all"  # which raw state entries to complement-code: "all", "none", indices
    verify_margin: float | None = None  # DA verification margin d, >= 0; None switches it off
    verify_tracking: bool = True  # a verification reset raises the state vigilance (match tracking);
    #   False: the rejected node only leaves the competition
    containment: float | None = None  # DA containment threshold c, in [0, 1]; None switches it off
    q_window: tuple | None = None  # (low, high) resonance window on target - read-out; None: off
    selection_reward_vigilance: bool = False  # check rho[reward] on the winner during DA selection
    selection_q_floor: float | None = None  # DA selection skips nodes whose Q is below this; None: off
    perfect_mismatch: bool = False  # reference code: stop on a reset node with state match 1
    q_readout: str = "lower"  # Q of a node: "lower" (w3[0]) or "centre" of its reward box
    epsilon_start: float = 0.5  # first exploration rate, in [0, 1]
    epsilon_decay: float = 0.0005  # fall of the exploration rate per trial, >= 0
    epsilon_floor: float = 0.005  # lowest exploration rate, in [0, epsilon_start]

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "alpha", _triple("alpha", self.alpha, 0.0, None, low_open=True))
        set_(self, "beta", _triple("beta", self.beta, 0.0, 1.0))
        set_(self, "gamma", _triple("gamma", self.gamma, 0.0, None))
        if sum(self.gamma) <= 0.0:
            raise ParameterError(f"gamma={self.gamma!r} is not allowed: expected non-negative values, not all zero")
        set_(self, "rho", _triple("rho", self.rho, 0.0, 1.0))
        for name in ("learning_rate", "discount", "initial_q", "epsilon_start", "epsilon_floor"):
            set_(self, name, check_range(name, getattr(self, name), 0.0, 1.0))
        set_(self, "epsilon_decay", check_range("epsilon_decay", self.epsilon_decay, 0.0))
        if self.epsilon_floor > self.epsilon_start:
            raise ParameterError(
                f"epsilon_floor={self.epsilon_floor!r} is not allowed: expected at most "
                f"epsilon_start={self.epsilon_start!r}"
            )
        check_choice("td_rule", self.td_rule, ("q", "sarsa"))
        check_choice("terminal_value", self.terminal_value, ("reward", "zero"))
        check_choice("terminal_rule", self.terminal_rule, ("bootstrap", "direct"))
        check_choice("q_readout", self.q_readout, ("lower", "centre"))
        for name in (
            "bounded",
            "selection_reward_vigilance",
            "perfect_mismatch",
            "learn_reward_choice",
            "lookup_vigilance",
        ):
            check_choice(name, getattr(self, name), (True, False))
        if self.verify_margin is not None:
            set_(self, "verify_margin", check_range("verify_margin", self.verify_margin, 0.0, 1.0))
        if self.containment is not None:
            set_(self, "containment", check_range("containment", self.containment, 0.0, 1.0))
        if self.selection_q_floor is not None:
            set_(self, "selection_q_floor", check_range("selection_q_floor", self.selection_q_floor, 0.0, 1.0))
        if self.q_window is not None:
            window = tuple(self.q_window)
            if len(window) != 2:
                raise ParameterError(f"q_window={self.q_window!r} is not allowed: expected (low, high)")
            low = check_range("q_window[low]", window[0], -1.0, 0.0)
            high = check_range("q_window[high]", window[1], 0.0, 1.0)
            set_(self, "q_window", (low, high))
        if not isinstance(self.complement_state, str) and self.complement_state is not None:
            set_(self, "complement_state", tuple(int(i) for i in self.complement_state))

    @classmethod
    def build(cls, preset: dict, overrides: dict) -> FalconParameters:
        """Merge a preset with user overrides, refusing unknown names."""
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(overrides) - known)
        if unknown:
            raise ParameterError(f"unknown parameter {unknown[0]!r}: expected one of {', '.join(sorted(known))}")
        return cls(**{**preset, **overrides})

    def to_dict(self) -> dict:
        """Plain JSON-ready values of every field."""
        out = {}
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            out[f.name] = list(value) if isinstance(value, tuple) else value
        return out
