"""TD-FALCON: a fusion ART network that learns Q values by temporal differences (docs/explanation/method.md, section 2).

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

from falcon_core import falcon_archive
from falcon_core.agent import Decision, DiscreteAgent
from falcon_core.backends import falcon_backend, loop_memory, node_arrays, resolve_backend
from falcon_core.errors import ParameterError, check_choice, check_int
from falcon_core.fusion_art import Channel, FusionART, check_channel_size
from falcon_core.inputs import Inputs, check_flag, check_no_exclusion, reward_map
from falcon_core.io import read_agent, save_archive
from falcon_core.parameters import PARAMETER_NAMES, PRESET, FalconParameters, Preset
from falcon_core.presets import default_preset, preset_values
from falcon_core.rules import Rule, node_rules, rule_fates, rules_weights

STATE, ACTION, REWARD = 0, 1, 2
ENUMERATIONS = ("shared", "literal")


def action_sizes(selection: str, n_actions: object, action_dim: object) -> tuple[bool, int | None, int | None]:
    """Whether the actions are continuous, and ``n_actions`` or ``action_dim`` checked: exactly one is given."""
    if (n_actions is None) == (action_dim is None):
        raise ParameterError(
            f"n_actions={n_actions!r}, action_dim={action_dim!r}: give exactly one, "
            "n_actions for discrete actions or action_dim for continuous ones"
        )
    if action_dim is not None and selection == "enumerate":
        raise ParameterError(
            "selection='enumerate' is not allowed with action_dim: action enumeration needs a finite "
            "set of actions; use n_actions, or selection='direct' for continuous actions"
        )
    name, size = ("n_actions", n_actions) if action_dim is None else ("action_dim", action_dim)
    checked = check_int(name, size, 1)
    check_channel_size(name, checked)
    return (False, checked, None) if action_dim is None else (True, None, checked)


def check_complement(complement: object, state_dim: int, preset: str) -> None:
    """Refuse complement-coded state indices outside the state."""
    if not isinstance(complement, str) and complement is not None:
        if any(not 0 <= i < state_dim for i in complement):  # type: ignore[attr-defined]
            raise ParameterError(
                f"complement_state={list(complement)!r} (preset {preset!r}) is not allowed for "  # type: ignore
                f"state_dim={state_dim}: indices must lie in [0, {state_dim - 1}]; pass "
                "complement_state='all', 'none' or your own indices"
            )


def check_enumeration(enumeration: object, selection: str, backend: str) -> str:
    """``enumeration`` checked: "literal" times action enumeration in the compiled kernel only."""
    chosen = str(check_choice("enumeration", enumeration, ENUMERATIONS))
    if chosen == "literal" and (selection != "enumerate" or backend != "compiled"):
        raise ParameterError(
            f"enumeration='literal' is not allowed with selection={selection!r} and backend="
            f"{backend!r}: it times action enumeration in the compiled kernel only"
        )
    return chosen


def network(state_dim: int, action_size: int, continuous: bool, p: FalconParameters, backend: str) -> FusionART:
    """The three-channel fusion ART network of an agent (state, action, reward), on the backend's owner."""
    return FusionART(
        [
            Channel(state_dim, p.alpha[0], p.beta[0], p.gamma[0], p.rho[0], p.complement_state),
            Channel(action_size, p.alpha[1], p.beta[1], p.gamma[1], p.rho[1], continuous),
            Channel(1, p.alpha[2], p.beta[2], p.gamma[2], p.rho[2], True),
        ],
        arrays=node_arrays(backend),
    )


class TDFalcon(DiscreteAgent):
    """A TD-FALCON agent with the verbs of an RL agent: act, learn, q_value, save, load.

    Args:
        state_dim: The raw state's length (values in [0, 1]); the agent complement-codes the entries
            ``complement_state`` names.
        n_actions: The number of discrete actions; give it or ``action_dim``, not both.
        action_dim: The length of a continuous action vector in [0, 1] (direct code access only).
        selection: "direct" (direct code access: one search over the nodes picks the action) or
            "enumerate" (action enumeration: one look-up per action, the original TD-FALCON).
        seed: The seed of the agent's one random generator (exploration, ties), an integer >= 0; None draws
            one.
        preset: A named parameter set of ``falcon_core.presets``: "robust" (the default for direct code
            access), "paper", "reference" (the default for enumeration), "continuous" (the default for
            continuous actions), "noisy", "knowledge", or a world preset ("grid", "grid-map", "moves",
            "steering"). Every parameter below that is given overrides the preset's value.
        backend: The per-step path: "auto" (the compiled kernel when built, else NumPy with a warning),
            "compiled" or "numpy"; both make the same decisions.
        enumeration: Action enumeration, compiled: "shared" (the state's share of the choice computed once for
            all actions) or "literal" (one search per action, as the original method is timed): same results.
        alpha: Choice parameters (state, action, reward), > 0. Default (0.1, 0.001, 0.001), or the
            preset's.
        beta: Learning rates, in [0, 1]. Default (1.0, 1.0, 1.0), or the preset's.
        gamma: Choice contributions, >= 0, not all zero. Default (1 / 3, 1 / 3, 1 / 3), or the preset's.
        rho: Baseline vigilances, in [0, 1]. Default (0.25, 0.2, 0.75), or the preset's.
        learning_rate: TD learning rate alpha of the Q update, in [0, 1]. Default 0.5, or the preset's.
        discount: TD discount gamma, in [0, 1]. Default 0.9, or the preset's.
        initial_q: Q of a state-action pair nothing is known about, in [0, 1]. Default 0.5, or the
            preset's.
        reward_range: (low, high): the range the world's rewards lie in, low < high; each is learned as
            (r - low) / (high - low) and one outside is refused; None: rewards lie in [0, 1] as they
            are. Default None, or the preset's.
        reward_mapping: "range" (the map above) or "discounted" (that map times 1 - discount: a reward
            given at every step, such as a survival task's, then keeps the discounted return, and Q,
            inside [0, 1]). Default "range", or the preset's.
        bound: The Q update: "upper" Q + a TD (1 - Q) (the paper's bounded rule), "both" (that for TD >=
            0, Q + a TD Q for TD < 0: a high Q can fall), "none" Q + a TD; each clipped to [0, 1].
            Default "upper", or the preset's.
        timeout: A truncated step (a time limit): "terminal" (learned as an end of the episode, the
            paper's failure) or "bootstrap" (a TD step from the next state: a time limit is not a
            state). Default "terminal", or the preset's.
        terminal: At a terminal step: "direct" (Q := the reward), "bootstrap" (TD step with max Q(s') :=
            the reward: 1 at a goal) or "absorbing" (TD step with max Q(s') := 0). Default "direct", or
            the preset's.
        learn_reward_choice: Reward channel in the choice of the node to learn into. Default True, or
            the preset's.
        lookup_vigilance: State and action vigilance in Q look-ups. Default True, or the preset's.
        complement_state: Raw state entries to complement-code: "all", "none" or indices. Default "all",
            or the preset's.
        verify_margin: DA: reject a candidate whose proposed action's looked-up Q is below its own Q
            minus this, >= 0; None: no verification (the default: it aliases, see docs/explanation/method.md).
            Default None, or the preset's.
        lookup_containment: Q(s, a) look-ups read only nodes whose state box holds s by ``containment``.
            Default False, or the preset's.
        containment: DA: only nodes whose state box holds the input by this much compete, in [0, 1];
            None: every node competes. Default 0.95, or the preset's.
        q_window: (low, high): a node learns a target only within this of its Q. Default (-0.10, 0.20),
            or the preset's.
        rule_hold: DA: an inserted rule's node holds while its Q >= this, in [0, 1]: a held winner is
            exploited even at an exploring step, and learns only states its box contains (it never
            widens); once its Q falls below this it is released for good; None: inserted nodes are
            ordinary nodes. Default None, or the preset's.
        loop_break: Discrete actions: a decision that would repeat a run of this many consecutive
            (state, action) pairs already taken in the episode takes a random other valid action
            instead, >= 1; None: no memory of the episode (see falcon_core.loops). Default None, or the
            preset's.
        explore_lattice: Continuous actions: random actions take one of this many evenly spaced values
            (0 to 1) in every entry, >= 2; None: uniform in [0, 1]. Default None, or the preset's.
        epsilon_start: First exploration rate, in [0, 1]. Default 0.5, or the preset's.
        epsilon_decay: Fall of the exploration rate per trial, >= 0. Default 0.0005, or the preset's.
        epsilon_floor: Lowest exploration rate, in [0, epsilon_start]. Default 0.005, or the preset's.
        exploration_fraction: Where the run's budget is known (the lab's trials, ``learn(total_timesteps)``):
            epsilon falls to its floor over this fraction of it, in (0, 1]; None: by epsilon_decay per trial.
            Default 0.33 (0.0005 a trial over 3000 trials), or the preset's.

    ``TDFalcon(**agent.get_params())`` rebuilds an agent."""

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
        *,
        alpha: Sequence[float] | Preset = PRESET,
        beta: Sequence[float] | Preset = PRESET,
        gamma: Sequence[float] | Preset = PRESET,
        rho: Sequence[float] | Preset = PRESET,
        learning_rate: float | Preset = PRESET,
        discount: float | Preset = PRESET,
        initial_q: float | Preset = PRESET,
        reward_range: Sequence[float] | None | Preset = PRESET,
        reward_mapping: str | Preset = PRESET,
        bound: str | Preset = PRESET,
        timeout: str | Preset = PRESET,
        terminal: str | Preset = PRESET,
        learn_reward_choice: bool | Preset = PRESET,
        lookup_vigilance: bool | Preset = PRESET,
        complement_state: str | Sequence[int] | None | Preset = PRESET,
        verify_margin: float | None | Preset = PRESET,
        lookup_containment: bool | Preset = PRESET,
        containment: float | None | Preset = PRESET,
        q_window: Sequence[float] | None | Preset = PRESET,
        rule_hold: float | None | Preset = PRESET,
        loop_break: int | None | Preset = PRESET,
        explore_lattice: int | None | Preset = PRESET,
        epsilon_start: float | Preset = PRESET,
        epsilon_decay: float | Preset = PRESET,
        epsilon_floor: float | Preset = PRESET,
        exploration_fraction: float | None | Preset = PRESET,
        **unknown: object,
    ) -> None:
        given = {n: v for n, v in locals().items() if n in PARAMETER_NAMES and v is not PRESET}
        FalconParameters.build({}, unknown)  # a retired or misspelt name: refused with the names there are
        self.state_dim = check_int("state_dim", state_dim, 1)
        self.selection = str(check_choice("selection", selection, ("direct", "enumerate")))
        self.continuous, self.n_actions, self.action_dim = action_sizes(self.selection, n_actions, action_dim)
        check_channel_size("state_dim", self.state_dim)
        self.preset = default_preset(self.selection, self.continuous) if preset is None else preset
        self.params = p = FalconParameters.build(preset_values(self.preset), given)
        p.check_mode(self.selection, self.continuous)
        check_complement(p.complement_state, self.state_dim, self.preset)
        self._init_agent(seed, p.epsilon_start, p.epsilon_decay, p.epsilon_floor)
        self.backend = resolve_backend(backend)
        self.art = network(self.state_dim, self.action_dim or self.n_actions, self.continuous, p, self.backend)
        self.enumeration = check_enumeration(enumeration, self.selection, self.backend)
        self.inputs = Inputs(self.state_dim, self.n_actions, self.action_dim)  # the checks of what act and learn get
        self._timeout_ends = p.timeout == "terminal"
        self._reward = reward_map(p.reward_range, p.reward_mapping, p.discount)  # None: learned as given
        self._inserted: dict[int, list[np.ndarray]] = {}  # node -> its weights (one array a channel) when inserted
        self._backend = falcon_backend(self)
        self.loops = None if p.loop_break is None else loop_memory(self.backend, p.loop_break)  # the episode's memory
        self._broken: Decision | None = None  # the last decision, when the loop breaker replaced it

    def get_params(self, deep: bool = True) -> dict:
        """Every constructor argument as this agent runs it (scikit-learn's convention; ``deep`` is accepted and
        changes nothing): ``TDFalcon(**agent.get_params())`` is an agent with the same parameters, which makes
        the same decisions from the same start."""
        return {
            "state_dim": self.state_dim,
            "n_actions": self.n_actions,
            "action_dim": self.action_dim,
            "selection": self.selection,
            "seed": self.seed,
            "preset": self.preset,
            "backend": self.backend,
            "enumeration": self.enumeration,
            **{name: getattr(self.params, name) for name in PARAMETER_NAMES},
        }

    def set_params(self, **params: object) -> TDFalcon:
        """Change constructor arguments of an agent that has learned nothing yet (scikit-learn's convention): it is
        built again with them, checked as the constructor checks them. A trained agent is refused: its network
        was learned under the parameters it has."""
        if self.n_nodes:
            raise ParameterError(
                f"set_params is not allowed on an agent that has learned ({self.n_nodes} nodes): its network was "
                "learned under its parameters; build a new one, TDFalcon(**{**agent.get_params(), ...})"
            )
        self.__init__(**{**self.get_params(), **params})  # type: ignore[misc]
        return self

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
        """Choose an action for ``state``: random with probability epsilon if ``explore``, else greedy. ``mask``
        (discrete actions) marks the valid actions, the only ones taken; a continuous agent takes None or a mask
        that marks every entry valid (an environment's mask of its moves, all allowed), and refuses any other."""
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
        if self._reward is not None:
            reward = self._reward(reward)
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
        save_archive(path, *falcon_archive.archive_of(self))

    @classmethod
    def load(cls, path: str | os.PathLike) -> TDFalcon:
        """Load an agent saved by ``save``; it makes exactly the decisions the saved one would."""
        return read_agent(path, cls.from_archive, "TDFalcon")

    @classmethod
    def from_archive(cls, header: dict, arrays: dict[str, np.ndarray]) -> TDFalcon:
        """The agent of an archive's header and arrays (as ``falcon_core.io.load_archive`` reads them)."""
        return falcon_archive.agent_of(cls, header, arrays)
