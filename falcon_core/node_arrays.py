"""The arrays of a fusion ART network's nodes, and the only code that writes them (NumPy).

One weight array per channel holds a row a node: the committed nodes, then the uncommitted
node (all ones), then free rows; growth doubles the rows. Beside them: each row's norm |w_j|
and the inverse denominator 1 / (alpha + |w_j|) of the choice function, each committed node's
win count and its mark (0: the network's own; ``HELD`` or ``RELEASED``: given from outside).
``falcon_core._node_arrays`` is the same owner compiled, with C-level calls for the kernel; the
lockstep tests hold the two to the same arrays.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from falcon_core.equations import learned_row
from falcon_core.errors import ParameterError

HELD, RELEASED = 1, 2  # the marks of a node given from outside (0: a node of the network's own)


class NodeArrays:
    """Weights, norms, inverse denominators, win counts and marks of the nodes of one network.

    ``dims``, ``alphas`` and ``betas`` are each channel's coded width, choice parameter and
    learning rate. Reads are read-only views (made on every call: growth replaces the arrays);
    every write is one of the methods below. ``version`` counts the changes of the weights and
    the swaps of the arrays, so a cache of activations knows when it went stale.
    """

    def __init__(self, dims: Sequence[int], alphas: Sequence[float], betas: Sequence[float], capacity: int) -> None:
        self.dims = tuple(int(d) for d in dims)
        self.alphas = tuple(float(a) for a in alphas)
        self.betas = tuple(float(b) for b in betas)
        self.n = 0  # committed nodes; row n is the uncommitted node
        self.capacity = max(int(capacity), 2)
        self.version = 0
        self._w = [np.ones((self.capacity, d)) for d in self.dims]
        self._norm = [np.full(self.capacity, float(d)) for d in self.dims]
        self._inv = [1.0 / (a + norm) for a, norm in zip(self.alphas, self._norm)]
        self._wins = np.zeros(self.capacity, dtype=np.int64)
        self._marks = np.zeros(self.capacity, dtype=np.uint8)

    # ----------------------------------------------------------------- reads
    def weights(self, k: int) -> np.ndarray:
        """Channel ``k``'s weights, one row a node, the uncommitted node last (read-only)."""
        return _read_only(self._w[k][: self.n + 1])

    def norms(self, k: int) -> np.ndarray:
        """|w_j^k| of every node (read-only)."""
        return _read_only(self._norm[k][: self.n + 1])

    def inverses(self, k: int) -> np.ndarray:
        """1 / (alpha_k + |w_j^k|) of every node (read-only)."""
        return _read_only(self._inv[k][: self.n + 1])

    def node(self, k: int, j: int) -> tuple[np.ndarray, float, float]:
        """Node ``j``'s channel-``k`` row (read-only), its norm and its inverse denominator."""
        return _read_only(self._w[k][j]), float(self._norm[k][j]), float(self._inv[k][j])

    def wins(self) -> np.ndarray:
        """How many decisions each committed node has won (read-only)."""
        return _read_only(self._wins[: self.n])

    def marks(self) -> np.ndarray:
        """Each committed node's mark: 0, ``HELD`` or ``RELEASED`` (read-only)."""
        return _read_only(self._marks[: self.n])

    # ----------------------------------------------------------------- writes
    def commit(self, inputs: Sequence[np.ndarray]) -> int:
        """The uncommitted node takes the coded inputs (one a channel) and a new uncommitted node follows; its index."""
        j = self.n
        self._check(inputs)
        self.reserve(j + 2)
        for k, x in enumerate(inputs):
            self._w[k][j] = x
            self._w[k][j + 1] = 1.0
        self.n = j + 1
        self._refresh(j)
        self._refresh(j + 1)
        self.version += 1
        return j

    def learn(self, j: int, inputs: Sequence[np.ndarray]) -> None:
        """Committed node ``j`` learns the coded inputs (eq 4, each channel at its own rate)."""
        self._check(inputs, j)
        for k, x in enumerate(inputs):
            learned_row(self._w[k][j], x, self.betas[k], out=self._w[k][j])
        self._refresh(j)
        self.version += 1

    def assign(self, k: int, j: int, row: np.ndarray) -> None:
        """Committed node ``j``'s channel-``k`` weights become ``row`` (a learning rule of the caller's)."""
        self._committed(j)
        self._w[k][j] = row
        self._refresh(j)
        self.version += 1

    def mark(self, nodes: Sequence[int], value: int) -> None:
        """Mark committed ``nodes`` with ``value`` (0, ``HELD`` or ``RELEASED``)."""
        nodes = np.asarray(nodes, dtype=np.int64).ravel()
        for j in nodes[(nodes < 0) | (nodes >= self.n)][:1]:
            self._committed(int(j))
        self._marks[nodes] = value

    def count_win(self, j: int) -> None:
        """Committed node ``j`` won a decision."""
        self._committed(j)
        self._wins[j] += 1

    def set_wins(self, counts: Sequence[int]) -> None:
        """The win counts become ``counts``, one per committed node."""
        counts = np.asarray(counts, dtype=np.int64)
        if counts.shape != (self.n,):
            raise ParameterError(f"wins has {counts.size} counts, expected {self.n}: one per committed node")
        self._wins[: self.n] = counts

    def replace(self, weights: Sequence[np.ndarray], wins: Sequence[int] | None = None) -> None:
        """The whole network becomes ``weights`` (one array a channel, the uncommitted row last), its win counts
        ``wins`` (zeros when not given); no node is marked."""
        n, counts = checked_network(weights, wins, self.dims)
        self.reserve(n + 1)
        self.n = n
        self._wins[:] = 0
        self._wins[:n] = counts
        self._marks[:] = 0
        for k, (w, alpha) in enumerate(zip(weights, self.alphas)):
            self._w[k][: n + 1] = w
            self._w[k][n] = 1.0
            norm = self._w[k][: n + 1].sum(axis=1)
            self._norm[k][: n + 1] = norm
            self._inv[k][: n + 1] = 1.0 / (alpha + norm)
        self.version += 1

    def reserve(self, rows: int) -> bool:
        """Make room for ``rows`` rows in every channel (doubling); True when the arrays were replaced."""
        if rows <= self.capacity:
            return False
        old = self.capacity
        while self.capacity < rows:
            self.capacity *= 2
        for k, (dim, alpha) in enumerate(zip(self.dims, self.alphas)):
            w = np.ones((self.capacity, dim))
            w[:old] = self._w[k]
            norm = np.full(self.capacity, float(dim))
            norm[:old] = self._norm[k]
            inv = 1.0 / (alpha + norm)
            inv[:old] = self._inv[k]
            self._w[k], self._norm[k], self._inv[k] = w, norm, inv
        self._wins, self._marks = (np.pad(a, (0, self.capacity - old)) for a in (self._wins, self._marks))
        self.version += 1
        return True

    def _check(self, inputs: Sequence[np.ndarray], node: int | None = None) -> None:
        """Refuse inputs that are not one coded row a channel, or a node that is not committed."""
        if len(inputs) != len(self.dims) or any(getattr(x, "shape", None) != (d,) for x, d in zip(inputs, self.dims)):
            shapes = [np.shape(x) for x in inputs]
            raise ParameterError(f"inputs of shapes {shapes} are not one row a channel of widths {self.dims}")
        if node is not None:
            self._committed(node)

    def _committed(self, j: int) -> None:
        """Refuse a node that is not committed (the compiled owner's words)."""
        if not 0 <= j < self.n:
            raise ParameterError(f"node {j} is not committed: expected 0 to {self.n - 1}")

    def _refresh(self, j: int) -> None:
        """Node j's norms and inverse denominators after its weights changed."""
        for k, alpha in enumerate(self.alphas):
            norm = float(self._w[k][j].sum())
            self._norm[k][j] = norm
            self._inv[k][j] = 1.0 / (alpha + norm)


def checked_network(
    weights: Sequence[np.ndarray], wins: Sequence[int] | None, dims: Sequence[int]
) -> tuple[int, np.ndarray]:
    """The committed nodes of a whole network given to ``replace`` (one array a channel of widths ``dims``, the
    uncommitted row last) and its win counts (zeros when not given); a one-line error for any other shape."""
    rows = {w.shape[0] for w in weights}
    if len(weights) != len(dims) or len(rows) != 1:
        raise ParameterError("weights must hold one array per channel, all with the same number of rows")
    n = rows.pop() - 1
    for k, (w, dim) in enumerate(zip(weights, dims)):
        if w.ndim != 2 or w.shape[1] != dim:
            raise ParameterError(f"weights[{k}] has shape {w.shape}, expected (rows, {dim})")
    counts = np.zeros(n, dtype=np.int64) if wins is None else np.asarray(wins, dtype=np.int64)
    if counts.shape != (n,):
        raise ParameterError(f"wins has {counts.size} counts, expected {n}: one per committed node")
    return n, counts


def _read_only(view: np.ndarray) -> np.ndarray:
    view.flags.writeable = False
    return view
