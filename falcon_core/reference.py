"""TD-FALCON's per-step path in NumPy: the steps of docs/explanation/method.md, section 2, one method each.

This is the readable reference and the backend where the kernel is not built; the compiled
kernel (``falcon_core._falcon_kernel.Kernel``) makes the same decisions and is tested in lockstep
with it. The equations it applies are ``falcon_core.equations``; the one cache it keeps is the
network's own (``falcon_core.activation_cache``), which the NumPy backend's speed needs (docs/explanation/method.md).
"""

from __future__ import annotations

import numpy as np

from falcon_core.agent import Decision
from falcon_core.equations import argmax_random, box_centre, first_resonant, lattice_point, random_valid, td_update
from falcon_core.exploration import EpsilonSchedule
from falcon_core.fusion_art import Activation, FusionART
from falcon_core.inputs import Inputs
from falcon_core.parameters import FalconParameters

STATE, ACTION, REWARD = 0, 1, 2
_GREEDY_REWARD = np.array([1.0, 0.0])  # x3 of DA selection: ask for the highest reward


class Reference:
    """The NumPy backend of a ``TDFalcon``: act, learn and q_value on the network ``art``.

    ``rng`` and ``schedule`` are the agent's (its random stream and its exploration rate);
    ``inputs`` checks what the caller passes. Every decision a node wins is counted in ``art``.
    """

    def __init__(
        self,
        art: FusionART,
        params: FalconParameters,
        inputs: Inputs,
        direct: bool,
        rng: np.random.Generator,
        schedule: EpsilonSchedule,
    ) -> None:
        self.art, self.params, self.inputs, self.direct = art, params, inputs, direct
        self.rng, self.schedule = rng, schedule
        self.continuous = inputs.action_dim is not None
        self.last_decision = Decision(None, None, False)

    # ----------------------------------------------------------------- the verbs
    def act(self, state: object, mask: object, explore: bool) -> int | np.ndarray:
        """Explore with probability epsilon, else exploit: DA (one search) or AE (one look-up per action)."""
        x1 = self._state(state, "state")
        valid = None if self.continuous else self.inputs.mask(mask, "mask")
        if explore and self.rng.random() < self.schedule.value:
            j = self._held_winner(x1, valid)
            if j is None:
                self.last_decision = Decision(None, None, True)
                return self._random_action() if self.continuous else self._random_valid(valid)
            action = self._read_out(j, valid)
        elif self.direct:
            action, j = self._direct_choice(x1, valid)
        else:
            q, nodes = self._q_all(x1, valid)
            action = self._argmax_random(q)
            j = int(nodes[action])
            self.last_decision = Decision(self._node(j), float(q[action]), False)
        if j < self.art.uncommitted:
            self.art.count_win(j)
        return action

    def learn(
        self,
        state: object,
        action: object,
        reward: object,
        next_state: object,
        done: bool,
        next_mask: object,
    ) -> float:
        """The new Q(S, A) by the TD rule (or the terminal rule), learned into the network and returned."""
        p = self.params
        x1, x2 = self._state(state, "state"), self._action(action, "action")
        reward = self.inputs.reward(reward)
        if done:  # not read at a terminal step, but a wrong one is still the caller's mistake
            self.inputs.state(next_state, "next_state")
        if done and p.terminal == "direct":
            q_new = reward
        else:
            q = self._q_coded(x1, x2)
            if done:
                future = reward if p.terminal == "bootstrap" else 0.0
            else:
                future = self._max_q(self._state(next_state, "next_state"), next_mask)
            q_new = td_update(q, reward + p.discount * future - q, p.learning_rate, p.bound)
        self._learn(x1, x2, q_new)
        return q_new

    def q_value(self, state: object, action: object) -> float:
        """Q(state, action) read from the resonating node (``initial_q`` when none is known)."""
        return self._q_coded(self._state(state, "state"), self._action(action, "action"))

    # ----------------------------------------------------------------- direct code access
    def _direct_choice(self, x1: np.ndarray, valid: np.ndarray | None) -> tuple[int | np.ndarray, int]:
        """DA's action and winner: the winner's best valid action (its action box's centre if continuous)."""
        p = self.params
        j = self._direct_search(x1, valid, verify=p.verify_margin is not None)
        if j == self.art.uncommitted:
            self.last_decision = Decision(None, p.initial_q, False)
            return (self._random_action() if self.continuous else self._random_valid(valid)), j
        return self._read_out(j, valid), j

    def _read_out(self, j: int, valid: np.ndarray | None) -> int | np.ndarray:
        """Committed node j's action: its best valid one (ties at random), or its action box's centre."""
        self.last_decision = Decision(j, self._readout()[j], False)
        if self.continuous:
            return self._box_centre(self.art.weights(ACTION)[j])
        row = self.art.weights(ACTION)[j] * valid
        return self._random_valid(valid) if row.max() <= 0.0 else self._argmax_random(row)

    def _held_winner(self, x1: np.ndarray, valid: np.ndarray | None) -> int | None:
        """At an exploring step: the DA winner when it is a held inserted rule with Q >= ``rule_hold`` (its
        knowledge is exploited, not explored), else None."""
        art, p = self.art, self.params
        if p.rule_hold is None or not art.held.any():
            return None
        j = self._direct_search(x1, valid, verify=p.verify_margin is not None)
        return j if j < art.uncommitted and art.held[j] and self._readout()[j] >= p.rule_hold else None

    def _direct_search(self, x1: np.ndarray, valid: np.ndarray | None, verify: bool) -> int:
        """DA: one search with x = (S, valid actions, (1, 0)); state vigilance with match tracking.

        ``verify`` checks each candidate's proposed action by a Q look-up (for choosing an action,
        not for max Q(s')); a candidate it rejects is reset, raising the state vigilance.
        """
        art, p = self.art, self.params
        n = art.uncommitted
        state = art.activation(STATE, x1)
        action_input = np.ones(art.channels[ACTION].field_dim) if valid is None else valid.astype(np.float64)
        choice = state.term + art.term(ACTION, action_input)
        choice += art.term(REWARD, _GREEDY_REWARD)
        ok = self._competing(state)
        choice[~ok] = -np.inf
        if verify and n > 0:
            if self.continuous:  # the Q of the steering each node proposes (its box centre), looked up
                proposed = [art.code(ACTION, self._box_centre(row)) for row in art.weights(ACTION)[:n]]
                q_of_proposed = np.array([self._q_coded(x1, x2) for x2 in proposed])
            else:
                q_of_action, _ = self._q_all(x1, valid)
                q_of_proposed = q_of_action[np.argmax(art.weights(ACTION)[:n] * valid, axis=1)]
            ok[:n] &= q_of_proposed >= self._readout()[:n] - p.verify_margin
        ok[n] = True
        return first_resonant(choice, state.match, ok, p.rho[STATE])

    def _competing(self, state: Activation) -> np.ndarray:
        """Which nodes may compete for the state: those whose box holds it by ``containment`` (and the
        uncommitted one, always). A node left out of the competition is not reset."""
        p = self.params
        ok = np.ones(self.art.uncommitted + 1, dtype=bool)
        if p.containment is not None:
            ok &= state.fit >= p.containment
        ok[-1] = True
        return ok

    def _max_q(self, y1: np.ndarray, next_mask: object) -> float:
        """max_a' Q(S', a'): a DA search on S' (no verification), or the best look-up under AE."""
        valid = None if self.continuous else self.inputs.mask(next_mask, "next_mask")
        if not self.direct:
            return float(self._q_all(y1, valid)[0].max())
        j = self._direct_search(y1, valid, verify=False)
        return self.params.initial_q if j == self.art.uncommitted else float(self._readout()[j])

    # ----------------------------------------------------------------- Q look-ups
    def _lookup(self, x1: np.ndarray, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Q(s, a) for several discrete actions in one pass: (S, onehot(a), (1, 1)), no reward choice."""
        art, p = self.art, self.params
        n = art.uncommitted
        state = art.activation(STATE, x1)
        choice = (art.weights(ACTION)[:, actions] * art.inverse_denominator(ACTION)[:, None]) * p.gamma[ACTION]
        choice += state.term[:, None]
        if p.lookup_containment:  # only boxes that contain the state answer (check_mode: containment is set)
            outside = state.fit < p.containment
            outside[n] = False
            choice[outside] = -np.inf
        nodes = np.argmax(choice, axis=0)
        if p.lookup_vigilance:
            ok = art.weights(ACTION)[:, actions] >= p.rho[ACTION]
            ok[n] = True
            resonant = ok[nodes, np.arange(actions.size)] & (state.match[nodes] >= p.rho[STATE])
            for column in np.flatnonzero(~resonant):
                nodes[column] = first_resonant(choice[:, column], state.match, ok[:, column], p.rho[STATE])
        q = self._readout()[nodes]
        q[nodes == n] = p.initial_q
        return q, nodes

    def _q_all(self, x1: np.ndarray, valid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Q(s, a) of every action (-inf where invalid) and the node each look-up read."""
        actions = np.flatnonzero(valid)
        q_valid, nodes_valid = self._lookup(x1, actions)
        q = np.full(valid.size, -np.inf)
        q[actions] = q_valid
        nodes = np.full(valid.size, self.art.uncommitted)
        nodes[actions] = nodes_valid
        return q, nodes

    def _q_coded(self, x1: np.ndarray, x2: np.ndarray) -> float:
        """Q(S, A) of one coded action: the look-up of action enumeration (continuous: the full choice)."""
        if not self.continuous:
            return float(self._lookup(x1, np.array([int(np.argmax(x2))]))[0][0])
        art, p = self.art, self.params
        n = art.uncommitted
        choice = art.choice_of((x1, x2, None))
        if p.lookup_containment:  # only boxes that contain the state answer
            outside = art.activation(STATE, x1).fit < p.containment
            outside[n] = False
            choice = np.where(outside, -np.inf, choice)
        if not p.lookup_vigilance:
            j = int(np.argmax(choice))
        else:
            ok = art.match(ACTION, x2) >= p.rho[ACTION]
            ok[n] = True
            j = first_resonant(choice, art.match(STATE, x1), ok, p.rho[STATE])
        return p.initial_q if j == n else float(self._readout()[j])

    # ----------------------------------------------------------------- learning
    def _learn(self, x1: np.ndarray, x2: np.ndarray, q_new: float) -> int:
        """Learn (S, A, (Q, 1 - Q)) into the first node that resonates on all three channels."""
        art, p = self.art, self.params
        n = art.uncommitted
        x3 = np.array([q_new, 1.0 - q_new])
        state = art.activation(STATE, x1)
        if self.continuous:
            action = art.activation(ACTION, x2)
            choice = state.term + action.term
            m2 = action.match
        else:
            a = int(np.argmax(x2))
            m2 = art.weights(ACTION)[:, a]
            choice = state.term + art.one_hot_term(ACTION, a)
        w3 = art.weights(REWARD)
        o3 = np.minimum(w3[:, 0], q_new) + np.minimum(w3[:, 1], 1.0 - q_new)
        if p.learn_reward_choice:
            choice += (o3 * art.inverse_denominator(REWARD)) * p.gamma[REWARD]
        ok = (m2 >= p.rho[ACTION]) & (o3 >= p.rho[REWARD])
        if p.q_window is not None:
            gap = q_new - self._readout()
            ok &= (gap >= p.q_window[0]) & (gap <= p.q_window[1])
        if p.rule_hold is not None:
            inside = state.fit[:n] >= 1.0
            own = art.held & inside & (m2[:n] >= p.rho[ACTION])  # a held rule's action, a state in its box
            if q_new < p.rule_hold:
                art.release(np.flatnonzero(own))  # a held rule whose own action fails loses its hold for good
                ok[:n] &= ~art.held  # the other held rules do not learn it
            else:  # a held rule learns targets of its own action in its box only
                ok[:n] &= ~art.held | own
            ok[:n] &= ~art.given | inside  # a given rule, held or released, learns only states its box contains
        ok[n] = True
        j = first_resonant(choice, state.match, ok, p.rho[STATE])
        art.learn_node((x1, x2, x3), j)
        if p.rule_hold is not None and j < n and art.held[j]:
            art.assign(REWARD, j, x3)  # its Q is the target, up as well as down; its boxes stay (the state inside)
        return j

    # ----------------------------------------------------------------- helpers
    def _state(self, state: object, name: str) -> np.ndarray:
        return self.art.complement_code(STATE, self.inputs.state(state, name).tolist())

    def _action(self, action: object, name: str) -> np.ndarray:
        checked = self.inputs.action(action, name)
        if self.continuous:
            return self.art.complement_code(ACTION, checked.tolist())
        return np.eye(self.inputs.n_actions)[checked]

    def _readout(self) -> np.ndarray:
        """Every node's Q: the lower edge of its reward box, w3[0]."""
        return self.art.weights(REWARD)[:, 0]

    def _box_centre(self, w2: np.ndarray) -> np.ndarray:
        return box_centre(w2, self.inputs.action_dim)

    def _random_action(self) -> np.ndarray:
        """A random continuous action: uniform, or on the ``explore_lattice`` points of every entry."""
        return lattice_point(self.rng.random(self.inputs.action_dim), self.params.explore_lattice)

    def _random_valid(self, valid: np.ndarray) -> int:
        return random_valid(self.rng, valid)

    def _argmax_random(self, values: np.ndarray) -> int:
        return argmax_random(self.rng, values)

    def _node(self, j: int) -> int | None:
        return None if j == self.art.uncommitted else j
