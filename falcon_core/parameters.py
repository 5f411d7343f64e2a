"""The parameters of a TD-FALCON agent as one frozen, checked dataclass.

The defaults are what ``TDFalcon(state_dim, n_actions=...)`` runs: direct code access with
the ``robust`` switches (see ``falcon_core.presets`` for the named sets and what each changes).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

from falcon_core.coding import index_tuple
from falcon_core.errors import ParameterError, check_choice, check_int, check_range, fail

TERMINALS = ("direct", "bootstrap", "absorbing")
REWARD_MAPPINGS = ("range", "discounted")
TIMEOUTS = ("terminal", "bootstrap")
BOUNDS = ("upper", "both", "none")
SWITCHES = ("learn_reward_choice", "lookup_vigilance", "lookup_containment")
#: switches retired (measured and lost in version 0.3; used by no preset, study or result in version 0.4), each with
#: the only value an agent file of an earlier version may hold and the version that removed it
RETIRED = {
    "verify_tracking": (True, "0.3"),
    "selection_q_floor": (None, "0.3"),
    "action_learning": ("widen", "0.3"),
    "explore_spread": (None, "0.3"),
    "blend_margin": (None, "0.3"),
    "td_rule": ("q", "0.4"),
    "perfect_mismatch": (False, "0.4"),
}


def reward_range_pair(name: str, value: object) -> tuple[float, float]:
    """``value`` as (low, high): two finite numbers, low < high, or the error naming ``name``."""
    allowed = "(low, high): two finite numbers with low < high, e.g. (-1, 0)"
    try:
        low, high = (float(v) for v in value)  # type: ignore[union-attr]
    except (TypeError, ValueError):
        raise fail(name, value, allowed) from None
    if not (math.isfinite(low) and math.isfinite(high) and low < high):
        raise fail(name, value, allowed)
    return low, high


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
    """Every setting of a TD-FALCON agent; checked on construction (unknown names are refused by ``build``)."""

    alpha: tuple = (0.1, 0.001, 0.001)  # choice parameters (state, action, reward), > 0
    beta: tuple = (1.0, 1.0, 1.0)  # learning rates, in [0, 1]
    gamma: tuple = (1 / 3, 1 / 3, 1 / 3)  # choice contributions, >= 0, not all zero
    rho: tuple = (0.25, 0.2, 0.75)  # baseline vigilances, in [0, 1]
    learning_rate: float = 0.5  # TD learning rate alpha of the Q update, in [0, 1]
    discount: float = 0.9  # TD discount gamma, in [0, 1]
    initial_q: float = 0.5  # Q of a state-action pair nothing is known about, in [0, 1]
    reward_range: tuple | None = None  # (low, high): the range the world's rewards lie in, low < high; each is
    #   learned as (r - low) / (high - low) and one outside is refused; None: rewards lie in [0, 1] as they are
    reward_mapping: str = "range"  # "range" (the map above) or "discounted" (that map times 1 - discount: a reward
    #   given at every step, such as a survival task's, then keeps the discounted return, and Q, inside [0, 1])
    bound: str = "upper"  # the Q update: "upper" Q + a TD (1 - Q) (the paper's bounded rule), "both" (that for
    #   TD >= 0, Q + a TD Q for TD < 0: a high Q can fall), "none" Q + a TD; each clipped to [0, 1]
    timeout: str = "terminal"  # a truncated step (a time limit): "terminal" (learned as an end of the episode,
    #   the paper's failure) or "bootstrap" (a TD step from the next state: a time limit is not a state)
    terminal: str = "direct"  # at a terminal step: "direct" (Q := the reward), "bootstrap" (TD step with
    #   max Q(s') := the reward: 1 at a goal) or "absorbing" (TD step with max Q(s') := 0)
    learn_reward_choice: bool = True  # reward channel in the choice of the node to learn into
    lookup_vigilance: bool = True  # state and action vigilance in Q look-ups
    complement_state: Any = "all"  # raw state entries to complement-code: "all", "none" or indices
    verify_margin: float | None = None  # DA: reject a candidate whose proposed action's looked-up Q is below
    #   its own Q minus this, >= 0; None: no verification (the default: it aliases, see docs/explanation/method.md)
    lookup_containment: bool = False  # Q(s, a) look-ups read only nodes whose state box holds s by ``containment``
    containment: float | None = 0.95  # DA: only nodes whose state box holds the input by this much compete,
    #   in [0, 1]; None: every node competes
    q_window: tuple | None = (-0.10, 0.20)  # (low, high): a node learns a target only within this of its Q
    rule_hold: float | None = None  # DA: an inserted rule's node holds while its Q >= this, in [0, 1]: a held
    #   winner is exploited even at an exploring step, and learns only states its box contains (it never widens);
    #   once its Q falls below this it is released for good; None: inserted nodes are ordinary nodes
    loop_break: int | None = None  # discrete actions: a decision that would repeat a run of this many consecutive
    #   (state, action) pairs already taken in the episode takes a random other valid action instead, >= 1;
    #   None: no memory of the episode (see falcon_core.loops)
    explore_lattice: int | None = None  # continuous actions: random actions take one of this many evenly spaced
    #   values (0 to 1) in every entry, >= 2; None: uniform in [0, 1]
    epsilon_start: float = 0.5  # first exploration rate, in [0, 1]
    epsilon_decay: float = 0.0005  # fall of the exploration rate per trial, >= 0
    epsilon_floor: float = 0.005  # lowest exploration rate, in [0, epsilon_start]
    exploration_fraction: float | None = 0.33  # where the run's budget is known (the lab's trials, learn's
    #   total_timesteps, plan_exploration): epsilon falls from epsilon_start to epsilon_floor over this fraction of
    #   it, in (0, 1]; None: by epsilon_decay per trial whatever the budget (the paper's schedule)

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
        check_choice("terminal", self.terminal, TERMINALS)
        check_choice("reward_mapping", self.reward_mapping, REWARD_MAPPINGS)
        if self.reward_range is not None:
            set_(self, "reward_range", reward_range_pair("reward_range", self.reward_range))
        check_choice("timeout", self.timeout, TIMEOUTS)
        check_choice("bound", self.bound, BOUNDS)
        if self.explore_lattice is not None:
            set_(self, "explore_lattice", check_int("explore_lattice", self.explore_lattice, 2, 1_000_000))
        if self.loop_break is not None:
            set_(self, "loop_break", check_int("loop_break", self.loop_break, 1, 1000))
        for name in SWITCHES:
            value = getattr(self, name)
            if not isinstance(value, bool):
                raise ParameterError(f"{name}={value!r} is not allowed: expected True or False")
        if self.exploration_fraction is not None:
            fraction = check_range("exploration_fraction", self.exploration_fraction, 0.0, 1.0, low_open=True)
            set_(self, "exploration_fraction", fraction)
        for name in ("verify_margin", "containment", "rule_hold"):
            if getattr(self, name) is not None:
                set_(self, name, check_range(name, getattr(self, name), 0.0, 1.0))
        if self.q_window is not None:
            try:
                window = tuple(self.q_window)
            except TypeError:
                window = ()
            if len(window) != 2:
                raise ParameterError(f"q_window={self.q_window!r} is not allowed: expected (low, high) or None")
            low = check_range("q_window[low]", window[0], -1.0, 0.0)
            high = check_range("q_window[high]", window[1], 0.0, 1.0)
            set_(self, "q_window", (low, high))
        if not isinstance(self.complement_state, str) and self.complement_state is not None:
            set_(self, "complement_state", index_tuple("complement_state", self.complement_state))

    @classmethod
    def build(cls, preset: dict, overrides: dict) -> FalconParameters:
        """Merge a preset (differences from the defaults) with user overrides, refusing unknown names."""
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted((set(overrides) | set(preset)) - known)
        if unknown:
            raise ParameterError(f"unknown parameter {unknown[0]!r}: expected one of {', '.join(sorted(known))}")
        merged = {**preset, **overrides}
        if overrides.get("containment", 0.0) is None and "lookup_containment" not in overrides:
            merged.pop("lookup_containment", None)  # a preset's look-ups by containment follow it off
        if "epsilon_decay" in overrides and "exploration_fraction" not in overrides:
            merged["exploration_fraction"] = None  # a fall per trial given: the schedule is that
        return cls(**merged)

    def to_dict(self) -> dict:
        """Plain JSON-ready values of every field."""
        out = {}
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            out[f.name] = list(value) if isinstance(value, tuple) else value
        return out

    def planned(self, budget: int) -> FalconParameters:
        """These parameters with ``epsilon_decay`` fitted to a run of ``budget`` schedule steps (trials, or steps of
        ``learn(total_timesteps)``): epsilon reaches its floor after ``exploration_fraction`` of them; unchanged
        under the paper's per-trial schedule (``exploration_fraction=None``)."""
        if self.exploration_fraction is None:
            return self
        check_int("budget", budget, 1)
        decay = (self.epsilon_start - self.epsilon_floor) / (self.exploration_fraction * budget)
        return dataclasses.replace(self, epsilon_decay=decay)

    def check_mode(self, selection: str, continuous: bool) -> None:
        """Refuse a switch that would have no effect in this mode (action enumeration, continuous actions)."""
        direct_only = {"verify_margin": None, "containment": None, "rule_hold": None}
        if selection == "enumerate":
            for name, off in direct_only.items():
                if getattr(self, name) != off:
                    raise ParameterError(
                        f"{name}={getattr(self, name)!r} has no effect with selection='enumerate' (it acts on the "
                        f"direct-access search): set {name}=None, or use selection='direct'"
                    )
        if continuous and self.loop_break is not None:
            raise ParameterError(
                f"loop_break={self.loop_break!r} is not allowed with continuous actions: a repeated action is an exact "
                "discrete one; leave it unset"
            )
        if not continuous and self.explore_lattice is not None:
            raise ParameterError(
                f"explore_lattice={self.explore_lattice!r} has no effect with discrete actions: leave it unset"
            )
        if self.lookup_containment and self.containment is None:
            raise ParameterError("lookup_containment=True is not allowed here: it needs containment set")


#: every parameter's name, in the order of the fields
PARAMETER_NAMES = tuple(f.name for f in dataclasses.fields(FalconParameters))


class Preset:
    """The default of a ``TDFalcon`` parameter that is not given: the preset's value (else the library's)."""

    def __repr__(self) -> str:
        return "<the preset's>"


PRESET = Preset()


def upgrade_parameters(saved: dict) -> dict:
    """Parameters saved by earlier versions in today's names: version 0.1's two terminal settings became one,
    and a switch retired since is dropped when it holds the only value it may now have (refused otherwise)."""
    params = dict(saved)
    for name, (only, removed) in RETIRED.items():
        if name in params:
            value = params.pop(name)
            if value != only:
                earlier = f"0.{int(removed.split('.')[1]) - 1}"
                raise ParameterError(
                    f"{name}={value!r}: this agent was saved with a switch that version {removed} removed (retired): "
                    f"install version {earlier} to load it"
                )
    if "bounded" in params:
        params["bound"] = "upper" if params.pop("bounded") else "none"
    rule, value = params.pop("terminal_rule", None), params.pop("terminal_value", None)
    if rule is not None or value is not None:
        params["terminal"] = "direct" if rule == "direct" else ("absorbing" if value == "zero" else "bootstrap")
    for dead in ("selection_reward_vigilance", "q_readout"):
        params.pop(dead, None)
    return params
