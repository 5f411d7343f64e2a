"""The minefield task of the paper on a pymunk world, as Gymnasium environments, with experiments.

Importing the package registers ``Minefield-v0`` and ``MinefieldContinuous-v0``.
"""

from gymnasium.envs.registration import register, registry

from physics_minefield.continuous import MinefieldContinuousEnv
from physics_minefield.env import MinefieldEnv
from physics_minefield.layout import Layout
from physics_minefield.motion import Move

__all__ = ["Layout", "MinefieldContinuousEnv", "MinefieldEnv", "Move"]

if "Minefield-v0" not in registry:
    register(id="Minefield-v0", entry_point="physics_minefield.env:MinefieldEnv")
if "MinefieldContinuous-v0" not in registry:
    register(id="MinefieldContinuous-v0", entry_point="physics_minefield.continuous:MinefieldContinuousEnv")
