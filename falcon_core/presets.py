"""Named parameter sets of TD-FALCON: the paper's, the reference code's, and this package's best.

A preset is only a dict of parameter values; every entry can also be set on its own.
"""

from __future__ import annotations

from types import MappingProxyType

THIRD = 1.0 / 3.0

#: The sonar part of the minefield's 13-value state (5 readings, then 8 bearing values).
MINEFIELD_SONAR = (0, 1, 2, 3, 4)

PRESETS = MappingProxyType(
    {
        # SPEC section 2 read literally: DA with the paper's section-4 parameters.
        "paper": MappingProxyType(
            {
                "alpha": (0.1, 0.001, 0.001),
                "beta": (1.0, 1.0, 1.0),
                "gamma": (THIRD, THIRD, THIRD),
                "rho": (0.25, 0.2, 0.5),
                "complement_state": MINEFIELD_SONAR,
                "verify_margin": None,
                "containment": None,
                "q_window": None,
                "selection_reward_vigilance": False,
            }
        ),
        # SPEC section 5's best variant (complement-coded bearing, verification d = 0.25,
        # containment gating c = 0.95, reward vigilance 0.75, the two-sided window) with the
        # reference code's terminal rule: Q := 1 at the target and 0 on a mine. A mine hit is then
        # a clearly worse target, learned into a specific node, which verification then uses to
        # reset a general high-Q node proposing the same move. 10 runs x 3000 trials, seed 0:
        # 98.5% (worst 92.4%) with 44 nodes, against 93.2% (worst 76.8%) and 67 nodes with the
        # bootstrapped terminal step of SPEC section 2.
        "robust": MappingProxyType(
            {
                "terminal_rule": "direct",
                "alpha": (0.1, 0.001, 0.001),
                "beta": (1.0, 1.0, 1.0),
                "gamma": (THIRD, THIRD, THIRD),
                "rho": (0.25, 0.2, 0.75),
                "complement_state": "all",
                "verify_margin": 0.25,
                "containment": 0.95,
                "q_window": (-0.10, 0.20),
                "selection_reward_vigilance": False,
            }
        ),
        # DA with a continuous action channel: the robust preset without verification (it is
        # defined for discrete actions), and a high action vigilance so that a node's action box
        # stays narrow (width <= 0.05 of the range: 9 degrees of steering). Chosen on the continuous
        # world (3000 trials; one seed: rho2 0.8 44%, 0.9 29%, 0.95 72% in trials 2501-3000; five
        # seeds: rho (0.25, 0.95) 69.6%, (0.25, 0.97) 71.5% with 530 nodes, (0.3, 0.95) 70.5% with 300).
        "continuous": MappingProxyType(
            {
                "alpha": (0.1, 0.001, 0.001),
                "beta": (1.0, 1.0, 1.0),
                "gamma": (THIRD, THIRD, THIRD),
                "rho": (0.3, 0.95, 0.75),
                "complement_state": "all",
                "verify_margin": None,
                "containment": 0.95,
                "q_window": (-0.10, 0.20),
                "selection_reward_vigilance": False,
            }
        ),
        # The reference code's action-enumeration defaults, with its Java port's search: the
        # reward channel left out of the learning choice, and look-ups that take the choice
        # winner without a vigilance test. Without the first, AE collapses into a few general
        # nodes whose Q sinks to 0 (about 25% success); with both it reaches 96% with ~700 nodes.
        "reference": MappingProxyType(
            {
                "learn_reward_choice": False,
                "lookup_vigilance": False,
                "alpha": (0.1, 0.1, 0.1),
                "beta": (1.0, 1.0, 1.0),
                "gamma": (THIRD, THIRD, THIRD),
                "rho": (0.2, 0.2, 0.5),
                "complement_state": MINEFIELD_SONAR,
                "verify_margin": None,
                "containment": None,
                "q_window": None,
                "selection_reward_vigilance": False,
            }
        ),
    }
)

DEFAULT_PRESET = {"direct": "robust", "enumerate": "reference"}
