"""Fusion ART: a self-organizing network of nodes over several input channels (docs/method.md, section 1).

Every node's weights live in one contiguous array per channel, grown by doubling, so the
choice and match functions are one vectorised pass over the nodes. Row ``n_nodes`` is the
uncommitted node (all ones), which always exists and always takes part in competition.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from falcon_core.activation_cache import ActivationCache
from falcon_core.coding import resolve_indices
from falcon_core.errors import ParameterError, check_int, check_memory, check_range, check_unit_vector

HELD, RELEASED = 1, 2  # the marks of a node given from outside (0: a node of the network's own)
MATCH_TRACKING_STEP = 0.001  # how far above the failed node's state match the vigilance is raised
_CACHE_SLOTS = 4  # cached inputs per channel: current and next state, constant query inputs
_MIN_CAPACITY = 64  # rows a new network allocates per channel


@dataclass(frozen=True)
class Channel:
    """One input field of a fusion ART network and its parameters."""

    dim: int  # length of the raw input (before complement coding), >= 1
    alpha: float = 0.1  # choice parameter, > 0
    beta: float = 1.0  # learning rate, in [0, 1]
    gamma: float = 1.0  # contribution to the choice function, >= 0
    rho: float = 0.0  # baseline vigilance, in [0, 1]
    complement: object = False  # complement-code: True/"all", False/"none", or raw indices
    indices: np.ndarray = field(init=False, repr=False, compare=False)
    index_list: list = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        check_int("dim", self.dim, 1)
        check_channel_size("dim", self.dim)
        check_range("alpha", self.alpha, 0.0, low_open=True)
        check_range("beta", self.beta, 0.0, 1.0)
        check_range("gamma", self.gamma, 0.0)
        check_range("rho", self.rho, 0.0, 1.0)
        object.__setattr__(self, "indices", resolve_indices(self.complement, self.dim, "complement"))
        object.__setattr__(self, "index_list", self.indices.tolist())

    @property
    def field_dim(self) -> int:
        """Length of the coded input this channel presents to the network."""
        return self.dim + int(self.indices.size)


def check_channel_size(name: str, dim: int) -> None:
    """Refuse a channel of ``dim`` raw inputs whose arrays (weights, complement coded, and caches) would not fit
    in memory, naming the caller's parameter ``name``."""
    check_memory(name, dim, 8 * 2 * dim * (_MIN_CAPACITY + _CACHE_SLOTS))


def first_resonant(
    choice: np.ndarray,
    state_match: np.ndarray,
    other_ok: np.ndarray,
    rho: float,
    perfect_mismatch: bool = False,
) -> tuple[int, bool]:
    """Run the match-tracking search without a loop: return the winner and whether it overwrites.

    Candidates are taken in decreasing order of ``choice`` (ties: lowest index). A candidate
    resonates when ``state_match >= rho_eff`` and ``other_ok``; each reset raises the state
    vigilance to its state match plus ``MATCH_TRACKING_STEP`` (capped at 1), so the vigilance a
    candidate faces is a running maximum over the candidates before it. With
    ``perfect_mismatch``, a reset candidate whose state match is exactly 1 ends the search.
    """
    top = int(np.argmax(choice))
    if other_ok[top] and state_match[top] >= rho:
        return top, False
    if perfect_mismatch and state_match[top] == 1.0:
        return top, True
    order = np.argsort(-choice, kind="stable")
    matches = state_match[order]
    vigilance = np.empty_like(matches)
    vigilance[0] = rho
    np.maximum.accumulate(matches[:-1], out=vigilance[1:])
    vigilance[1:] += MATCH_TRACKING_STEP
    np.clip(vigilance, rho, 1.0, out=vigilance)
    passed = other_ok[order] & (matches >= vigilance)
    if perfect_mismatch:
        stop = passed | (matches == 1.0)
        first = int(np.argmax(stop))
        return int(order[first]), not bool(passed[first])
    return int(order[int(np.argmax(passed))]), False


class FusionART:
    """A multi-channel fusion ART network: choice, resonance search with match tracking, learning.

    Channel 0 is the one whose vigilance match tracking raises (the state channel in
    TD-FALCON). ``resonate`` is the whole presentation for a general user; the lower-level
    methods (``code``, ``overlap``, ``choice``, ``learn_node``) serve agents built on top.
    """

    def __init__(
        self,
        channels: Sequence[Channel],
        perfect_mismatch: bool = False,
        capacity: int = _MIN_CAPACITY,
    ) -> None:
        if not channels:
            raise ParameterError("channels=[] is not allowed: expected at least one Channel")
        gammas = np.array([c.gamma for c in channels])
        if gammas.sum() <= 0.0:
            raise ParameterError(
                f"gamma={tuple(gammas.tolist())!r} is not allowed: expected non-negative values, not all zero"
            )
        self.channels = tuple(channels)
        self.perfect_mismatch = bool(perfect_mismatch)
        self._n = 0
        self._capacity = max(int(capacity), 2)
        self._w = [np.ones((self._capacity, c.field_dim)) for c in self.channels]
        self._norm = [np.full(self._capacity, float(c.field_dim)) for c in self.channels]
        self._inv = [1.0 / (c.alpha + n) for c, n in zip(self.channels, self._norm)]
        self._cache = [ActivationCache(c.field_dim, c.gamma, _CACHE_SLOTS, self._capacity) for c in self.channels]
        self._wins = np.zeros(self._capacity, dtype=np.int64)
        self._held = np.zeros(self._capacity, dtype=np.uint8)
        self.version = 0  # incremented by every change of the weights and every swap of the arrays

    # ----------------------------------------------------------------- read-only views
    @property
    def n_nodes(self) -> int:
        """Number of committed nodes (the uncommitted node is not counted)."""
        return self._n

    @property
    def uncommitted(self) -> int:
        """Index of the uncommitted node, which is always the last row."""
        return self._n

    def weights(self, k: int) -> np.ndarray:
        """Read-only view of channel ``k``'s weights, one row a node, the uncommitted node last.

        Views are made on every call and never kept: growth replaces the arrays, so a kept view
        would go stale.
        """
        return _read_only(self._w[k][: self._n + 1])

    def norms(self, k: int) -> np.ndarray:
        """Read-only view of |w_j^k| for every node (kept up to date incrementally)."""
        return _read_only(self._norm[k][: self._n + 1])

    def inverse_denominator(self, k: int) -> np.ndarray:
        """Read-only view of 1 / (alpha_k + |w_j^k|) for every node, the factor of the choice function."""
        return _read_only(self._inv[k][: self._n + 1])

    def one_hot_term(self, k: int, i: int) -> np.ndarray:
        """Channel k's choice term of the one-hot input e_i for every node: gamma_k w_j^k[i] / (alpha_k + |w_j^k|)."""
        return (self._w[k][: self._n + 1, i] * self._inv[k][: self._n + 1]) * self.channels[k].gamma

    @property
    def wins(self) -> np.ndarray:
        """Read-only view of how many decisions each committed node has won (the choosing agent counts them)."""
        return _read_only(self._wins[: self._n])

    def count_win(self, j: int) -> None:
        """Record that committed node ``j`` won a decision."""
        self._wins[j] += 1

    def set_wins(self, counts: Sequence[int]) -> None:
        """Set the win counts back to ``counts``, one per committed node (after decisions that should not count)."""
        counts = np.asarray(counts, dtype=np.int64)
        if counts.shape != (self._n,):
            raise ParameterError(f"wins has {counts.size} counts, expected {self._n}: one per committed node")
        self._wins[: self._n] = counts

    @property
    def held(self) -> np.ndarray:
        """Which committed nodes hold knowledge given from outside, still trusted by the agent that uses it."""
        return self._held[: self._n] == HELD

    @property
    def given(self) -> np.ndarray:
        """Which committed nodes came from outside, held or released."""
        return self._held[: self._n] != 0

    def hold(self, nodes: Sequence[int]) -> None:
        """Mark committed ``nodes`` as holding given knowledge."""
        self._held[np.asarray(nodes, dtype=np.int64)] = HELD

    def release(self, nodes: Sequence[int]) -> None:
        """``nodes`` no longer hold: still given (``given``), no longer trusted (``held``), for good."""
        self._held[np.asarray(nodes, dtype=np.int64)] = RELEASED

    @property
    def capacity(self) -> int:
        """Rows allocated per channel (committed nodes, the uncommitted node and free rows)."""
        return self._capacity

    def storage(self) -> tuple[list[np.ndarray], list[np.ndarray], list[np.ndarray], np.ndarray, np.ndarray]:
        """The writable arrays behind the network (weights, norms, inverse denominators, wins, held; all rows).

        For a compiled kernel that learns in place; it must call ``committed`` after a commit and
        bump ``version`` after every change, and bind again whenever ``version`` moved without it.
        """
        return self._w, self._norm, self._inv, self._wins, self._held

    def reserve(self, rows: int) -> bool:
        """Make room for ``rows`` rows in every channel; True when the arrays were reallocated."""
        grown = False
        while self._capacity < rows:
            self._grow()
            grown = True
        return grown

    def committed(self, n: int) -> None:
        """Record that storage written in place now holds ``n`` committed nodes."""
        if not 0 <= n < self._capacity:
            raise ParameterError(f"n={n} committed nodes is not allowed: expected 0 to {self._capacity - 1}")
        self._n = n

    # ----------------------------------------------------------------- coding and activation
    def code(self, k: int, x: object, name: str = "input") -> np.ndarray:
        """Validate the raw input of channel ``k`` and return it complement-coded as configured."""
        channel = self.channels[k]
        values = x.tolist() if isinstance(x, np.ndarray) and x.ndim == 1 and x.dtype.kind == "f" else None
        if values is None or len(values) != channel.dim or not _unit_values(values):
            values = check_unit_vector(name, x, channel.dim).tolist()
        return self.complement_code(k, values)

    def complement_code(self, k: int, values: list[float]) -> np.ndarray:
        """The coded input of channel ``k`` for raw values already checked: x, then 1 - x at its indices."""
        channel = self.channels[k]
        if channel.indices.size:
            values = [*values, *(1.0 - values[i] for i in channel.index_list)]
        return np.array(values, dtype=np.float64)

    def activation(self, k: int, coded: np.ndarray) -> Activation:
        """Every node's overlap, choice term, match and containment for a coded input (cached)."""
        cache = self._cache[k]
        if cache.version != self.version:
            cache.clear()
            cache.version = self.version
        key = coded.tobytes()
        slot = cache.find(key)
        if slot < 0:
            slot = cache.fill(key, coded, self.weights(k), self.norms(k), self.inverse_denominator(k))
        n = self._n + 1
        return Activation(cache.overlap[slot, :n], cache.term[slot, :n], cache.match[slot, :n], cache.fit[slot, :n])

    def overlap(self, k: int, coded: np.ndarray) -> np.ndarray:
        """|x ^ w_j| for every node, for a coded input of channel ``k``."""
        return self.activation(k, coded).overlap

    def term(self, k: int, coded: np.ndarray) -> np.ndarray:
        """gamma_k |x ^ w_j| / (alpha_k + |w_j|) for every node: channel k's share of the choice."""
        return self.activation(k, coded).term

    def match(self, k: int, coded: np.ndarray) -> np.ndarray:
        """The match m_j^k = |x ^ w_j| / |x| of every node (1 when |x| = 0, 1 for the uncommitted node)."""
        return self.activation(k, coded).match

    def choice_of(self, coded: Sequence[np.ndarray | None]) -> np.ndarray:
        """The choice function for coded inputs (None leaves a channel out), from the cached terms."""
        total = np.zeros(self._n + 1)
        for k, x in enumerate(coded):
            if x is not None and self.channels[k].gamma != 0.0:
                total += self.term(k, x)
        return total

    # ----------------------------------------------------------------- the whole presentation
    def resonate(self, inputs: Sequence[object], learn: bool = True) -> int:
        """Present one input per channel, search for resonance on every channel, optionally learn.

        Returns the index of the resonating node (after learning: the node that learned).
        """
        if len(inputs) != len(self.channels):
            raise ParameterError(
                f"inputs has {len(inputs)} channels, expected {len(self.channels)}: one input per channel"
            )
        coded = [self.code(k, x, f"inputs[{k}]") for k, x in enumerate(inputs)]
        j, overwrite = self.search(coded)
        return self.learn_node(coded, j, overwrite) if learn else j

    def search(self, coded: Sequence[np.ndarray]) -> tuple[int, bool]:
        """Choice over every channel, vigilance on every channel, match tracking on channel 0."""
        other_ok = np.ones(self._n + 1, dtype=bool)
        for k in range(1, len(self.channels)):
            other_ok &= self.match(k, coded[k]) >= self.channels[k].rho
        other_ok[self._n] = True
        return first_resonant(
            self.choice_of(coded), self.match(0, coded[0]), other_ok, self.channels[0].rho, self.perfect_mismatch
        )

    # ----------------------------------------------------------------- learning
    def learn_node(self, coded: Sequence[np.ndarray], j: int, overwrite: bool = False) -> int:
        """Learn the coded input into node ``j`` (eq 4); committing the uncommitted node grows the net.

        With ``overwrite`` a committed node's weights become the input (the perfect-mismatch rule).
        """
        for cache in self._cache:
            if cache.version != self.version:
                cache.clear()
        if j == self._n:
            for k in range(len(self.channels)):
                self._w[k][j] = coded[k]
            self._n += 1
            if self._n + 1 > self._capacity:
                self._grow()
            for k in range(len(self.channels)):
                self._w[k][self._n] = 1.0
            self._refresh(j)
            self._refresh(self._n)
            self._bump()
            return j
        for k, channel in enumerate(self.channels):
            row = self._w[k][j]
            if overwrite:
                row[:] = coded[k]
            elif channel.beta == 1.0:
                np.minimum(row, coded[k], out=row)
            elif channel.beta > 0.0:
                row[:] = (1.0 - channel.beta) * row + channel.beta * np.minimum(row, coded[k])
        self._refresh(j)
        self._bump()
        return j

    def assign(self, k: int, j: int, x: np.ndarray) -> None:
        """Set committed node j's channel-k weights to the coded input ``x`` (a learning rule of the caller's)."""
        self._w[k][j] = x
        self._refresh(j)
        self._bump()

    def set_weights(self, weights: Sequence[np.ndarray], wins: Sequence[int] | None = None) -> None:
        """Replace the whole network by ``weights`` (one array a channel, uncommitted row last) and
        its win counts by ``wins`` (one per committed node; zeros when not given); no node is held."""
        rows = {w.shape[0] for w in weights}
        if len(weights) != len(self.channels) or len(rows) != 1:
            raise ParameterError("weights must hold one array per channel, all with the same number of rows")
        n = rows.pop() - 1
        for k, (w, c) in enumerate(zip(weights, self.channels)):
            if w.ndim != 2 or w.shape[1] != c.field_dim:
                raise ParameterError(f"weights[{k}] has shape {w.shape}, expected (rows, {c.field_dim})")
        while self._capacity < n + 1:
            self._grow()
        self._n = n
        self._wins[:] = 0
        self._held[:] = 0
        self.set_wins(np.zeros(n, dtype=np.int64) if wins is None else wins)
        for k, w in enumerate(weights):
            self._w[k][: n + 1] = w
            self._w[k][n] = 1.0
        for cache in self._cache:
            cache.clear()
        for k, c in enumerate(self.channels):
            norm = self._w[k][: n + 1].sum(axis=1)
            self._norm[k][: n + 1] = norm
            self._inv[k][: n + 1] = 1.0 / (c.alpha + norm)
        self.version += 1

    def _grow(self) -> None:
        old = self._capacity
        self._capacity *= 2
        for k, c in enumerate(self.channels):
            w = np.ones((self._capacity, c.field_dim))
            w[:old] = self._w[k]
            self._w[k] = w
            norm = np.full(self._capacity, float(c.field_dim))
            norm[:old] = self._norm[k][:old]
            self._norm[k] = norm
            inv = 1.0 / (c.alpha + norm)
            inv[:old] = self._inv[k][:old]
            self._inv[k] = inv
            self._cache[k].grow(self._capacity)
        self._wins, self._held = (np.pad(a, (0, self._capacity - old)) for a in (self._wins, self._held))
        self.version += 1
        for cache in self._cache:  # the cached activations were grown with the arrays: still valid
            cache.version = self.version

    def _refresh(self, j: int) -> None:
        """Recompute node j's norms and scaled weights, and patch its entry in every activation cache."""
        for k, channel in enumerate(self.channels):
            row = self._w[k][j]
            norm = float(row.sum())
            inv = 1.0 / (channel.alpha + norm)
            self._norm[k][j] = norm
            self._inv[k][j] = inv
            self._cache[k].patch(j, row, norm, inv, j == self._n)

    def _bump(self) -> None:
        """A change made through ``learn_node``: the patched caches stay valid for the new version."""
        self.version += 1
        for cache in self._cache:
            cache.version = self.version


class Activation(NamedTuple):
    """Per-node activation of one presented input (views, valid until the network changes)."""

    overlap: np.ndarray  # |x ^ w_j|
    term: np.ndarray  # gamma |x ^ w_j| / (alpha + |w_j|)
    match: np.ndarray  # |x ^ w_j| / |x|, 1 for the uncommitted node
    fit: np.ndarray  # |x ^ w_j| / |w_j|: 1 when node j's box contains x


def _read_only(view: np.ndarray) -> np.ndarray:
    view.flags.writeable = False
    return view


def _unit_values(values: list[float]) -> bool:
    """True when every value is a finite number in [0, 1] (the fast check of small inputs)."""
    total = sum(values)
    return total == total and total != float("inf") and min(values) >= 0.0 and max(values) <= 1.0
