"""A sonar whose every ray carries a bias that drifts through the episode: a noise model of one's own.

Run it in the lab:  minefield train --env examples/variants/drifting_bias.py:BiasedSonarMinefield
                    minefield noise-sweep --env examples/variants/drifting_bias.py:BiasedSonarMinefield \
                        --noise-model sonar_bias --levels 0,0.2
"""

import numpy as np

from physics_minefield import MinefieldEnv
from physics_minefield.noise import Kind, register_noise

STEP = 0.05  # the share of the level by which a ray's bias walks at each reading


def biased(distances: np.ndarray, level: float, rng: np.random.Generator, state: dict) -> np.ndarray:
    """Each ray reads its distance plus a bias that starts at a random value in [-level, level] at every
    reset and walks by level * STEP * z at every reading."""
    if "bias" not in state:
        state["bias"] = rng.uniform(-level, level, distances.size)
    state["bias"] += level * STEP * rng.standard_normal(distances.size)
    return np.maximum(distances + state["bias"], 0.0)


register_noise("sonar_bias", Kind(0.0, 5.0, "sonar", biased, stateful=True), replace=True)  # re-run: replaced


class BiasedSonarMinefield(MinefieldEnv):
    """The paper's task with the drifting-bias sonar at ``noise`` (default sonar_bias=0.5)."""

    def __init__(self, noise: str = "sonar_bias=0.5", **arguments: object) -> None:
        super().__init__(noise=noise, **arguments)
