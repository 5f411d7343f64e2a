"""The per-node activation of recently presented inputs, kept up to date as nodes learn.

A TD-FALCON step presents the same inputs several times (the next state is searched for
max Q(s') and then presented again for the next action; DA's action and reward inputs are
constants). For each cached input of a channel this keeps, for every node j, the overlap
|x ^ w_j|, the choice term gamma |x ^ w_j| / (alpha + |w_j|), the match |x ^ w_j| / |x| and
the containment |x ^ w_j| / |w_j|. Learning changes one node, so one vectorised call over
the cached inputs patches them all.
"""

from __future__ import annotations

import numpy as np


class ActivationCache:
    """Activations of up to ``slots`` inputs of one channel, stacked so one call patches them all."""

    def __init__(self, dim: int, gamma: float, slots: int, capacity: int) -> None:
        self.gamma = gamma
        self.keys: list[bytes | None] = [None] * slots
        self.inputs = np.zeros((slots, dim))
        self.inverse_input_norms = np.ones(slots)  # 1 / |x| (1 where |x| = 0, whose match is 1)
        self.used = 0  # slots filled so far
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
        norm = float(x.sum())
        self.inverse_input_norms[slot] = 1.0 / norm if norm > 0.0 else 1.0
        self.used = min(self.used + 1, len(self.keys))
        overlap = self.overlap[slot, :n]
        np.minimum(weights, x).sum(axis=1, out=overlap)
        np.multiply(overlap, inv, out=self.term[slot, :n])
        self.term[slot, :n] *= self.gamma
        if norm > 0.0:
            np.divide(overlap, norm, out=self.match[slot, :n])
        else:
            self.match[slot, :n] = 1.0
        np.divide(overlap, np.maximum(norms, 1e-300), out=self.fit[slot, :n])
        self.match[slot, n - 1] = 1.0  # the uncommitted node matches everything
        return slot

    def patch(self, j: int, row: np.ndarray, norm: float, inv: float, uncommitted: bool) -> None:
        """Recompute node ``j``'s entries in every slot after its weights became ``row``."""
        if not self.used:
            return
        used = self.used
        overlap = np.minimum(self.inputs[:used], row).sum(axis=1)
        self.overlap[:used, j] = overlap
        self.term[:used, j] = overlap * (self.gamma * inv)
        self.match[:used, j] = 1.0 if uncommitted else overlap * self.inverse_input_norms[:used]
        self.fit[:used, j] = overlap * (1.0 / norm) if norm > 0 else 1.0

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
