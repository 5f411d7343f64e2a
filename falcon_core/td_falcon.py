"""TD-FALCON: a fusion ART network that learns Q values by temporal differences (docs/method.md, section 2).

Actions are chosen by direct code access (DA: one search over the nodes whatever the number
of actions, the paper's method) or by action enumeration (AE: one look-up per action, in
one vectorised pass). DA works with discrete actions and with continuous action vectors.
"""

from __future__ import annotations

import os
from collections.abc import Sequence

import numpy as np

from falcon_core.agent import Decision, DiscreteAgent
from falcon_core.backends import new_kernel, resolve_backend
from falcon_core.errors import ParameterError, check_choice, check_int, fail
from falcon_core.exploration import lattice_point
from falcon_core.fusion_art import Activation, Channel, FusionART, first_resonant
from falcon_core.io import load_archive, save_archive
from falcon_core.parameters import FalconParameters, td_update, upgrade_parameters
from falcon_core.presets import default_preset, preset_values
from falcon_core.rules import Rule, check_rule, node_rules, rule_weights

STATE, ACTION, REWARD = 0, 1, 2
_GREEDY_REWARD = np.array([1.0, 0.0])  # x3 of DA selection: ask for the highest reward
ENUMERATIONS = ("shared", "literal")


class TDFalcon(DiscreteAgent):
    """A TD-FALCON agent with the verbs of an RL agent: act, learn, q_value, save, load.

    ``state_dim`` is the raw state length (values in [0, 1]); the agent complement-codes
    the entries named by ``complement_state``. Give ``n_actions`` for discrete actions or
    ``action_dim`` for continuous action vectors in [0, 1] (DA only). ``preset`` names a
    parameter set of ``falcon_core.presets`` (default: "robust" for DA, "reference" for AE);
    keyword parameters override it.

    ``backend`` chooses the implementation of the per-step path: "auto" (the compiled kernel
    when it is built, else NumPy with a warning), "compiled" or "numpy"; both make the same
    decisions. ``enumeration`` (AE with the compiled backend) is "shared" (the state's share
    of the choice computed once for all actions) or "literal" (one full search per action, as
    the original method is timed); both give the same results, at different cost.
    """

    def __init__(
        self,
        state_dim: int,
        n_actions: int | None = None,
        action_dim: int | None = None,
        selection: str = "direct",
        seed: int | None = None,
        preset: str | None = None,
        backend: str = "auto",
        enumeration: str = "shared",
        **parameters: object,
    ) -> None:
        self.state_dim = check_int("state_dim", state_dim, 1)
        self.selection = str(check_choice("selection", selection, ("direct", "enumerate")))
        if (n_actions is None) == (action_dim is None):
            raise ParameterError(
                f"n_actions={n_actions!r}, action_dim={action_dim!r}: give exactly one, "
                "n_actions for discrete actions or action_dim for continuous ones"
            )
        self.continuous = action_dim is not None
        if self.continuous and self.selection == "enumerate":
            raise ParameterError(
                "selection='enumerate' is not allowed with action_dim: action enumeration needs a finite "
                "set of actions; use n_actions, or selection='direct' for continuous actions"
            )
        self.n_actions = None if self.continuous else check_int("n_actions", n_actions, 1)
        self.action_dim = check_int("action_dim", action_dim, 1) if self.continuous else None
        self.preset = default_preset(self.selection, self.continuous) if preset is None else preset
        self.params = FalconParameters.build(preset_values(self.preset), parameters)
        p = self.params
        p.check_mode(self.selection, self.continuous)
        self._init_agent(seed, p.epsilon_start, p.epsilon_decay, p.epsilon_floor)
        action_width = self.action_dim if self.continuous else self.n_actions
        if not isinstance(p.complement_state, str) and p.complement_state is not None:
            if any(not 0 <= i < self.state_dim for i in p.complement_state):
                raise ParameterError(
                    f"complement_state={list(p.complement_state)!r} (preset {self.preset!r}) is not allowed for "
                    f"state_dim={self.state_dim}: indices must lie in [0, {self.state_dim - 1}]; pass "
                    "complement_state='all', 'none' or your own indices"
                )
        self.art = FusionART(
            [
                Channel(self.state_dim, p.alpha[0], p.beta[0], p.gamma[0], p.rho[0], p.complement_state),
                Channel(action_width, p.alpha[1], p.beta[1], p.gamma[1], p.rho[1], self.continuous),
                Channel(1, p.alpha[2], p.beta[2], p.gamma[2], p.rho[2], True),
            ],
            perfect_mismatch=p.perfect_mismatch,
        )
        self._coded: dict[tuple, np.ndarray] = {}
        # the last look-ups: ((state bytes, mask bytes, network version), Q per action, actions, winning nodes)
        self._lookups: tuple | None = None
        self._eye = None if self.continuous else np.eye(self.n_actions)
        self._ones_action = np.ones(2 * self.action_dim) if self.continuous else None
        self._mask_inputs = _MaskInputs()
        self.backend = resolve_backend(backend)
        self.enumeration = str(check_choice("enumeration", enumeration, ENUMERATIONS))
        if self.enumeration == "literal" and (self.selection != "enumerate" or self.backend != "compiled"):
            raise ParameterError(
                f"enumeration='literal' is not allowed with selection={self.selection!r} and backend="
                f"{self.backend!r}: it times action enumeration in the compiled kernel only"
            )
        self._kernel = None
        self._kernel_version = -1
        self._wins: list[int] = []  # greedy decisions each committed node has won
        self._inserted: dict[int, list[np.ndarray]] = {}  # node -> its weights (one array a channel) when inserted
        if self.backend == "compiled":
            self._kernel = new_kernel(
                "Kernel",
                self.state_dim,
                self.art.channels[STATE].indices,
                self.n_actions or 0,
                self.action_dim or 0,
                p.to_dict(),
                self.selection == "direct",
            )
            self._kernel.literal = self.enumeration == "literal"

    # ----------------------------------------------------------------- the public verbs
    @property
    def n_nodes(self) -> int:
        """Committed nodes of the network."""
        return self.art.n_nodes

    @property
    def last_decision(self) -> Decision:
        """What the last ``act`` did: the winning node (None if random), its Q, whether it explored."""
        k = self._kernel
        if k is None:
            return self._decision
        node, q = k.last_node, k.last_q
        return Decision(None if node < 0 else node, None if q != q else q, k.last_explored)

    @last_decision.setter
    def last_decision(self, decision: Decision) -> None:
        self._decision = decision

    def act(self, state: object, mask: object = None, explore: bool = True) -> int | np.ndarray:
        """Choose an action for ``state``: random with probability epsilon if ``explore``, else greedy.

        ``mask`` (discrete actions) marks the valid actions; only those are explored or exploited.
        """
        if self._kernel is not None:
            action = self._act_compiled(state, mask, explore)
            node = self._kernel.last_node
        else:
            action = self._act_numpy(state, mask, explore)
            node = self._decision.node
        if node is not None and node >= 0:
            if node >= len(self._wins):  # nodes committed since the last count
                self._wins += [0] * (self.art.n_nodes - len(self._wins))
            self._wins[node] += 1
        return action

    def _act_numpy(self, state: object, mask: object, explore: bool) -> int | np.ndarray:
        x1 = self._code_state(state, "state")
        if self.continuous:
            if explore and self.rng.random() < self.exploration.value:
                self.last_decision = Decision(None, None, True)
                return self._random_action()
            return self._act_continuous(x1)
        valid = self._mask(mask, "mask")
        if explore and self.rng.random() < self.exploration.value:
            self.last_decision = Decision(None, None, True)
            return self._random_valid(valid)
        if self.selection == "enumerate":
            q = self._q_all(x1, valid)
            best = self._argmax_random(q)
            actions, nodes = self._lookups[2], self._lookups[3]
            node = nodes[int(np.searchsorted(actions, best))]
            self.last_decision = Decision(_node(node, self.art), float(q[best]), False)
            return best
        return self._act_direct(x1, valid)

    def learn(
        self,
        state: object,
        action: object,
        reward: float,
        next_state: object,
        terminated: bool,
        next_mask: object = None,
        next_action: object = None,
        truncated: bool = False,
    ) -> float:
        """Learn one transition by the TD rule (eq 10) and return the new Q(state, action).

        ``terminated`` and ``truncated`` are Gymnasium's: the episode reached a terminal state, or
        was cut by a time limit. At a terminal step the ``terminal`` setting decides: Q := the
        reward ("direct"), or a TD step with max Q(s') := the reward ("bootstrap") or 0
        ("absorbing"). A truncated step is terminal too under ``timeout="terminal"`` (the paper's
        time-out, a failure), and an ordinary TD step from ``next_state`` and ``next_mask`` under
        ``timeout="bootstrap"``. SARSA needs ``next_action``.
        """
        done = bool(terminated) or (bool(truncated) and self.params.timeout == "terminal")
        if self._kernel is not None:
            q_new = self._learn_compiled(state, action, reward, next_state, done, next_mask, next_action)
        else:
            q_new = self._learn_numpy(state, action, reward, next_state, done, next_mask, next_action)
        return q_new

    def _learn_numpy(
        self,
        state: object,
        action: object,
        reward: float,
        next_state: object,
        done: bool,
        next_mask: object,
        next_action: object,
    ) -> float:
        p = self.params
        x1 = self._code_state(state, "state")
        x2 = self._code_action(action)
        reward = _checked_reward(reward)
        q = self._q_coded(x1, x2)
        if done and p.terminal == "direct":
            q_new = min(1.0, max(0.0, reward))
            self._learn(x1, x2, q_new)
            return q_new
        if done:
            future = reward if p.terminal == "bootstrap" else 0.0
        else:
            y1 = self._code_state(next_state, "next_state")
            if p.td_rule == "sarsa":
                if next_action is None:
                    raise ParameterError("next_action=None is not allowed with td_rule='sarsa': pass the next action")
                future = self._q_coded(y1, self._code_action(next_action))
            else:
                future = self._max_q(y1, next_mask)
        td = reward + p.discount * future - q
        q_new = td_update(q, td, p.learning_rate, p.bound)
        self._learn(x1, x2, q_new)
        return q_new

    def q_value(self, state: object, action: object) -> float:
        """Q(state, action) read from the resonating node (``initial_q`` when none is known)."""
        if self._kernel is not None:
            self._sync_kernel()
            q = self._kernel.q_value(state, action)
            if q != q:
                q = self._kernel.q_value(self._checked_state(state, "state"), self._checked_action(action))
            return q
        return self._q_coded(self._code_state(state, "state"), self._code_action(action))

    # ----------------------------------------------------------------- knowledge in and out
    @property
    def wins(self) -> np.ndarray:
        """How many greedy decisions each committed node has won (saved with the agent)."""
        counts = np.zeros(self.art.n_nodes, dtype=np.int64)
        counts[: len(self._wins)] = self._wins[: self.art.n_nodes]
        return counts

    def restore_wins(self, counts: np.ndarray) -> None:
        """Set the per-node win counts back to ``counts`` (after decisions that should not count)."""
        self._wins = [int(c) for c in counts]

    def rules(
        self,
        feature_names: Sequence[str] = (),
        action_names: Sequence[str] = (),
        feature_ranges: Sequence[tuple[float, float]] = (),
    ) -> list[Rule]:
        """One IF-THEN rule per committed node, in node order (``str(rule)`` is its one-line text).

        ``feature_names`` name the raw state values (``group=value`` for one-hot categories);
        ``action_names`` the discrete actions or the continuous action dimensions;
        ``feature_ranges`` the values each feature can take (bounds beyond them are not written).
        """
        if feature_names and len(feature_names) != self.state_dim:
            raise fail("feature_names", list(feature_names), f"{self.state_dim} names, one per state value")
        width = self.action_dim if self.continuous else self.n_actions
        if action_names and len(action_names) != width:
            raise fail("action_names", list(action_names), f"{width} names")
        weights = [self.art.weights(k) for k in range(3)]
        complement = self.art.channels[STATE].indices
        return node_rules(
            weights, self.state_dim, complement, self.action_dim, self.wins, feature_names, action_names, feature_ranges
        )

    def insert_rules(self, rules: Sequence[Rule]) -> None:
        """Commit one node per rule (state box, action, Q), after the nodes already there.

        Every rule is checked first, so a bad one leaves the network as it was. The agent then
        learns on as usual, refining the inserted nodes and adding its own.
        """
        complement = self.art.channels[STATE].indices
        for index, rule in enumerate(rules, start=1):
            if self.continuous != isinstance(rule.action, tuple):
                raise ParameterError(f"rule {index}: its action does not fit this agent's action channel")
            check_rule(rule, index, self.state_dim, complement, None if self.continuous else self.n_actions)
        rows = [rule_weights(r, self.state_dim, complement, self.n_actions, self.action_dim) for r in rules]
        counts = [int(c) for c in self.wins]  # one per node already there
        old = [np.array(self.art.weights(k)) for k in range(3)]
        new = [np.vstack([old[k][:-1], *[row[k][None, :] for row in rows], old[k][-1:]]) for k in range(3)]
        self.art.set_weights(new)
        self._wins = counts + [0] * len(rows)
        for offset, row in enumerate(rows):
            self._inserted[len(counts) + offset] = [np.array(w) for w in row]

    def rule_fates(self) -> list[tuple[int, str]]:
        """What learning did to each inserted rule, in insertion order: (node, fate).

        "abandoned": its node never won a greedy decision; "unchanged": it won and its weights
        are those it was inserted with; "refined": it won and learning moved its weights.
        """
        fates, wins = [], self.wins
        for node, weights in self._inserted.items():
            if wins[node] == 0:
                fate = "abandoned"
            elif all(np.array_equal(self.art.weights(k)[node], weights[k]) for k in range(3)):
                fate = "unchanged"
            else:
                fate = "refined"
            fates.append((node, fate))
        return fates

    # ----------------------------------------------------------------- direct code access
    def _act_direct(self, x1: np.ndarray, valid: np.ndarray) -> int:
        j = self._direct_search(x1, valid, verify=self.params.verify_margin is not None)
        if j == self.art.uncommitted:
            self.last_decision = Decision(None, self.params.initial_q, False)
            return self._random_valid(valid)
        row = self.art.weights(ACTION)[j] * valid
        self.last_decision = Decision(j, self._readout()[j], False)
        if row.max() <= 0.0:
            return self._random_valid(valid)
        return int(self._argmax_random(row))

    def _act_continuous(self, x1: np.ndarray) -> np.ndarray:
        j = self._direct_search(x1, None, verify=self.params.verify_margin is not None)
        if j == self.art.uncommitted:
            self.last_decision = Decision(None, self.params.initial_q, False)
            return self._random_action()
        self.last_decision = Decision(j, self._readout()[j], False)
        return self._box_centre(self.art.weights(ACTION)[j])

    def _random_action(self) -> np.ndarray:
        """A random continuous action: uniform, or on the ``explore_lattice`` points of every entry."""
        return lattice_point(self.rng.random(self.action_dim), self.params.explore_lattice)

    def _competing(self, state: Activation) -> np.ndarray:
        """Which nodes (and the uncommitted one, always) may compete for the state: containment (a node
        left out of the competition is not reset)."""
        p = self.params
        ok = np.ones(self.art.uncommitted + 1, dtype=bool)
        if p.containment is not None:
            ok &= state.fit >= p.containment
        ok[-1] = True
        return ok

    def _direct_search(self, x1: np.ndarray, valid: np.ndarray | None, verify: bool) -> int:
        """DA: one search with x = (S, valid actions, (1, 0)); state vigilance with match tracking.

        ``verify`` checks each candidate's proposed action by a Q look-up (for choosing an action,
        not for max Q(s')); a candidate it rejects is reset, raising the state vigilance.
        """
        art, p = self.art, self.params
        n = art.uncommitted
        state = art.activation(STATE, x1)
        action_input = self._ones_action if valid is None else self._mask_inputs[valid.tobytes()]
        choice = state.term + art.term(ACTION, action_input)
        choice += art.term(REWARD, _GREEDY_REWARD)
        ok = self._competing(state)
        choice[~ok] = -np.inf
        if verify and n > 0:
            if self.continuous:  # the Q of the steering each node proposes (its box centre), looked up
                proposed = [self.art.code(ACTION, self._box_centre(row)) for row in art.weights(ACTION)[:n]]
                q_of_proposed = np.array([self._q_coded(x1, x2) for x2 in proposed])
            else:
                q_of_action = self._q_all(x1, valid)
                q_of_proposed = q_of_action[np.argmax(art.weights(ACTION)[:n] * valid, axis=1)]
            ok[:n] &= q_of_proposed >= self._readout()[:n] - p.verify_margin
        ok[n] = True
        return first_resonant(choice, state.match, ok, p.rho[STATE])[0]

    def _max_q(self, y1: np.ndarray, next_mask: object) -> float:
        if self.selection == "enumerate":
            return float(self._q_all(y1, self._mask(next_mask, "next_mask")).max())
        valid = None if self.continuous else self._mask(next_mask, "next_mask")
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
            if not resonant.all():
                for column in np.flatnonzero(~resonant):
                    nodes[column] = first_resonant(choice[:, column], state.match, ok[:, column], p.rho[STATE])[0]
        q = self._readout()[nodes]
        q[nodes == n] = p.initial_q
        return q, nodes

    def _q_all(self, x1: np.ndarray, valid: np.ndarray) -> np.ndarray:
        """Q(s, a) of every action (-inf where invalid), reused until the network changes."""
        key = (x1.tobytes(), valid.tobytes(), self.art.version)
        if self._lookups is not None and self._lookups[0] == key:
            return self._lookups[1]
        actions = np.flatnonzero(valid)
        q_valid, nodes = self._lookup(x1, actions)
        q = np.full(self.n_actions, -np.inf)
        q[actions] = q_valid
        self._lookups = (key, q, actions, nodes)
        return q

    def _q_coded(self, x1: np.ndarray, x2: np.ndarray) -> float:
        if not self.continuous:
            action = int(np.argmax(x2))
            if self._lookups is not None and self._lookups[0][0] == x1.tobytes():
                key, q, _, _ = self._lookups
                if key[2] == self.art.version and q[action] > -np.inf:
                    return float(q[action])
            q, _ = self._lookup(x1, np.array([action]))
            return float(q[0])
        art, p = self.art, self.params
        n = art.uncommitted
        choice = art.choice_of((x1, x2, None))
        if not p.lookup_vigilance:
            j = int(np.argmax(choice))
        else:
            ok = art.match(ACTION, x2) >= p.rho[ACTION]
            ok[n] = True
            j, _ = first_resonant(choice, art.match(STATE, x1), ok, p.rho[STATE])
        return p.initial_q if j == n else float(self._readout()[j])

    # ----------------------------------------------------------------- learning
    def _learn(self, x1: np.ndarray, x2: np.ndarray, q_new: float) -> int:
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
        ok[n] = True
        j, overwrite = first_resonant(choice, state.match, ok, p.rho[STATE], p.perfect_mismatch)
        return art.learn_node((x1, x2, x3), j, overwrite)

    # ----------------------------------------------------------------- the compiled backend
    def _sync_kernel(self) -> None:
        """Rebind the kernel when the network changed outside it (growth, set_weights, direct use)."""
        art = self.art
        if art.version != self._kernel_version:
            weights, norms, inverses = art.storage()
            self._kernel.bind(list(weights), list(norms), list(inverses), art.n_nodes)
            self._kernel_version = art.version

    def _act_compiled(self, state: object, mask: object, explore: bool) -> int | np.ndarray:
        self._sync_kernel()
        kernel = self._kernel
        action = kernel.act(state, mask, self.rng, explore, self.exploration.value)
        if action is None:  # an input not in the kernel's form: check it (raising if it is invalid), convert
            state = self._checked_state(state, "state")
            mask = None if self.continuous else self._mask(mask, "mask")
            action = kernel.act(state, mask, self.rng, explore, self.exploration.value)
        return action

    def _learn_compiled(
        self,
        state: object,
        action: object,
        reward: float,
        next_state: object,
        done: bool,
        next_mask: object,
        next_action: object,
    ) -> float:
        art, kernel = self.art, self._kernel
        if art.reserve(art.n_nodes + 2):  # a commit writes the next uncommitted row
            self._kernel_version = -1  # new arrays: bind them
        self._sync_kernel()
        reward = _checked_reward(reward)
        done = bool(done)
        q_new = kernel.learn(state, action, reward, next_state, done, next_mask, next_action)
        if q_new != q_new:  # an input not in the kernel's form: check it (raising if it is invalid), convert
            state = self._checked_state(state, "state")
            action = self._checked_action(action)
            if not done:
                next_state = self._checked_state(next_state, "next_state")
                if self.params.td_rule == "sarsa":
                    if next_action is None:
                        raise ParameterError(
                            "next_action=None is not allowed with td_rule='sarsa': pass the next action"
                        )
                    next_action = self._checked_action(next_action)
                elif not self.continuous:
                    next_mask = self._mask(next_mask, "next_mask")
            q_new = kernel.learn(state, action, reward, next_state, done, next_mask, next_action)
        if kernel.n != art.n_nodes:
            art.committed(kernel.n)
        art.version += 1
        self._kernel_version = art.version
        return q_new

    def _checked_state(self, state: object, name: str) -> np.ndarray:
        """The raw state as a contiguous float64 vector, or the error that names what is wrong."""
        return np.ascontiguousarray(self.art.code(STATE, state, name)[: self.state_dim])

    def _checked_action(self, action: object) -> int | np.ndarray:
        coded = self._code_action(action)
        return np.ascontiguousarray(coded[: self.action_dim]) if self.continuous else int(action)

    # ----------------------------------------------------------------- helpers
    def _code_state(self, state: object, name: str) -> np.ndarray:
        """The complement-coded state, cached for the few raw states a step presents again."""
        raw = state if isinstance(state, np.ndarray) else np.asarray(state, dtype=np.float64)
        key = (raw.tobytes(), raw.dtype.str, raw.shape)
        coded = self._coded.get(key)
        if coded is None:
            coded = self.art.code(STATE, raw, name)
            if len(self._coded) >= 4:
                del self._coded[next(iter(self._coded))]
            self._coded[key] = coded
        return coded

    def _readout(self) -> np.ndarray:
        """Every node's Q: the lower edge of its reward box, w3[0]."""
        return self.art.weights(REWARD)[:, 0]

    def _box_centre(self, w2: np.ndarray) -> np.ndarray:
        d = self.action_dim
        return np.clip(0.5 * (w2[:d] + 1.0 - w2[d:]), 0.0, 1.0)

    def _code_action(self, action: object) -> np.ndarray:
        if self.continuous:
            return self.art.code(ACTION, action, "action")
        if isinstance(action, (bool, np.bool_)) or not isinstance(action, (int, np.integer)):
            raise fail("action", action, f"an integer in [0, {self.n_actions - 1}]")
        if not 0 <= action < self.n_actions:
            raise fail("action", action, f"an integer in [0, {self.n_actions - 1}]")
        return self._eye[int(action)]

    # ----------------------------------------------------------------- persistence
    def save(self, path: str | os.PathLike) -> None:
        """Save the agent (parameters, network, random state, schedule) to a ``.npz`` file."""
        header = {
            "class": "TDFalcon",
            "state_dim": self.state_dim,
            "n_actions": self.n_actions,
            "action_dim": self.action_dim,
            "selection": self.selection,
            "seed": self.seed,
            "preset": self.preset,
            "parameters": self.params.to_dict(),
            "rng_state": self.rng.bit_generator.state,
            "trial": self.exploration.trial,
            "context": self.context,
        }
        arrays = {f"w{k}": np.array(self.art.weights(k)) for k in range(3)}
        arrays["wins"] = self.wins
        arrays["inserted_nodes"] = np.array(list(self._inserted), dtype=np.int64)
        for k in range(3):
            width = self.art.channels[k].field_dim
            arrays[f"inserted_w{k}"] = np.array([w[k] for w in self._inserted.values()]).reshape(-1, width)
        save_archive(path, header, arrays)

    @classmethod
    def load(cls, path: str | os.PathLike) -> TDFalcon:
        """Load an agent saved by ``save``; it makes exactly the decisions the saved one would."""
        return cls.from_archive(*load_archive(path, "TDFalcon"))

    @classmethod
    def from_archive(cls, header: dict, arrays: dict[str, np.ndarray]) -> TDFalcon:
        """The agent of an archive's header and arrays (as ``falcon_core.io.load_archive`` reads them)."""
        params = upgrade_parameters(header["parameters"])
        for name in ("alpha", "beta", "gamma", "rho", "q_window"):
            if params.get(name) is not None:
                params[name] = tuple(params[name])
        if isinstance(params.get("complement_state"), list):
            params["complement_state"] = tuple(params["complement_state"])
        agent = cls(
            header["state_dim"],
            n_actions=header["n_actions"],
            action_dim=header["action_dim"],
            selection=header["selection"],
            seed=header["seed"],
            preset=header["preset"],
            **params,
        )
        agent.art.set_weights([arrays[f"w{k}"] for k in range(3)])
        wins = arrays.get("wins", np.zeros(agent.art.n_nodes, dtype=np.int64))  # version 0.1 kept no counts
        agent._wins = [int(v) for v in wins]
        inserted = arrays.get("inserted_nodes", np.zeros(0, dtype=np.int64))  # kept since version 0.3
        agent._inserted = {int(n): [arrays[f"inserted_w{k}"][i] for k in range(3)] for i, n in enumerate(inserted)}
        agent.rng.bit_generator.state = header["rng_state"]
        agent.exploration.trial = int(header["trial"])
        agent.context = dict(header.get("context") or {})
        return agent


class _MaskInputs(dict):
    """The float action-channel input of each boolean mask (keyed by its bytes), made on first use."""

    def __missing__(self, key: bytes) -> np.ndarray:
        value = np.frombuffer(key, dtype=bool).astype(np.float64)
        self[key] = value
        return value


def _checked_reward(reward: object) -> float:
    """The reward as a float in [0, 1], or the error: the bounded Q rule learns values in [0, 1] only."""
    try:
        value = float(reward)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        value = float("nan")
    if not 0.0 <= value <= 1.0:
        raise fail("reward", reward, "a number in [0, 1] (TD-FALCON's Q values and rewards lie in [0, 1])")
    return value


def _node(index: int, art: FusionART) -> int | None:
    return None if index == art.uncommitted else int(index)
