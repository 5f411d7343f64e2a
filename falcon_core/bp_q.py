"""The paper's baseline: Q-learning with a small backpropagation network (IJCAI 2007, section 4)."""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass

import numpy as np

from falcon_core.agent import Decision, DiscreteAgent
from falcon_core.backends import resolve_backend
from falcon_core.bp_backends import BPWeights, bp_backend
from falcon_core.errors import ParameterError, check_int, check_memory, check_range, check_unit_vector, fail
from falcon_core.fusion_art import _unit_values
from falcon_core.inputs import check_flag
from falcon_core.io import read_agent, save_archive, stored_array


@dataclass(frozen=True)
class BPParameters:
    """Settings of the backprop Q-learner; the defaults are the paper's."""

    hidden: int = 36  # hidden sigmoid units, >= 1
    bp_rate: float = 0.25  # backprop learning rate, > 0
    momentum: float = 0.5  # backprop momentum, in [0, 1)
    init_range: float = 0.5  # initial weights drawn from U(-init_range, init_range), > 0
    learning_rate: float = 1.0  # TD learning rate: the target is Q + rate TD (1: r + discount max Q'), in [0, 1]
    discount: float = 0.9  # TD discount, in [0, 1]
    bounded: bool = False  # bounded target Q + rate TD (1 - Q), as for TD-FALCON (it cannot unlearn a Q near 1)
    terminal: str = "bootstrap"  # at a terminal step max Q(s') := the reward ("bootstrap") or 0 ("absorbing")
    epsilon_start: float = 0.5  # first exploration rate, in [0, 1]
    epsilon_decay: float = 0.0005  # fall of the exploration rate per trial, >= 0
    epsilon_floor: float = 0.005  # lowest exploration rate, in [0, epsilon_start]

    def __post_init__(self) -> None:
        check_int("hidden", self.hidden, 1)
        check_range("bp_rate", self.bp_rate, 0.0, low_open=True)
        check_range("momentum", self.momentum, 0.0, 1.0, high_open=True)
        check_range("init_range", self.init_range, 0.0, low_open=True)
        for name in ("learning_rate", "discount", "epsilon_start", "epsilon_floor"):
            check_range(name, getattr(self, name), 0.0, 1.0)
        check_range("epsilon_decay", self.epsilon_decay, 0.0)
        if self.terminal not in ("bootstrap", "absorbing"):
            raise fail("terminal", self.terminal, "'bootstrap' or 'absorbing'")
        if not isinstance(self.bounded, bool):
            raise fail("bounded", self.bounded, "True or False")


class BPQLearner(DiscreteAgent):
    """Q(s, a) from an MLP over (raw state, one-hot action), trained online toward the TD target.

    The same verbs as ``TDFalcon``; ``n_nodes`` is the number of hidden units. It owns the weights
    (``weights``) and hands every step to a backend (``falcon_core.bp_backends``), the NumPy equations or
    the compiled kernel.
    """

    def __init__(
        self, state_dim: int, n_actions: int, seed: int | None = None, backend: str = "auto", **parameters: object
    ) -> None:
        self.state_dim = check_int("state_dim", state_dim, 1)
        self.n_actions = check_int("n_actions", n_actions, 1)
        known = {f.name for f in dataclasses.fields(BPParameters)}
        unknown = sorted(set(parameters) - known)
        if unknown:
            raise ParameterError(f"unknown parameter {unknown[0]!r}: expected one of {', '.join(sorted(known))}")
        self.params = BPParameters(**parameters)  # type: ignore[arg-type]
        p = self.params
        inputs = self.state_dim + self.n_actions
        sizes = {"state_dim": self.state_dim, "n_actions": self.n_actions, "hidden": p.hidden}
        largest = max(sizes, key=sizes.get)  # the size that makes the network too large is the one named
        check_memory(largest, sizes[largest], 8 * 4 * (inputs + 1) * p.hidden)  # weights, momentum, gradients
        self._init_agent(seed, p.epsilon_start, p.epsilon_decay, p.epsilon_floor)
        r = p.init_range
        w1 = self.rng.uniform(-r, r, (inputs + 1, p.hidden))  # last row: bias
        w2 = self.rng.uniform(-r, r, p.hidden + 1)
        self.weights = BPWeights(w1, w2, np.zeros_like(w1), np.zeros_like(w2))  # the one owner of the arrays
        self.backend = resolve_backend(backend)
        self._backend = bp_backend(self.backend, self.weights, p, self.state_dim, self.n_actions, self, self.rng)

    @property
    def n_nodes(self) -> int:
        """Hidden units of the network."""
        return self.params.hidden

    @property
    def last_decision(self) -> Decision:
        """What the last ``act`` did: no node (a network has none), its Q, whether it explored."""
        return self._backend.last_decision

    def act(self, state: object, mask: object = None, explore: bool = True) -> int:
        """Epsilon-greedy over the valid actions, greedy on the network's Q values."""
        return self._backend.act(state, mask, explore, self.exploration.value)

    def learn(
        self,
        state: object,
        action: int,
        reward: float,
        next_state: object,
        terminated: bool,
        next_mask: object = None,
        truncated: bool = False,
    ) -> float:
        """One online backprop step toward the TD target; returns that target.

        A truncated step (a time limit) is learned as terminal, as the paper's baseline does.
        """
        done = check_flag("terminated", terminated) or check_flag("truncated", truncated)
        action = self._checked_action(action)
        if isinstance(reward, (str, bytes, bool, np.bool_)):
            raise fail("reward", reward, "a finite number")
        if done:  # not read at a terminal step, but still the caller's next observation: a wrong one is a bug
            self.state(next_state, "next_state")
        return self._backend.learn(state, action, float(reward), next_state, bool(done), next_mask)

    def q_value(self, state: object, action: int) -> float:
        """The network's Q(state, action)."""
        action = self._checked_action(action)
        return self._backend.q_value(self.state(state, "state"), action)

    def state(self, state: object, name: str) -> np.ndarray:
        """``state`` checked: ``state_dim`` values in [0, 1] (the error names ``name``)."""
        if isinstance(state, np.ndarray) and state.ndim == 1 and state.dtype.kind == "f":
            values = state.tolist()
            if len(values) == self.state_dim and _unit_values(values):
                return state
        return check_unit_vector(name, state, self.state_dim)

    def mask(self, mask: object, name: str) -> np.ndarray:
        """The valid-action mask as booleans (None: every action)."""
        return self._mask(mask, name)

    def _checked_action(self, action: object) -> int:
        if isinstance(action, (bool, np.bool_)) or not isinstance(action, (int, np.integer)):
            raise fail("action", action, f"an integer in [0, {self.n_actions - 1}]")
        if not 0 <= action < self.n_actions:
            raise fail("action", action, f"an integer in [0, {self.n_actions - 1}]")
        return int(action)

    def save(self, path: str | os.PathLike) -> None:
        """Save weights, momentum terms, random state and schedule to a ``.npz`` file."""
        header = {
            "class": "BPQLearner",
            "state_dim": self.state_dim,
            "n_actions": self.n_actions,
            "seed": self.seed,
            "parameters": dataclasses.asdict(self.params),
            "rng_state": self.rng.bit_generator.state,
            "trial": self.exploration.trial,
            "context": self.context,
        }
        w = self.weights
        arrays = {"w1": w.w1, "w2": w.w2, "dw1": w.dw1, "dw2": w.dw2}
        save_archive(path, header, arrays)

    @classmethod
    def load(cls, path: str | os.PathLike) -> BPQLearner:
        """Load a learner saved by ``save``."""
        return read_agent(path, cls.from_archive, "BPQLearner")

    @classmethod
    def from_archive(cls, header: dict, arrays: dict[str, np.ndarray]) -> BPQLearner:
        """The learner of an archive's header and arrays (as ``falcon_core.io.load_archive`` reads them)."""
        params = dict(header["parameters"])
        if "terminal_value" in params:  # written by version 0.1
            params["terminal"] = "absorbing" if params.pop("terminal_value") == "zero" else "bootstrap"
        agent = cls(header["state_dim"], header["n_actions"], seed=header["seed"], **params)
        for name in ("w1", "w2", "dw1", "dw2"):  # into the arrays the backend works on
            own = getattr(agent.weights, name)
            own[...] = stored_array(arrays, name, "f", own.shape)
        agent.rng.bit_generator.state = header["rng_state"]
        agent.exploration.trial = check_int("trial", header["trial"], 0)
        agent.context = dict(header.get("context") or {})
        return agent
