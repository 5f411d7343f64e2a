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
  noise of half a cell behind a three-reading sonar filter (measured in docs/results.md).

- ``knowledge``: the defaults for an agent that starts from inserted rules (``insert_rules``):
  the rules are held while their Q is at least 0.6 (exploited when they win an exploring step,
  boxes that never widen, released at their first failure) and a time-out is learned as an
  ordinary TD step, so that a loop cut by the time limit does not release the rules it ran
  through. Chosen on seed group 0 of the minefield with the nine rules of
  ``examples/minefield_rules.toml`` (measured in docs/method.md, section 5). Without inserted
  rules the hold does nothing, but the time-outs still bootstrap, which costs a fresh agent
  (97.1% late against 98.9% on group 0): use it with rules.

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

A preset is only a dict of values; every entry can also be set on its own. Where a value given on its
own takes away what a preset's value needs (``containment=None`` under ``moves``, whose look-ups read
containment), the preset's dependent value follows it (``lookup_containment`` is turned off).
"""

from __future__ import annotations

from types import MappingProxyType

from falcon_core.errors import ParameterError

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
    }
)
#: the presets of the worlds the minefield lab knows (the rest are general)
WORLD_PRESETS = ("grid", "grid-map", "moves", "steering")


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
