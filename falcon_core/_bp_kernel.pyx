# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True, initializedcheck=False
"""The compiled per-step path of the backprop Q-learner baseline: one call per ``act`` and one per ``learn``.

``BPKernel`` is a backend of ``BPQLearner`` as ``falcon_core.bp_backends.BPReference`` is: it
works in place on the arrays of the learner's ``BPWeights`` and reproduces the reference's
arithmetic (sums left to right; the lockstep tests state the tolerance).
"""

import numpy as np

cimport numpy as cnp
from libc.math cimport INFINITY, exp, isfinite

from falcon_core._shared cimport check_array, data, fmin2, load_mask, load_unit_vector

cnp.import_array()


cdef class BPKernel:
    """Forward and backward passes of the BP Q-learner's 1-hidden-layer sigmoid network, in place.

    The weights are the learner's arrays: ``w1`` (state + actions + bias rows, hidden columns),
    ``w2`` (hidden + bias), and their momentum terms ``dw1``, ``dw2``.
    """

    cdef int state_dim, n_actions, hidden, rows
    cdef double bp_rate, momentum, learning_rate, discount
    cdef bint bounded, terminal_reward
    cdef list arrays
    cdef double* w1
    cdef double* w2
    cdef double* dw1
    cdef double* dw2
    cdef cnp.ndarray buffers
    cdef double* s
    cdef double* s2
    cdef double* base
    cdef double* h
    cdef double* grad
    cdef cnp.ndarray action_buffers
    cdef double* q_of
    cdef double* valid
    cdef cnp.ndarray pick_buffer
    cdef int* picks
    cdef readonly double last_q  # NaN: explored

    def __cinit__(self, int state_dim, int n_actions, object p):
        """``p``: the learner's ``BPParameters``, read once."""
        self.action_buffers = np.zeros(2 * max(n_actions, 1))  # any number of actions
        self.q_of = data(self.action_buffers)
        self.valid = self.q_of + max(n_actions, 1)
        self.pick_buffer = np.zeros(max(n_actions, 1), dtype=np.intc)
        self.picks = <int*> cnp.PyArray_DATA(self.pick_buffer)
        self.state_dim = state_dim
        self.n_actions = n_actions
        self.hidden = p.hidden
        self.rows = state_dim + n_actions + 1
        self.bp_rate = p.bp_rate
        self.momentum = p.momentum
        self.learning_rate = p.learning_rate
        self.discount = p.discount
        self.bounded = p.bounded
        self.terminal_reward = p.terminal == "bootstrap"
        self.buffers = np.zeros(2 * state_dim + 3 * self.hidden)
        self.s = data(self.buffers)
        self.s2 = self.s + state_dim
        self.base = self.s2 + state_dim
        self.h = self.base + self.hidden
        self.grad = self.h + self.hidden
        self.last_q = float("nan")

    def bind(self, cnp.ndarray w1, cnp.ndarray w2, cnp.ndarray dw1, cnp.ndarray dw2):
        """Work on these weight and momentum arrays (C-contiguous float64), checked so no call leaves them."""
        check_array("w1", w1, self.rows, self.hidden)
        check_array("dw1", dw1, self.rows, self.hidden)
        check_array("w2", w2, self.hidden + 1, 0)
        check_array("dw2", dw2, self.hidden + 1, 0)
        self.arrays = [w1, w2, dw1, dw2]
        self.w1 = data(w1); self.w2 = data(w2); self.dw1 = data(dw1); self.dw2 = data(dw2)

    cdef void share(self, const double* s) noexcept:
        """The state's and the bias's share of every hidden unit's input."""
        cdef int i, j
        cdef double* row
        for j in range(self.hidden):
            self.base[j] = self.w1[(self.rows - 1) * self.hidden + j]
        for i in range(self.state_dim):
            row = self.w1 + i * self.hidden
            for j in range(self.hidden):
                self.base[j] += s[i] * row[j]

    cdef double q(self, int a) noexcept:
        """Q(s, a) from the shared state input in ``base``; leaves the hidden activations in ``h``."""
        cdef int j
        cdef double z = self.w2[self.hidden]
        cdef double* row = self.w1 + (self.state_dim + a) * self.hidden
        for j in range(self.hidden):
            self.h[j] = 1.0 / (1.0 + exp(-(self.base[j] + row[j])))
            z += self.w2[j] * self.h[j]
        return 1.0 / (1.0 + exp(-z))

    def act(self, object state, object mask, object rng, bint explore, double epsilon):
        """Epsilon-greedy action over the valid ones; None when an input is not in the kernel's form."""
        cdef int a, count = 0
        cdef double best = -INFINITY
        if not load_unit_vector(state, self.s, self.state_dim) or not load_mask(mask, self.valid, self.n_actions):
            return None
        self.last_q = float("nan")
        if explore and rng.random() < epsilon:
            for a in range(self.n_actions):
                if self.valid[a]:
                    self.picks[count] = a
                    count += 1
            return self.picks[rng.integers(count)]
        self.share(self.s)
        for a in range(self.n_actions):
            if self.valid[a]:
                self.q_of[a] = self.q(a)
                if self.q_of[a] > best:
                    best = self.q_of[a]
        for a in range(self.n_actions):
            if self.valid[a] and self.q_of[a] == best:
                self.picks[count] = a
                count += 1
        self.last_q = best
        return self.picks[0] if count == 1 else self.picks[rng.integers(count)]

    def learn(self, object state, int action, double reward, object next_state, bint done, object next_mask):
        """One online backprop step toward the TD target; the target, or NaN when an input is not in form."""
        cdef int a, i, j
        cdef double future = -INFINITY, q, td, target, step
        cdef double* row
        if not isfinite(reward) or action < 0 or action >= self.n_actions or not load_unit_vector(state, self.s, self.state_dim):
            return float("nan")
        if done:
            future = reward if self.terminal_reward else 0.0
        else:
            if not load_unit_vector(next_state, self.s2, self.state_dim) or not load_mask(next_mask, self.valid, self.n_actions):
                return float("nan")
            self.share(self.s2)
            for a in range(self.n_actions):
                if self.valid[a]:
                    future = max(future, self.q(a))
        self.share(self.s)
        q = self.q(action)
        td = reward + self.discount * future - q
        target = q + self.learning_rate * td * (1.0 - q) if self.bounded else q + self.learning_rate * td
        target = fmin2(1.0, max(0.0, target))
        step = self.bp_rate * (target - q) * q * (1.0 - q)
        for j in range(self.hidden):
            self.grad[j] = (step * self.w2[j]) * self.h[j] * (1.0 - self.h[j])
            self.dw2[j] = self.momentum * self.dw2[j] + step * self.h[j]
        self.dw2[self.hidden] = self.momentum * self.dw2[self.hidden] + step
        for i in range(self.rows):
            row = self.dw1 + i * self.hidden
            if i < self.state_dim:
                for j in range(self.hidden):
                    row[j] = self.momentum * row[j] + self.s[i] * self.grad[j]
            elif i == self.state_dim + action or i == self.rows - 1:
                for j in range(self.hidden):
                    row[j] = self.momentum * row[j] + self.grad[j]
            else:
                for j in range(self.hidden):
                    row[j] = self.momentum * row[j]
        for j in range(self.rows * self.hidden):
            self.w1[j] += self.dw1[j]
        for j in range(self.hidden + 1):
            self.w2[j] += self.dw2[j]
        return target

    def q_value(self, object state, int action):
        """Q(state, action), or NaN when the state is not in the kernel's form."""
        if action < 0 or action >= self.n_actions or not load_unit_vector(state, self.s, self.state_dim):
            return float("nan")
        self.share(self.s)
        return self.q(action)
