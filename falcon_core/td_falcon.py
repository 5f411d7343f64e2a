"""TD-FALCON: a fusion ART network that learns Q values by temporal differences (docs/method.md, section 2).

Actions are chosen by direct code access (DA: one search over the nodes whatever the number
of actions, the paper's method) or by action enumeration (AE: one look-up per action, in
one vectorised pass). DA works with discrete actions and with continuous action vectors.
``TDFalcon`` is the API: it checks its arguments, builds the network and hands every step to
a backend (``falcon_core.backends``), the NumPy reference or the compiled kernel.
"""

from __future__ import annotations

import os
from collections.abc import Sequence

import numpy as np

from falcon_core.agent import Decision, DiscreteAgent
from falcon_core.backends import falcon_backend, node_arrays, resolve_backend
from falcon_core.errors import ParameterError, check_choice, check_int
from falcon_core.fusion_art import Channel, FusionART, check_channel_size
from falcon_core.inputs import Inputs, check_flag, check_no_exclusion
from falcon_core.io import AgentFileError, read_agent, save_archive, stored_array
from falcon_core.loops import LoopBreaker
from falcon_core.parameters import FalconParameters, upgrade_parameters
from falcon_core.presets import default_preset, preset_values
from falcon_core.rules import Rule, node_rules, rule_fates, rules_weights

STATE, ACTION, REWARD = 0, 1, 2
ENUMERATIONS = ("shared", "literal")
MARKS = ("wins", "held", "released", "inserted_nodes")  # the per-node arrays of an archive beside the weights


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
    the original method is timed: the benchmark's switch); both give the same results, at
    different cost.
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
        check_channel_size("state_dim", self.state_dim)
        check_channel_size("action_dim" if self.continuous else "n_actions", self.action_dim or self.n_actions)
        self.preset = default_preset(self.selection, self.continuous) if preset is None else preset
        self.params = p = FalconParameters.build(preset_values(self.preset), parameters)
        p.check_mode(self.selection, self.continuous)
        self._init_agent(seed, p.epsilon_start, p.epsilon_decay, p.epsilon_floor)
        if not isinstance(p.complement_state, str) and p.complement_state is not None:
            if any(not 0 <= i < self.state_dim for i in p.complement_state):
                raise ParameterError(
                    f"complement_state={list(p.complement_state)!r} (preset {self.preset!r}) is not allowed for "
                    f"state_dim={self.state_dim}: indices must lie in [0, {self.state_dim - 1}]; pass "
                    "complement_state='all', 'none' or your own indices"
                )
        self.backend = resolve_backend(backend)
        self.art = FusionART(
            [
                Channel(self.state_dim, p.alpha[0], p.beta[0], p.gamma[0], p.rho[0], p.complement_state),
                Channel(
                    self.action_dim or self.n_actions, p.alpha[1], p.beta[1], p.gamma[1], p.rho[1], self.continuous
                ),
                Channel(1, p.alpha[2], p.beta[2], p.gamma[2], p.rho[2], True),
            ],
            arrays=node_arrays(self.backend),
        )
        self.enumeration = str(check_choice("enumeration", enumeration, ENUMERATIONS))
        if self.enumeration == "literal" and (self.selection != "enumerate" or self.backend != "compiled"):
            raise ParameterError(
                f"enumeration='literal' is not allowed with selection={self.selection!r} and backend="
                f"{self.backend!r}: it times action enumeration in the compiled kernel only"
            )
        self.inputs = Inputs(self.state_dim, self.n_actions, self.action_dim)  # the checks of what act and learn get
        self._timeout_ends = p.timeout == "terminal"
        self._inserted: dict[int, list[np.ndarray]] = {}  # node -> its weights (one array a channel) when inserted
        self._backend = falcon_backend(self)
        self.loops = None if p.loop_break is None else LoopBreaker(p.loop_break)  # the episode's memory
        self._broken: Decision | None = None  # the last decision, when the loop breaker replaced it

    # ----------------------------------------------------------------- the public verbs
    @property
    def n_nodes(self) -> int:
        """Committed nodes of the network."""
        return self.art.n_nodes

    @property
    def last_decision(self) -> Decision:
        """What the last ``act`` did: the winning node (None if random), its Q, whether it explored."""
        return self._broken or self._backend.last_decision

    def act(self, state: object, mask: object = None, explore: bool = True) -> int | np.ndarray:
        """Choose an action for ``state``: random with probability epsilon if ``explore``, else greedy.

        ``mask`` (discrete actions) marks the valid actions; only those are explored or exploited. A
        continuous agent cannot exclude actions: it takes None or a mask that marks every entry valid (an
        environment's mask of its discrete moves, all allowed), and refuses one that excludes any.
        """
        if self.continuous and mask is not None:
            check_no_exclusion("mask", mask)
        action = self._backend.act(state, mask, explore)
        if self.loops is None:
            return action
        taken = self.loops.decide(state, action, self._all_valid if mask is None else mask, self.rng)
        self._broken = None if taken == action else Decision(None, None, True)
        return taken

    def begin_episode(self) -> None:
        """Forget the episode's (state, action) pairs (``loop_break``): a new episode starts. ``learn`` does this at
        an episode's end; call it where an episode starts without learning (a greedy evaluation)."""
        if self.loops is not None:
            self.loops.begin()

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
        """Learn one transition by the TD rule (eq 10) and return the new Q(state, action).

        ``terminated`` and ``truncated`` are Gymnasium's: the episode reached a terminal state, or
        was cut by a time limit. At a terminal step the ``terminal`` setting decides: Q := the
        reward ("direct"), or a TD step with max Q(s') := the reward ("bootstrap") or 0
        ("absorbing"). A truncated step is terminal too under ``timeout="terminal"`` (the paper's
        time-out, a failure), and an ordinary TD step from ``next_state`` and ``next_mask`` under
        ``timeout="bootstrap"``.
        """
        if terminated is not True and terminated is not False:  # the check only where it is not a plain bool
            terminated = check_flag("terminated", terminated)
        if truncated is not True and truncated is not False:
            truncated = check_flag("truncated", truncated)
        done = terminated or (truncated and self._timeout_ends)
        if self.continuous and next_mask is not None:
            check_no_exclusion("next_mask", next_mask)
        if self.loops is not None and (terminated or truncated):
            self.loops.begin()
        return self._backend.learn(state, action, reward, next_state, done, next_mask)

    def q_value(self, state: object, action: object) -> float:
        """Q(state, action) read from the resonating node (``initial_q`` when none is known)."""
        return self._backend.q_value(state, action)

    # ----------------------------------------------------------------- knowledge in and out
    @property
    def wins(self) -> np.ndarray:
        """How many greedy decisions each committed node has won (saved with the agent)."""
        return self.art.wins.copy()

    def restore_wins(self, counts: np.ndarray) -> None:
        """Set the per-node win counts back to ``counts`` (after decisions that should not count)."""
        self.art.set_wins(counts)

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
        rows = rules_weights(rules, self.state_dim, complement, self.n_actions, self.action_dim)
        n, held, released = (
            self.art.n_nodes,
            np.flatnonzero(self.art.held),
            np.flatnonzero(self.art.given & ~self.art.held),
        )
        old = [np.array(self.art.weights(k)) for k in range(3)]
        new = [np.vstack([old[k][:-1], *[row[k][None, :] for row in rows], old[k][-1:]]) for k in range(3)]
        self.art.set_weights(new, wins=[*self.wins, *[0] * len(rows)])
        self.art.hold([*held, *range(n, n + len(rows))])  # trusted while their Q holds (``rule_hold``)
        self.art.release(released)
        for offset, row in enumerate(rows):
            self._inserted[n + offset] = [np.array(w) for w in row]

    def rule_fates(self) -> list[tuple[int, str]]:
        """What learning did to each inserted rule, in insertion order: (node, fate), the fate
        "abandoned" (never won a greedy decision), "unchanged" or "refined" (learning moved it)."""
        return rule_fates(self._inserted, [self.art.weights(k) for k in range(3)], self.wins)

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
        arrays["held"] = np.flatnonzero(self.art.held)
        arrays["released"] = np.flatnonzero(self.art.given & ~self.art.held)
        arrays["inserted_nodes"] = np.array(list(self._inserted), dtype=np.int64)
        for k in range(3):
            width = self.art.channels[k].field_dim
            arrays[f"inserted_w{k}"] = np.array([w[k] for w in self._inserted.values()]).reshape(-1, width)
        save_archive(path, header, arrays)

    @classmethod
    def load(cls, path: str | os.PathLike) -> TDFalcon:
        """Load an agent saved by ``save``; it makes exactly the decisions the saved one would."""
        return read_agent(path, cls.from_archive, "TDFalcon")

    @classmethod
    def from_archive(cls, header: dict, arrays: dict[str, np.ndarray]) -> TDFalcon:
        """The agent of an archive's header and arrays (as ``falcon_core.io.load_archive`` reads them)."""
        params = upgrade_parameters(header["parameters"])
        agent = cls(
            header["state_dim"],
            n_actions=header["n_actions"],
            action_dim=header["action_dim"],
            selection=header["selection"],
            seed=header["seed"],
            preset=header["preset"],
            **params,
        )
        widths = [channel.field_dim for channel in agent.art.channels]
        weights = [stored_array(arrays, f"w{k}", "f", (None, widths[k]), 0.0, 1.0) for k in range(3)]
        rows = {w.shape[0] for w in weights}
        if len(rows) != 1 or min(rows) < 1:
            raise AgentFileError(f"the weight arrays have {sorted(rows)} rows, expected one count >= 1 for all three")
        n = rows.pop() - 1
        empty = {"wins": np.zeros(n, dtype=np.int64)}  # 0.1 kept no counts; the rest is kept since version 0.3
        marks = {name: arrays.get(name, empty.get(name, np.zeros(0, dtype=np.int64))) for name in MARKS}
        wins = stored_array(marks, "wins", "i", (n,), 0)
        held, released, inserted = (stored_array(marks, name, "i", (None,), 0, n - 1) for name in MARKS[1:])
        agent.art.set_weights(weights, wins=wins)
        agent.art.hold(held)
        agent.art.release(released)
        given = {f"inserted_w{k}": arrays.get(f"inserted_w{k}", np.zeros((0, widths[k]))) for k in range(3)}
        rows_in = [stored_array(given, f"inserted_w{k}", "f", (inserted.size, widths[k]), 0.0, 1.0) for k in range(3)]
        agent._inserted = {int(node): [rows_in[k][i] for k in range(3)] for i, node in enumerate(inserted)}
        agent.rng.bit_generator.state = header["rng_state"]
        agent.exploration.trial = check_int("trial", header["trial"], 0)
        agent.context = dict(header.get("context") or {})
        return agent
