"""The two implementations of the BP baseline's per-step path: the NumPy equations and the compiled kernel.

Both work on the learner's weight arrays (``BPWeights``), which the learner owns and saves; a backend
is made for them and writes them in place. They make the same decisions and learn the same targets
(the tests run them in lockstep).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from falcon_core.agent import Decision
from falcon_core.backends import bp_kernel
from falcon_core.equations import argmax_random, random_valid
from falcon_core.errors import fail


@dataclass
class BPWeights:
    """The network's arrays: ``w1`` (state + actions + bias rows, hidden columns), ``w2`` (hidden + bias), and
    their momentum terms; every backend writes these, in place."""

    w1: np.ndarray
    w2: np.ndarray
    dw1: np.ndarray
    dw2: np.ndarray


class BPChecks(Protocol):
    """The learner's input checks a backend applies (each raises the error that names the input)."""

    def state(self, state: object, name: str) -> np.ndarray:
        """``state`` as a float vector of the learner's length, or the error that names ``name``."""
        ...

    def mask(self, mask: object, name: str) -> np.ndarray:
        """``mask`` as a boolean vector with a valid action, or the error that names ``name``."""
        ...


class BPBackend(Protocol):
    """What ``BPQLearner`` asks of a backend."""

    @property
    def last_decision(self) -> Decision:
        """What the last ``act`` did: no node, the greedy action's Q, and whether it explored."""
        ...

    def act(self, state: object, mask: object, explore: bool, epsilon: float) -> int:
        """The valid action of highest Q, or with probability ``epsilon`` when ``explore`` a random valid one."""
        ...

    def learn(
        self, state: object, action: int, reward: float, next_state: object, done: bool, next_mask: object
    ) -> float:
        """One online backprop step toward the TD target of a checked action and reward; returns the target."""
        ...

    def q_value(self, state: np.ndarray, action: int) -> float:
        """The network's Q value of ``action`` in ``state``."""
        ...


class BPReference(BPBackend):
    """The NumPy backend: the forward pass, the TD target and online backprop with momentum, as equations."""

    last_decision: Decision = Decision(None, None, False)  # a plain attribute here, set by every act

    def __init__(self, weights: BPWeights, params: object, state_dim: int, checks: BPChecks, rng: np.random.Generator):
        self.weights, self.p, self.state_dim, self.checks, self.rng = weights, params, state_dim, checks, rng
        self.last_decision = Decision(None, None, False)
        w1, w2 = weights.w1, weights.w2
        self._w_state, self._bias, self._v = w1[:state_dim], w1[-1], w2[:-1]  # views: learning writes in place
        self._action_index = [np.array([a]) for a in range(w1.shape[0] - state_dim - 1)]

    def act(self, state: object, mask: object, explore: bool, epsilon: float) -> int:
        s = self.checks.state(state, "state")
        valid = self.checks.mask(mask, "mask")
        if explore and self.rng.random() < epsilon:
            self.last_decision = Decision(None, None, True)
            return random_valid(self.rng, valid)
        actions = np.flatnonzero(valid)
        q = self._forward(s, actions)[0]
        choice = argmax_random(self.rng, q)
        self.last_decision = Decision(None, float(q[choice]), False)
        return int(actions[choice])

    def learn(
        self, state: object, action: int, reward: float, next_state: object, done: bool, next_mask: object
    ) -> float:
        p, w = self.p, self.weights
        s = self.checks.state(state, "state")
        if not np.isfinite(reward):
            raise fail("reward", reward, "a finite number")
        if done:
            future = reward if p.terminal == "bootstrap" else 0.0
        else:
            s2 = self.checks.state(next_state, "next_state")
            future = float(self._forward(s2, np.flatnonzero(self.checks.mask(next_mask, "next_mask")))[0].max())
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
        w.dw2 *= p.momentum
        w.dw2[:-1] += step * h
        w.dw2[-1] += step
        w.dw1 *= p.momentum
        w.dw1[: self.state_dim] += np.multiply.outer(s, grad_hidden)
        w.dw1[self.state_dim + action] += grad_hidden
        w.dw1[-1] += grad_hidden
        w.w2 += w.dw2
        w.w1 += w.dw1
        return target

    def q_value(self, state: np.ndarray, action: int) -> float:
        return float(self._forward(state, self._action_index[action])[0][0])

    def _forward(self, s: np.ndarray, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Q and hidden activations of (s, onehot(a)) for each action: the state's share computed once."""
        pre = self.weights.w1[self.state_dim + actions]
        pre += s @ self._w_state + self._bias
        hidden = 1.0 / (1.0 + np.exp(-pre))
        out = 1.0 / (1.0 + np.exp(-(hidden @ self._v + self.weights.w2[-1])))
        return out, hidden


class BPCompiled(BPBackend):
    """The compiled backend: the kernel takes inputs in its own form (a float64 state of the right length, a
    boolean mask or None) at C speed and answers a sentinel for any other, which is then checked (raising if
    it is wrong) and converted once."""

    def __init__(self, weights: BPWeights, params: object, state_dim: int, n_actions: int, checks: BPChecks, rng):
        self.kernel = bp_kernel(state_dim, n_actions, params)
        self.kernel.bind(weights.w1, weights.w2, weights.dw1, weights.dw2)
        self.checks, self.rng = checks, rng

    @property
    def last_decision(self) -> Decision:
        q = self.kernel.last_q
        return Decision(None, None, True) if q != q else Decision(None, q, False)

    def act(self, state: object, mask: object, explore: bool, epsilon: float) -> int:
        action = self.kernel.act(state, mask, self.rng, explore, epsilon)
        if action is None:
            state, mask = self._state(state, "state"), self.checks.mask(mask, "mask")
            action = self.kernel.act(state, mask, self.rng, explore, epsilon)
        return action

    def learn(
        self, state: object, action: int, reward: float, next_state: object, done: bool, next_mask: object
    ) -> float:
        target = self.kernel.learn(state, action, reward, next_state, done, next_mask)
        if target == target:
            return target
        if not np.isfinite(reward):
            raise fail("reward", reward, "a finite number")
        state = self._state(state, "state")
        if not done:
            next_state, next_mask = self._state(next_state, "next_state"), self.checks.mask(next_mask, "next_mask")
        return self.kernel.learn(state, action, reward, next_state, done, next_mask)

    def q_value(self, state: np.ndarray, action: int) -> float:
        return self.kernel.q_value(np.ascontiguousarray(state, dtype=np.float64), action)

    def _state(self, state: object, name: str) -> np.ndarray:
        return np.ascontiguousarray(self.checks.state(state, name), dtype=np.float64)


def bp_backend(
    name: str,
    weights: BPWeights,
    params: object,
    state_dim: int,
    n_actions: int,
    checks: BPChecks,
    rng: np.random.Generator,
) -> BPBackend:
    """The backend ``name`` ("numpy" or "compiled", as ``resolve_backend`` gave it) on ``weights``."""
    if name == "numpy":
        return BPReference(weights, params, state_dim, checks, rng)
    return BPCompiled(weights, params, state_dim, n_actions, checks, rng)
