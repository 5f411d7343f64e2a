"""The paper's baseline: Q-learning with a small backpropagation network (IJCAI 2007, section 4)."""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass

import numpy as np

from falcon_core.agent import Decision, DiscreteAgent
from falcon_core.backends import new_kernel, resolve_backend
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

    The same verbs as ``TDFalcon``; ``n_nodes`` is the number of hidden units.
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
        check_memory("state_dim", self.state_dim, 8 * 4 * (inputs + 1) * p.hidden)  # weights, momentum, gradients
        self._init_agent(seed, p.epsilon_start, p.epsilon_decay, p.epsilon_floor)
        self.last_decision = Decision(None, None, False)
        r = p.init_range
        self.w1 = self.rng.uniform(-r, r, (inputs + 1, p.hidden))  # last row: bias
        self.w2 = self.rng.uniform(-r, r, p.hidden + 1)
        self._dw1 = np.zeros_like(self.w1)
        self._dw2 = np.zeros_like(self.w2)
        self.backend = resolve_backend(backend)
        self._kernel = None
        if self.backend == "compiled":
            self._kernel = new_kernel("BPKernel", self.state_dim, self.n_actions, dataclasses.asdict(p))
        self._bind()

    @property
    def n_nodes(self) -> int:
        """Hidden units of the network."""
        return self.params.hidden

    @property
    def last_decision(self) -> Decision:
        """What the last ``act`` did: no node (a network has none), its Q, whether it explored."""
        if self._kernel is None:
            return self._decision
        q = self._kernel.last_q
        return Decision(None, None, True) if q != q else Decision(None, q, False)

    @last_decision.setter
    def last_decision(self, decision: Decision) -> None:
        self._decision = decision

    def act(self, state: object, mask: object = None, explore: bool = True) -> int:
        """Epsilon-greedy over the valid actions, greedy on the network's Q values."""
        if self._kernel is not None:
            action = self._kernel.act(state, mask, self.rng, explore, self.exploration.value)
            if action is None:  # not in the kernel's form: check (raising if invalid) and convert
                state, mask = self._state(state, "state"), self._mask(mask, "mask")
                action = self._kernel.act(
                    np.ascontiguousarray(state, dtype=np.float64), mask, self.rng, explore, self.exploration.value
                )
            return action
        s = self._state(state, "state")
        valid = self._mask(mask, "mask")
        actions = np.flatnonzero(valid)
        if explore and self.rng.random() < self.exploration.value:
            self.last_decision = Decision(None, None, True)
            return self._random_valid(valid)
        q = self._forward(s, actions)[0]
        choice = self._argmax_random(q)
        self.last_decision = Decision(None, float(q[choice]), False)
        return int(actions[choice])

    def learn(
        self,
        state: object,
        action: int,
        reward: float,
        next_state: object,
        terminated: bool,
        next_mask: object = None,
        next_action: object = None,
        truncated: bool = False,
    ) -> float:
        """One online backprop step toward the TD target; returns that target.

        A truncated step (a time limit) is learned as terminal, as the paper's baseline does.
        """
        p = self.params
        done = check_flag("terminated", terminated) or check_flag("truncated", truncated)
        action = self._checked_action(action)
        if isinstance(reward, (str, bytes, bool, np.bool_)):
            raise fail("reward", reward, "a finite number")
        reward = float(reward)
        if done:  # not read at a terminal step, but still the caller's next observation: a wrong one is a bug
            self._state(next_state, "next_state")
        if self._kernel is not None:
            target = self._kernel.learn(state, action, reward, next_state, bool(done), next_mask)
            if target != target:  # not in the kernel's form: check (raising if invalid) and convert
                if not np.isfinite(reward):
                    raise fail("reward", reward, "a finite number")
                s = np.ascontiguousarray(self._state(state, "state"), dtype=np.float64)
                if not done:
                    next_state = np.ascontiguousarray(self._state(next_state, "next_state"), dtype=np.float64)
                    next_mask = self._mask(next_mask, "next_mask")
                target = self._kernel.learn(s, action, reward, next_state, bool(done), next_mask)
            return target
        s = self._state(state, "state")
        if not np.isfinite(reward):
            raise fail("reward", reward, "a finite number")
        if done:
            future = reward if p.terminal == "bootstrap" else 0.0
        else:
            s2 = self._state(next_state, "next_state")
            future = float(self._forward(s2, np.flatnonzero(self._mask(next_mask, "next_mask")))[0].max())
        out, hidden = self._forward(s, self._action_index[action])
        q = float(out[0])
        td = reward + p.discount * future - q
        target = q + p.learning_rate * td * (1.0 - q) if p.bounded else q + p.learning_rate * td
        target = min(1.0, max(0.0, target))
        # online backprop of the squared error at the output, with momentum; only the rows of the
        # inputs that are not zero (the state, the action taken and the bias) get a gradient
        step = p.bp_rate * (target - q) * q * (1.0 - q)
        h = hidden[0]
        grad_hidden = (step * self._v) * h * (1.0 - h)
        self._dw2 *= p.momentum
        self._dw2[:-1] += step * h
        self._dw2[-1] += step
        self._dw1 *= p.momentum
        self._dw1[: self.state_dim] += np.multiply.outer(s, grad_hidden)
        self._dw1[self.state_dim + action] += grad_hidden
        self._dw1[-1] += grad_hidden
        self.w2 += self._dw2
        self.w1 += self._dw1
        return target

    def q_value(self, state: object, action: int) -> float:
        """The network's Q(state, action)."""
        action = self._checked_action(action)
        if self._kernel is not None:
            return self._kernel.q_value(np.ascontiguousarray(self._state(state, "state"), dtype=np.float64), action)
        return float(self._forward(self._state(state, "state"), self._action_index[action])[0][0])

    def _forward(self, s: np.ndarray, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Q and hidden activations of (s, onehot(a)) for each action: the state's share computed once."""
        w1 = self.w1
        pre = w1[self.state_dim + actions]
        pre += s @ self._w_state + self._bias
        hidden = 1.0 / (1.0 + np.exp(-pre))
        out = 1.0 / (1.0 + np.exp(-(hidden @ self._v + self.w2[-1])))
        return out, hidden

    def _state(self, state: object, name: str) -> np.ndarray:
        if isinstance(state, np.ndarray) and state.ndim == 1 and state.dtype.kind == "f":
            values = state.tolist()
            if len(values) == self.state_dim and _unit_values(values):
                return state
        return check_unit_vector(name, state, self.state_dim)

    def _checked_action(self, action: object) -> int:
        if isinstance(action, (bool, np.bool_)) or not isinstance(action, (int, np.integer)):
            raise fail("action", action, f"an integer in [0, {self.n_actions - 1}]")
        if not 0 <= action < self.n_actions:
            raise fail("action", action, f"an integer in [0, {self.n_actions - 1}]")
        return int(action)

    def _bind(self) -> None:
        """Named views into the weights (updated in place by learning), and the kernel bound to them."""
        if self._kernel is not None:
            self._kernel.bind(self.w1, self.w2, self._dw1, self._dw2)
        self._w_state = self.w1[: self.state_dim]  # input-to-hidden weights of the state inputs
        self._bias = self.w1[-1]  # hidden biases
        self._v = self.w2[:-1]  # hidden-to-output weights
        self._action_index = [np.array([a]) for a in range(self.n_actions)]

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
        arrays = {"w1": self.w1, "w2": self.w2, "dw1": self._dw1, "dw2": self._dw2}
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
        shapes = {"w1": agent.w1.shape, "w2": agent.w2.shape, "dw1": agent.w1.shape, "dw2": agent.w2.shape}
        stored = {name: stored_array(arrays, name, "f", shape).astype(np.float64) for name, shape in shapes.items()}
        agent.w1, agent.w2, agent._dw1, agent._dw2 = (stored[name] for name in shapes)
        agent._bind()
        agent.rng.bit_generator.state = header["rng_state"]
        agent.exploration.trial = check_int("trial", header["trial"], 0)
        agent.context = dict(header.get("context") or {})
        return agent
