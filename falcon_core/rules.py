"""A TD-FALCON network read as IF-THEN rules, and rules written into a network as committed nodes.

Each committed node is a box over the state (an interval per raw feature, complement coding
undone), an action (a discrete action, or a box over the action vector) and a Q value. A
rule holds the exact intervals of its node, so inserting the rules read from a network
rebuilds its weights; its text leaves out every feature whose interval is the whole [0, 1].

Feature names of the form ``group=value`` mark one-hot categories (for example
``bearing=ahead``): the text then reads ``bearing in {ahead, ahead-right}``.
"""

from __future__ import annotations

import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from falcon_core.errors import ParameterError, fail

Interval = tuple[float, float]


@dataclass(frozen=True)
class Rule:
    """IF every state feature lies in its interval THEN the action, with its Q and how often it won."""

    intervals: tuple[Interval, ...]  # (low, high) per raw state feature, in feature order
    action: int | tuple[Interval, ...]  # a discrete action, or (low, high) per continuous action dimension
    q: float  # the node's Q read-out (the low end of its reward box), in [0, 1]
    wins: int = 0  # how often the node won a greedy decision
    feature_names: tuple[str, ...] = ()
    action_names: tuple[str, ...] = ()
    feature_ranges: tuple[Interval, ...] = ()  # the values each feature can take (default [0, 1]): bounds at or
    #   beyond them say nothing and are left out of the text
    q_high: float | None = None  # the high end of the node's reward box (None: q, a rule's single value)

    def conditions(self) -> list[str]:
        """The text of every condition narrower than its feature's range, categories grouped."""
        names = self.feature_names or tuple(f"x[{i}]" for i in range(len(self.intervals)))
        ranges = self.feature_ranges or ((0.0, 1.0),) * len(self.intervals)
        out, groups = [], {}
        for name, (low, high), (least, most) in zip(names, self.intervals, ranges):
            group, sep, value = name.partition("=")
            if sep:
                groups.setdefault(group, []).append((value, low, high))
            elif low > least or high < most:
                out.append(_interval_text(name, low if low > least else 0.0, high if high < most else 1.0))
        for group, members in groups.items():
            allowed = [value for value, low, high in members if high >= 1.0]
            required = [value for value, low, high in members if low > 0.0]
            if required:
                allowed = required
            if len(allowed) < len(members):
                out.append(f"{group} in {{{', '.join(allowed)}}}" if allowed else f"no {group}")
        return out

    def action_text(self) -> str:
        """The rule's action in words: its name, or each continuous entry's range."""
        if isinstance(self.action, tuple):
            names = self.action_names or tuple(f"a[{i}]" for i in range(len(self.action)))
            return ", ".join(f"{n} in [{lo:.2f}, {hi:.2f}]" for n, (lo, hi) in zip(names, self.action))
        return self.action_names[self.action] if self.action_names else f"action {self.action}"

    def __str__(self) -> str:
        conditions = self.conditions()
        head = "IF " + " AND ".join(conditions) if conditions else "ALWAYS"
        return f"{head} THEN {self.action_text()} (Q {self.q:.2f}, won {self.wins:,} times)"


def _interval_text(name: str, low: float, high: float) -> str:
    if low <= 0.0:
        return f"{name} <= {high:.2g}"
    if high >= 1.0:
        return f"{name} >= {low:.2g}"
    return f"{low:.2g} <= {name} <= {high:.2g}"


def node_rules(
    weights: Sequence[np.ndarray],
    state_dim: int,
    complement: np.ndarray,
    action_dim: int | None,
    wins: np.ndarray,
    feature_names: Sequence[str] = (),
    action_names: Sequence[str] = (),
    feature_ranges: Sequence[Interval] = (),
) -> list[Rule]:
    """One rule per committed node of a TD-FALCON network (the uncommitted last row left out)."""
    w1, w2, w3 = weights
    if feature_names and len(feature_names) != state_dim:
        raise fail("feature_names", list(feature_names), f"{state_dim} names, one per state value")
    width = w2.shape[1] if action_dim is None else action_dim
    if action_names and len(action_names) != width:
        raise fail("action_names", list(action_names), f"{width} names")
    position = {int(i): state_dim + k for k, i in enumerate(complement)}
    rules = []
    for j in range(w1.shape[0] - 1):
        intervals = tuple(
            (float(w1[j, i]), float(1.0 - w1[j, position[i]]) if i in position else 1.0) for i in range(state_dim)
        )
        if action_dim is None:
            action: int | tuple[Interval, ...] = int(np.argmax(w2[j]))
        else:
            action = tuple((float(w2[j, i]), float(1.0 - w2[j, action_dim + i])) for i in range(action_dim))
        names, ranges, high = tuple(feature_names), tuple(feature_ranges), float(1.0 - w3[j, 1])
        rules.append(Rule(intervals, action, float(w3[j, 0]), int(wins[j]), names, tuple(action_names), ranges, high))
    return rules


def rule_weights(rule: Rule, state_dim: int, complement: np.ndarray, n_actions: int | None, action_dim: int | None):
    """The three weight rows of the node a rule stands for (the inverse of ``node_rules``)."""
    w1 = np.empty(state_dim + len(complement))
    w1[:state_dim] = [low for low, _ in rule.intervals]
    for k, i in enumerate(complement):
        w1[state_dim + k] = 1.0 - rule.intervals[int(i)][1]
    if action_dim is None:
        w2 = np.zeros(n_actions)
        w2[int(rule.action)] = 1.0
    else:
        w2 = np.array([lo for lo, _ in rule.action] + [1.0 - hi for _, hi in rule.action])
    return w1, w2, np.array([rule.q, 1.0 - (rule.q if rule.q_high is None else rule.q_high)])


def rules_weights(
    rules: Sequence[Rule], state_dim: int, complement: np.ndarray, n_actions: int | None, action_dim: int | None
) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """The weight rows of the nodes ``rules`` stand for, every rule checked first (the error names the first
    that no node of this network could hold)."""
    for index, rule in enumerate(rules, start=1):
        if (action_dim is not None) != isinstance(rule.action, tuple):
            raise ParameterError(f"rule {index}: its action does not fit this agent's action channel")
        check_rule(rule, index, state_dim, complement, n_actions)
    return [rule_weights(rule, state_dim, complement, n_actions, action_dim) for rule in rules]


def rule_fates(inserted: Mapping[int, Sequence[np.ndarray]], weights: Sequence[np.ndarray], wins: np.ndarray):
    """What learning did to each inserted rule (node -> its weights when inserted), in insertion order.

    "abandoned": its node never won a greedy decision; "unchanged": it won and its weights
    are those it was inserted with; "refined": it won and learning moved its weights.
    """
    fates = []
    for node, rows in inserted.items():
        if wins[node] == 0:
            fate = "abandoned"
        elif all(np.array_equal(w[node], row) for w, row in zip(weights, rows)):
            fate = "unchanged"
        else:
            fate = "refined"
        fates.append((node, fate))
    return fates


def check_rule(rule: Rule, index: int, state_dim: int, complement: np.ndarray, n_actions: int | None) -> None:
    """Refuse a rule that no node of this network can hold, naming the rule and the field."""
    where = f"rule {index}"
    if len(rule.intervals) != state_dim:
        raise ParameterError(f"{where}: {len(rule.intervals)} state intervals, expected {state_dim}")
    coded = {int(i) for i in complement}
    for i, (low, high) in enumerate(rule.intervals):
        name = rule.feature_names[i] if rule.feature_names else f"x[{i}]"
        if not (0.0 <= low <= high <= 1.0):
            raise ParameterError(f"{where}: {name} interval [{low}, {high}] is empty or outside [0, 1]")
        if high < 1.0 and i not in coded:
            raise ParameterError(
                f"{where}: {name} <= {high} needs that feature complement-coded (only a lower bound can be held): "
                f"the agent's complement_state leaves out state index {i}; pass complement_state='all', or "
                "indices that include it"
            )
    if not (isinstance(rule.q, (int, float)) and 0.0 <= rule.q <= 1.0):
        raise ParameterError(f"{where}: q={rule.q!r} is not allowed: expected a number in [0, 1]")
    if n_actions is not None and not (isinstance(rule.action, (int, np.integer)) and 0 <= rule.action < n_actions):
        raise ParameterError(f"{where}: action {rule.action!r} is not allowed: expected one of {n_actions} actions")


def parse_rules(data: Mapping, feature_names: Sequence[str], action_names: Sequence[str]) -> list[Rule]:
    """Rules from the TOML form: ``[[rule]]`` tables with ``if`` (feature -> [low, high], or a category group ->
    [allowed values]), ``then`` (an action name) and ``q``. Every rule is checked before any is returned."""
    unknown = sorted(set(data) - {"rule"})
    if unknown:
        raise ParameterError(f"unknown key {unknown[0]!r} in the rules: expected [[rule]] tables")
    tables = data.get("rule", [])
    if not isinstance(tables, list) or not tables:
        raise ParameterError("the rules hold no [[rule]] table")
    index = {name: i for i, name in enumerate(feature_names)}
    groups: dict[str, dict[str, int]] = {}
    for i, name in enumerate(feature_names):
        group, sep, value = name.partition("=")
        if sep:
            groups.setdefault(group, {})[value] = i
    rules = []
    for number, table in enumerate(tables, start=1):
        where = f"rule {number}"
        if not isinstance(table, Mapping):
            raise ParameterError(f"{where}: expected a table with if, then and q")
        extra = sorted(set(table) - {"if", "then", "q"})
        if extra:
            raise ParameterError(f"{where}: unknown key {extra[0]!r}: expected if, then and q")
        intervals = [(0.0, 1.0)] * len(feature_names)
        conditions = table.get("if", {})
        if not isinstance(conditions, Mapping):
            raise ParameterError(f"{where}: 'if' must be a table of feature = [low, high]")
        for name, value in conditions.items():
            if name in groups:
                allowed = value if isinstance(value, list) else [value]
                bad = [v for v in allowed if v not in groups[name]]
                if bad or not allowed:
                    raise ParameterError(
                        f"{where}: {name} value {bad[0] if bad else '(none)'!r} is not allowed: expected some of "
                        + ", ".join(groups[name])
                    )
                for member, i in groups[name].items():
                    intervals[i] = (1.0, 1.0) if allowed == [member] else (0.0, 1.0 if member in allowed else 0.0)
            elif name in index:
                if not (
                    isinstance(value, list) and len(value) == 2 and all(isinstance(v, (int, float)) for v in value)
                ):
                    raise ParameterError(f"{where}: {name} = {value!r} is not allowed: expected [low, high]")
                intervals[index[name]] = (float(value[0]), float(value[1]))
            else:
                choices = ", ".join([*groups, *(n for n in feature_names if "=" not in n)])
                raise ParameterError(f"{where}: unknown feature {name!r}: expected one of {choices}")
        then = table.get("then")
        if then not in action_names:
            raise ParameterError(f"{where}: then = {then!r} is not allowed: expected one of {', '.join(action_names)}")
        q = table.get("q", 0.9)
        if isinstance(q, bool) or not isinstance(q, (int, float)) or not 0.0 <= q <= 1.0:
            raise ParameterError(f"{where}: q = {q!r} is not allowed: expected a number in [0, 1]")
        for name, (low, high) in zip(feature_names, intervals):
            if not 0.0 <= low <= high <= 1.0:
                raise ParameterError(f"{where}: {name} interval [{low}, {high}] is empty or outside [0, 1]")
        rules.append(
            Rule(tuple(intervals), action_names.index(then), float(q), 0, tuple(feature_names), tuple(action_names))
        )
    return rules


def load_rules(path: str | Path, feature_names: Sequence[str], action_names: Sequence[str]) -> list[Rule]:
    """Rules from a TOML file (see ``parse_rules``); a file with one bad rule gives its error and no rule."""
    try:
        with open(path, "rb") as handle:
            data = tomllib.load(handle)
    except FileNotFoundError:
        raise ParameterError(f"rules={str(path)!r}: no such file") from None
    except tomllib.TOMLDecodeError as error:
        raise ParameterError(f"rules={str(path)!r}: not valid TOML ({error})") from None
    return parse_rules(data, feature_names, action_names)
