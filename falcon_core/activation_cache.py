"""The per-node activation of recently presented inputs, kept up to date as nodes learn.

A TD-FALCON step presents the same inputs several times (the next state is searched for
max Q(s') and then presented again for the next action; DA's action and reward inputs are
constants). For each cached input of a channel this keeps, for every node j, the overlap
|x ^ w_j|, the choice term gamma |x ^ w_j| / (alpha + |w_j|), the match |x ^ w_j| / |x| and
the containment |x ^ w_j| / |w_j|. Learning changes one node, so one vectorised call over
the cached inputs patches them all; ``fill`` and ``patch`` apply the same formulas, so a
cached value never depends on the order in which inputs and learning came.
"""

from __future__ import annotations

import numpy as np

from falcon_core.equations import activation_terms


class ActivationCache:
    """Activations of up to ``slots`` inputs of one channel, stacked so one call patches them all.

    ``version`` is the network version the entries were computed for; the network clears
    the cache when it changed by other means than ``patch``.
    """

    def __init__(self, dim: int, gamma: float, slots: int, capacity: int) -> None:
        self.gamma = gamma
        self.keys: list[bytes | None] = [None] * slots
        self.inputs = np.zeros((slots, dim))
        self.input_norms = np.zeros(slots)  # |x| of each cached input
        self.used = 0  # slots filled so far
        self.version = 0
        self.overlap = np.zeros((slots, capacity))
        self.term = np.zeros((slots, capacity))
        self.match = np.zeros((slots, capacity))
        self.fit = np.zeros((slots, capacity))
        self._next = 0

    def find(self, key: bytes) -> int:
        """The slot holding ``key``, or -1."""
        try:
            return self.keys.index(key)
        except ValueError:
            return -1

    def fill(self, key: bytes, x: np.ndarray, weights: np.ndarray, norms: np.ndarray, inv: np.ndarray) -> int:
        """Compute every node's activation for ``x`` into the oldest slot; return the slot."""
        slot = self._next
        self._next = (slot + 1) % len(self.keys)
        n = weights.shape[0]
        self.keys[slot] = key
        self.inputs[slot] = x
        self.input_norms[slot] = norm = float(x.sum())
        self.used = min(self.used + 1, len(self.keys))
        overlap = np.minimum(weights, x).sum(axis=1)
        self.overlap[slot, :n] = overlap
        term, match, fit = activation_terms(overlap, norm, norms, inv, self.gamma)
        self.term[slot, :n] = term
        self.match[slot, :n] = match
        self.match[slot, n - 1] = 1.0  # the uncommitted node matches everything
        self.fit[slot, :n] = fit
        return slot

    def patch(self, j: int, row: np.ndarray, norm: float, inv: float, uncommitted: bool) -> None:
        """Recompute node ``j``'s entries in every slot after its weights became ``row``."""
        used = self.used
        if not used:
            return
        overlap = np.minimum(self.inputs[:used], row).sum(axis=1)
        term, match, fit = activation_terms(
            overlap, self.input_norms[:used], np.full(used, norm), np.full(used, inv), self.gamma
        )
        self.overlap[:used, j] = overlap
        self.term[:used, j] = term
        self.match[:used, j] = 1.0 if uncommitted else match
        self.fit[:used, j] = fit

    @property
    def capacity(self) -> int:
        """Nodes the cache has room for."""
        return self.overlap.shape[1]

    def grow(self, capacity: int) -> None:
        """Make room for ``capacity`` nodes."""
        for name in ("overlap", "term", "match", "fit"):
            old = getattr(self, name)
            new = np.zeros((old.shape[0], capacity))
            new[:, : old.shape[1]] = old
            setattr(self, name, new)

    def clear(self) -> None:
        """Forget every cached input."""
        self.keys = [None] * len(self.keys)
        self.used = 0
        self._next = 0
