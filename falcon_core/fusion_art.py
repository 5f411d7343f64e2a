"""Fusion ART: a self-organizing network of nodes over several input channels (docs/explanation/method.md, section 1).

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
from falcon_core.equations import first_resonant
from falcon_core.errors import ParameterError, check_int, check_memory, check_range, check_unit_vector
from falcon_core.node_arrays import HELD, RELEASED, NodeArrays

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


class FusionART:
    """A multi-channel fusion ART network: choice, resonance search with match tracking, learning.

    Channel 0 is the one whose vigilance match tracking raises (the state channel in
    TD-FALCON). ``resonate`` is the whole presentation for a general user; the lower-level
    methods (``code``, ``activation``, ``choice_of``, ``learn_node``) serve agents built on top.
    The arrays live in ``nodes``, which alone writes them: a ``NodeArrays``, or an object of the class
    ``arrays`` with its interface (the compiled kernel's); the network keeps its activation caches beside.
    """

    def __init__(
        self,
        channels: Sequence[Channel],
        capacity: int = _MIN_CAPACITY,
        arrays: type | None = None,
    ) -> None:
        if not channels:
            raise ParameterError("channels=[] is not allowed: expected at least one Channel")
        gammas = np.array([c.gamma for c in channels])
        if gammas.sum() <= 0.0:
            raise ParameterError(
                f"gamma={tuple(gammas.tolist())!r} is not allowed: expected non-negative values, not all zero"
            )
        self.channels = tuple(channels)
        self.nodes = (arrays or NodeArrays)(
            [c.field_dim for c in self.channels],
            [c.alpha for c in self.channels],
            [c.beta for c in self.channels],
            max(int(capacity), 2),
        )
        self._cache = [ActivationCache(c.field_dim, c.gamma, _CACHE_SLOTS, self.nodes.capacity) for c in self.channels]

    # ----------------------------------------------------------------- read-only views
    @property
    def n_nodes(self) -> int:
        """Number of committed nodes (the uncommitted node is not counted)."""
        return self.nodes.n

    @property
    def uncommitted(self) -> int:
        """Index of the uncommitted node, which is always the last row."""
        return self.nodes.n

    @property
    def capacity(self) -> int:
        """Rows allocated per channel (committed nodes, the uncommitted node and free rows)."""
        return self.nodes.capacity

    def weights(self, k: int) -> np.ndarray:
        """Read-only view of channel ``k``'s weights, one row a node, the uncommitted node last.

        Views are made on every call and never kept: growth replaces the arrays, so a kept view
        would go stale.
        """
        return self.nodes.weights(k)

    def norms(self, k: int) -> np.ndarray:
        """Read-only view of |w_j^k| for every node (kept up to date incrementally)."""
        return self.nodes.norms(k)

    def inverse_denominator(self, k: int) -> np.ndarray:
        """Read-only view of 1 / (alpha_k + |w_j^k|) for every node, the factor of the choice function."""
        return self.nodes.inverses(k)

    def one_hot_term(self, k: int, i: int) -> np.ndarray:
        """Channel k's choice term of the one-hot input e_i for every node: gamma_k w_j^k[i] / (alpha_k + |w_j^k|)."""
        return (self.weights(k)[:, i] * self.inverse_denominator(k)) * self.channels[k].gamma

    @property
    def wins(self) -> np.ndarray:
        """Read-only view of how many decisions each committed node has won (the choosing agent counts them)."""
        return self.nodes.wins()

    def count_win(self, j: int) -> None:
        """Record that committed node ``j`` won a decision."""
        self.nodes.count_win(j)

    def set_wins(self, counts: Sequence[int]) -> None:
        """Set the win counts back to ``counts``, one per committed node (after decisions that should not count)."""
        self.nodes.set_wins(counts)

    @property
    def held(self) -> np.ndarray:
        """Which committed nodes hold knowledge given from outside, still trusted by the agent that uses it."""
        return self.nodes.marks() == HELD

    @property
    def given(self) -> np.ndarray:
        """Which committed nodes came from outside, held or released."""
        return self.nodes.marks() != 0

    def hold(self, nodes: Sequence[int]) -> None:
        """Mark committed ``nodes`` as holding given knowledge."""
        self.nodes.mark(nodes, HELD)

    def release(self, nodes: Sequence[int]) -> None:
        """``nodes`` no longer hold: still given (``given``), no longer trusted (``held``), for good."""
        self.nodes.mark(nodes, RELEASED)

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
        cache = self._current(k)
        key = coded.tobytes()
        slot = cache.find(key)
        if slot < 0:
            slot = cache.fill(key, coded, self.weights(k), self.norms(k), self.inverse_denominator(k))
        n = self.nodes.n + 1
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
        total = np.zeros(self.nodes.n + 1)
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
        j = self.search(coded)
        return self.learn_node(coded, j) if learn else j

    def search(self, coded: Sequence[np.ndarray]) -> int:
        """Choice over every channel, vigilance on every channel, match tracking on channel 0."""
        other_ok = np.ones(self.nodes.n + 1, dtype=bool)
        for k in range(1, len(self.channels)):
            other_ok &= self.match(k, coded[k]) >= self.channels[k].rho
        other_ok[self.nodes.n] = True
        return first_resonant(self.choice_of(coded), self.match(0, coded[0]), other_ok, self.channels[0].rho)

    # ----------------------------------------------------------------- learning
    def learn_node(self, coded: Sequence[np.ndarray], j: int) -> int:
        """Learn the coded input into node ``j`` (eq 4); committing the uncommitted node grows the net."""
        for k in range(len(self.channels)):
            self._current(k)
        if j == self.nodes.n:
            self.nodes.commit(coded)
            self._patch(j)
            self._patch(j + 1)
        else:
            self.nodes.learn(j, coded)
            self._patch(j)
        return j

    def assign(self, k: int, j: int, x: np.ndarray) -> None:
        """Set committed node j's channel-k weights to the coded input ``x`` (a learning rule of the caller's)."""
        for channel in range(len(self.channels)):
            self._current(channel)
        self.nodes.assign(k, j, x)
        self._patch(j)

    def set_weights(self, weights: Sequence[np.ndarray], wins: Sequence[int] | None = None) -> None:
        """Replace the whole network by ``weights`` (one array a channel, uncommitted row last) and
        its win counts by ``wins`` (one per committed node; zeros when not given); no node is held."""
        self.nodes.replace([np.asarray(w, dtype=np.float64) for w in weights], wins)

    def _current(self, k: int) -> ActivationCache:
        """Channel k's activation cache, emptied when the arrays changed other than through ``_patch``."""
        cache = self._cache[k]
        if cache.version != self.nodes.version:  # growth, too, moves the version
            if cache.capacity != self.nodes.capacity:
                cache.grow(self.nodes.capacity)
            cache.clear()
            cache.version = self.nodes.version
        return cache

    def _patch(self, j: int) -> None:
        """Patch node j's entry in every activation cache after a change made here: they stay valid."""
        uncommitted = j == self.nodes.n
        for k, cache in enumerate(self._cache):
            if cache.capacity != self.nodes.capacity:  # grown with the arrays, the cached activations still valid
                cache.grow(self.nodes.capacity)
            cache.patch(j, *self.nodes.node(k, j), uncommitted)
            cache.version = self.nodes.version


class Activation(NamedTuple):
    """Per-node activation of one presented input (views, valid until the network changes)."""

    overlap: np.ndarray  # |x ^ w_j|
    term: np.ndarray  # gamma |x ^ w_j| / (alpha + |w_j|)
    match: np.ndarray  # |x ^ w_j| / |x|, 1 for the uncommitted node
    fit: np.ndarray  # |x ^ w_j| / |w_j|: 1 when node j's box contains x


def _unit_values(values: list[float]) -> bool:
    """True when every value is a finite number in [0, 1] (the fast check of small inputs)."""
    total = sum(values)
    return total == total and total != float("inf") and min(values) >= 0.0 and max(values) <= 1.0
