"""What the agents share: the exploration schedule, valid-action masks and random tie-breaking."""

from __future__ import annotations

import os
from typing import NamedTuple, Protocol, runtime_checkable

import numpy as np

from falcon_core.equations import argmax_random, random_valid
from falcon_core.errors import check_int
from falcon_core.exploration import EpsilonSchedule
from falcon_core.inputs import check_mask


class Decision(NamedTuple):
    """What the last ``act`` did: the winning node (None if random), its Q, whether it explored."""

    node: int | None
    q: float | None
    explored: bool


@runtime_checkable
class Agent(Protocol):
    """What an experiment relies on of an agent (``TDFalcon`` and ``BPQLearner`` both are one).

    ``act`` chooses (exploring with probability ``epsilon`` when ``explore``), ``learn`` takes
    one transition and returns the new Q target, ``exploration.step()`` advances the schedule
    by one trial; ``last_decision`` tells what the last ``act`` did; ``n_nodes`` is the size.
    """

    state_dim: int
    exploration: EpsilonSchedule
    backend: str

    @property
    def n_nodes(self) -> int:
        """The agent's size: committed nodes (TD-FALCON) or hidden units (the back-propagation Q-learner)."""
        ...

    @property
    def epsilon(self) -> float:
        """The probability that the next exploring ``act`` picks a random valid action."""
        ...

    @property
    def last_decision(self) -> Decision:
        """What the last ``act`` did: its winning node, that node's Q and whether it explored."""
        ...

    def act(self, state: object, mask: object = None, explore: bool = True) -> object:
        """The action for ``state`` among those ``mask`` allows (all when None), exploring when ``explore``."""
        ...

    def learn(
        self,
        state: object,
        action: object,
        reward: float,
        next_state: object,
        terminated: bool,
        next_mask: object = None,
        truncated: bool = False,
    ) -> float:
        """Learn from one transition and return its Q target (a truncated step bootstraps, a terminated one does
        not)."""
        ...

    def q_value(self, state: object, action: object) -> float:
        """The agent's Q value of ``action`` in ``state``, without learning or exploring."""
        ...

    def save(self, path: str | os.PathLike) -> None:
        """Write the agent to ``path`` as a NumPy archive (no pickle) that its class's ``load`` reads back."""
        ...


class DiscreteAgent:
    """Epsilon-greedy bookkeeping of an agent over ``n_actions`` discrete actions (or continuous ones)."""

    n_actions: int | None
    rng: np.random.Generator
    exploration: EpsilonSchedule

    def _init_agent(self, seed: int | None, start: float, decay: float, floor: float) -> None:
        self.seed = None if seed is None else check_int("seed", seed, 0)  # NumPy's own error names no argument
        self.rng = np.random.default_rng(seed)
        self.exploration = EpsilonSchedule(start, decay, floor)
        self.context: dict = {}  # what the caller records beside the agent (JSON values), saved and loaded with it
        self._all_valid = None if self.n_actions is None else np.ones(self.n_actions, dtype=bool)

    @property
    def epsilon(self) -> float:
        """Current exploration rate (``exploration.step()`` advances it by one trial)."""
        return self.exploration.value

    def _mask(self, mask: object, name: str) -> np.ndarray:
        """The valid-action mask as booleans; None means every action is valid."""
        return self._all_valid if mask is None else check_mask(mask, self.n_actions, name)

    def _random_valid(self, valid: np.ndarray) -> int:
        return random_valid(self.rng, valid)

    def _argmax_random(self, values: np.ndarray) -> int:
        return argmax_random(self.rng, values)
