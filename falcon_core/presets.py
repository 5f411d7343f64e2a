"""Named parameter sets of TD-FALCON, each written as its differences from ``FalconParameters()``.

- ``robust``: the defaults. Direct code access with a complement-coded state, containment
  gating, a resonance window, reward vigilance 0.75 and the direct terminal Q (what each does:
  ``FalconParameters``); chosen on seed group 0 of the minefield.
- ``paper``: direct code access exactly as the IJCAI 2007 paper describes it, with its
  section-4 parameters. The paper complement-codes only the sonar part of its state; a caller
  that wants the same passes those indices as ``complement_state`` (the preset cannot know the
  layout of another task's state, so like every preset it complement-codes the whole state
  unless told otherwise; the minefield lab passes the sonar indices).
- ``reference``: action enumeration as in the authors' released simulator: choice parameters
  0.1, the reward channel left out of the learning choice, look-ups without vigilance.
- ``continuous``: direct code access over a continuous action channel: the defaults with state
  vigilance 0.5 and action vigilance 0.95, so that a node holds one narrow range of steering.
  Chosen on seed group 0 of the continuous minefield with the steering action.
- ``noisy``: the defaults with slow learning of the state field (beta 0.2), containment 0.96
  and the two-sided bound of the Q update, for learning from noisy sensors: one misread sample
  moves a node's state box a fifth of the way instead of all of it, a state must lie well inside
  a box to be governed by it, and a node whose Q reached 1 can still lose it (under the paper's
  bound a Q of 1 never falls). Chosen on seed group 0 of the minefield under Gaussian sonar
  noise of half a cell behind a three-reading sonar filter (measured in docs/results/noise.md).

- ``knowledge``: the defaults for an agent that starts from inserted rules (``insert_rules``):
  the rules are held while their Q is at least 0.6 (exploited when they win an exploring step,
  boxes that never widen, released at their first failure) and a time-out is learned as an
  ordinary TD step, so that a loop cut by the time limit does not release the rules it ran
  through. Chosen on seed group 0 of the minefield with the nine rules of
  ``examples/minefield_rules.toml`` (measured in docs/notes/rules.md). Without inserted
  rules the hold does nothing, but the time-outs still bootstrap, which costs a fresh agent
  (97.1% late against 98.9% on group 0): use it with rules. Releasing a held rule after k
  time-outs of episodes it decided in was measured and left out (docs/notes/rules.md): on
  group 0 it lowered late success (98.1, 97.6, 96.9, 98.0% at k = 1, 2, 3, 5 against 99.1%):
  where it hurt, the released rules and the agent's own nodes in the loops had Q 1, which the
  paper's bound never lowers, so the loops went on without the rules' hold.

World presets: the values measured best in each world the minefield lab knows, so that
``TDFalcon(13, n_actions=5, preset="grid")`` is, decision for decision, the agent ``minefield train``
runs there (the lab resolves a world to one of these names, then applies only the user's values):

- ``grid``: the defaults, with loops broken at decision time (``loop_break=3``: a decision that would
  repeat a run of three (state, action) pairs of its episode takes a random other valid move). The grid
  world on clean sonar. Chosen on seed group 0 by the worst run, confirmed on groups 4-6 (99.1% late,
  worst run 93.9%, against 96.8% and 61.1% without).
- ``grid-map``: ``noisy`` with ``loop_break=3``: the grid world under sonar noise behind the map filter,
  where states repeat exactly again (chosen on group 0 at sonar noise 1; held out on groups 1-3: 98.2,
  95.4 and 89.8% at noise 0.5, 1 and 2).
- ``moves``: the defaults with containment 0.99 and verification (margin 0.4) whose look-ups read only
  the boxes that contain the state: the continuous world driven by the five moves (chosen on group 0;
  at or above 97% late and 98% greedy within 60 nodes held out).
- ``steering``: ``continuous`` with random steering on a lattice of 5 values (``explore_lattice=5``, one
  a sonar ray of the default sonar) and the two-sided bound of the Q update: the continuous world's
  steering (88.0% late with 464 nodes held out, groups 1-3). With a sonar of R rays the lab sets
  ``explore_lattice=R``.
- ``vehicle``: the continuous world driven by two controls (``controller="bicycle"`` or ``"differential"``):
  state vigilance 0.3, action vigilance 0.95, random actions on a lattice of 3 values a control (9 joint
  values, where the lattice of 5 makes 25 and a node a joint box) and the two-sided bound. Chosen on seed group
  0 against ``steering`` (late success over the last 1000 of 3000 trials, late nodes, 3 runs): bicycle 42.4%
  with 118 nodes against 33.7% with 403, differential 60.4% with 122 against 52.5% with 390 (a lattice of 3
  alone: 21.1% and 56.2%; state vigilance 0.3 alone on the bicycle: 39.6% with 268). Held out (groups 1-3,
  9 runs): bicycle 39.2% late and 36.3% greedy with 119 nodes, differential 54.4% and 54.8% with 117; short
  of PPO on the bicycle (60% late, 75% greedy at the same steps).

A preset is only a dict of values; every entry can also be set on its own. Where a value given on its
own takes away what a preset's value needs (``containment=None`` under ``moves``, whose look-ups read
containment), the preset's dependent value follows it (``lookup_containment`` is turned off).

Derived values (``derived_values``): for a world none of these presets was measured in, the values its
declaration gives, by rules chosen on a training suite (``benchmarks/any_world.py``, seeds 0-2: the corridor of
``examples/variants`` over 1000 trials, CartPole-v1 over 50,000 steps, Acrobot-v1, MountainCar-v0 and the
two-control vehicles; late / greedy figures):

- continuous actions: ``steering`` for one control, ``vehicle`` for two; for more, the vehicle's values on the
  largest lattice with at most 9 joint values (2 a control: not measured). A node holds one joint action box,
  so the joint values explored are the nodes a state may need.
- a state of at most 4 entries: no containment gating, and epsilon falls over the whole budget
  (``exploration_fraction=1``). Few boxes hold a new state of two entries by 0.95, so the search starves, and
  a goal some moves away is found only by exploring: with epsilon at its floor after a third of the run, a run
  that had not found the corridor's end by then never did. The corridor: 30% / 26% with the defaults, 31% / 33%
  without containment, 14% / 1% exploring over the run alone, 88% / 100% with both (``paper``: 76% / 90%).
- a small state whose bounds were measured (an unbounded entry, such as a velocity): state vigilance 0.95.
  Random steps span velocities a balancing policy never reaches, so its states fill a small part of [0, 1]
  and need fine boxes. CartPole's greedy return: 10 at the default 0.25, 23 at 0.9, 80 at 0.95, 50 at 0.97 (with
  the two rules above and discount 0.99: 85); on the corridor, whose bounds are declared, 0.95 lost (24% / 25%).
- a horizon of 100 steps or more: discount ``1 - 5 / horizon`` (0.99 at CartPole's 500), so that the
  discounted return looks a fifth of an episode ahead (CartPole at vigilance 0.95: 80 at 0.99, 36 at 0.9).
- masked actions: no rule (no world of the suite told masked and unmasked worlds apart), so the mask is not an
  argument.

Acrobot and MountainCar stay at their time limits (-500, -200) under every set tried: a reward of -1 at every
step (MountainCar's goal step included) leaves nothing to learn until the goal is met by chance.
"""

from __future__ import annotations

from types import MappingProxyType

from falcon_core.errors import ParameterError, check_int
from falcon_core.parameters import FalconParameters

_PAPER = {
    "rho": (0.25, 0.2, 0.5),
    "terminal": "bootstrap",
    "containment": None,
    "q_window": None,
    "exploration_fraction": None,  # epsilon falls by 0.0005 a trial, whatever the run's length
}

_CONTINUOUS = {"rho": (0.5, 0.95, 0.75)}
_NOISY = {"beta": (0.2, 1.0, 1.0), "containment": 0.96, "bound": "both"}

PRESETS = MappingProxyType(
    {
        "robust": MappingProxyType({}),
        "paper": MappingProxyType(_PAPER),
        "reference": MappingProxyType(
            {
                **_PAPER,
                "alpha": (0.1, 0.1, 0.1),
                "rho": (0.2, 0.2, 0.5),
                "learn_reward_choice": False,
                "lookup_vigilance": False,
            }
        ),
        "continuous": MappingProxyType(_CONTINUOUS),
        "noisy": MappingProxyType(_NOISY),
        "knowledge": MappingProxyType({"rule_hold": 0.6, "timeout": "bootstrap"}),
        "grid": MappingProxyType({"loop_break": 3}),
        "grid-map": MappingProxyType({**_NOISY, "loop_break": 3}),
        "moves": MappingProxyType({"containment": 0.99, "verify_margin": 0.4, "lookup_containment": True}),
        "steering": MappingProxyType({**_CONTINUOUS, "explore_lattice": 5, "bound": "both"}),
        "vehicle": MappingProxyType({"rho": (0.3, 0.95, 0.75), "explore_lattice": 3, "bound": "both"}),
    }
)
#: the presets of the worlds the minefield lab knows (the rest are general)
WORLD_PRESETS = ("grid", "grid-map", "moves", "steering", "vehicle")


def default_preset(selection: str, continuous: bool) -> str:
    """The preset an agent runs when none is named: the one place this is decided."""
    if continuous:
        return "continuous"
    return "robust" if selection == "direct" else "reference"


def preset_values(name: str) -> dict:
    """The differences from the defaults that preset ``name`` makes, refusing unknown names."""
    if name not in PRESETS:
        raise ParameterError(f"preset={name!r} is not allowed: expected one of {', '.join(map(repr, PRESETS))}")
    return dict(PRESETS[name])


#: a state of at most this many entries is small (the corridor's 2, CartPole's 4; the minefield's 13 is not)
SMALL_STATE = 4
#: a horizon of at least this many steps is long: the discount is fitted to it (the minefield's 30 is not)
LONG_HORIZON = 100
#: random continuous actions take at most this many joint values (a lattice of 3 in each of two controls)
JOINT_VALUES = 9
#: the state vigilance of a small state whose bounds were measured from random steps
FINE_STATE_VIGILANCE = 0.95


def derived_values(
    obs_size: int,
    *,
    n_actions: int | None = None,
    action_dims: int | None = None,
    horizon: int | None = None,
    measured_bounds: bool = False,
) -> dict:
    """The parameter values for a world no preset was measured in, from what the world declares: the size of its
    observation, whether some of its bounds were measured (not declared), its action space (``n_actions``
    discrete actions or ``action_dims`` continuous entries: exactly one) and its horizon (None: not stated).
    Returned as differences from the defaults, like a preset; the rules, their reasons
    and the worlds they were chosen on are in the module docstring."""
    check_int("obs_size", obs_size, 1)
    if (n_actions is None) == (action_dims is None):
        raise ParameterError(
            f"n_actions={n_actions!r}, action_dims={action_dims!r} is not allowed: expected exactly one of them"
        )
    if n_actions is not None:
        check_int("n_actions", n_actions, 2)
    if action_dims is not None:
        check_int("action_dims", action_dims, 1)
    if horizon is not None:
        check_int("horizon", horizon, 1)
    if not isinstance(measured_bounds, bool):
        raise ParameterError(f"measured_bounds={measured_bounds!r} is not allowed: expected True or False")
    values: dict = {}
    if action_dims == 1:
        values.update(PRESETS["steering"])
    elif action_dims is not None:
        values.update(PRESETS["vehicle"])
        lattice = 2
        while (lattice + 1) ** action_dims <= JOINT_VALUES:
            lattice += 1
        values["explore_lattice"] = lattice
    if obs_size <= SMALL_STATE:
        values.update({"containment": None, "exploration_fraction": 1.0})
        if measured_bounds:
            values["rho"] = (FINE_STATE_VIGILANCE, *values.get("rho", FalconParameters().rho)[1:])
    if horizon is not None and horizon >= LONG_HORIZON:
        values["discount"] = round(1.0 - 5.0 / horizon, 4)
    return values
