"""Loops broken at decision time: a memory of the episode's (state, action) pairs (docs/explanation/method.md).

An agent stuck in a loop takes the same actions from the same states again and again until its
episode times out; learning only sees the loop at the time-out. With ``loop_break=L``, the agent
remembers, within one episode, every run of ``L`` consecutive (state, action) pairs it took; a
decision that would close a run already taken is replaced by a random other valid action (a
tabu step, as in tabu search and Never Give Up's per-episode memory of novelty). ``L = 1``
breaks at the first repeated pair; longer runs tell a cycle from a path through states that
look alike (a local sensor gives different places the same reading).

``LoopBreaker`` here is the reference, which the NumPy backend uses; the compiled backend takes its
twin in the kernel (``falcon_core._falcon_kernel.LoopBreaker``, chosen by
``falcon_core.backends.loop_memory``), which makes the same decisions with the same draws of the
agent's Generator (``tests/falcon_core/test_loop_memory_compiled.py`` runs the two in lockstep).
"""

from __future__ import annotations

from collections import deque

import numpy as np

from falcon_core.equations import random_valid


class LoopBreaker:
    """The episode memory of one agent: which runs of ``length`` (state, action) pairs it has taken."""

    def __init__(self, length: int) -> None:
        self.length = length
        self.breaks = 0  # decisions replaced since the agent was made (a diagnostic)
        self.begin()

    @property
    def held(self) -> int:
        """The episode's pairs held before the next decision's (at most ``length - 1``): what a run it closes starts
        with."""
        return len(self._recent)

    def begin(self) -> None:
        """Forget the episode (a new one starts)."""
        self._recent: deque[tuple[bytes, int]] = deque(maxlen=self.length - 1)  # the pairs before this one
        self._taken: set[tuple[tuple[bytes, int], ...]] = set()

    def decide(self, state: object, action: int, mask: object, rng: np.random.Generator) -> int:
        """The action to take for ``state``: ``action``, or a random other valid one (``mask``: the valid actions,
        None for all) when taking it would repeat a run of pairs already taken in this episode."""
        key = (state if isinstance(state, np.ndarray) else np.asarray(state, dtype=np.float64)).tobytes()
        head = tuple(self._recent)
        run = (*head, (key, action))
        if len(run) == self.length and run in self._taken:
            others = np.ones(len(mask), dtype=bool) if mask is not None else None
            if others is not None:
                others &= np.asarray(mask, dtype=bool)
            action = self._other(action, others, rng)
            run = (*head, (key, action))
        self._recent.append((key, action))
        if len(run) == self.length:
            self._taken.add(run)
        return action

    def _other(self, action: int, valid: np.ndarray | None, rng: np.random.Generator) -> int:
        """A random valid action other than ``action`` (``action`` itself when there is none)."""
        if valid is None:
            return action
        valid[action] = False
        if not valid.any():
            return action
        self.breaks += 1
        return random_valid(rng, valid)
