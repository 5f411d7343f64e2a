"""The minefield navigation task of Tan (2007) on a pymunk world, as two Gymnasium environments.

Importing the package registers ``Minefield-v0`` and ``MinefieldContinuous-v0``; it loads
gymnasium, pymunk and NumPy only. Experiments with agents live in ``physics_minefield.lab``.
"""

from gymnasium.envs.registration import register, registry

from physics_minefield.continuous import MinefieldContinuousEnv
from physics_minefield.env import MinefieldEnv
from physics_minefield.layout import Layout
from physics_minefield.motion import Move

__all__ = ["Layout", "MinefieldContinuousEnv", "MinefieldEnv", "Move"]

# the horizon is the environments' default max_steps; gymnasium.make(..., max_steps=N) wants max_episode_steps=N too
if "Minefield-v0" not in registry:
    register(id="Minefield-v0", entry_point="physics_minefield.env:MinefieldEnv", max_episode_steps=30)
if "MinefieldContinuous-v0" not in registry:
    register(
        id="MinefieldContinuous-v0",
        entry_point="physics_minefield.continuous:MinefieldContinuousEnv",
        max_episode_steps=30,
    )
