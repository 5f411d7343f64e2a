"""The minefield navigation task of Tan (2007) on a pymunk world, as two Gymnasium environments.

Importing the package registers ``Minefield-v0`` and ``MinefieldContinuous-v0``; it loads
gymnasium, pymunk and NumPy only. Experiments with agents live in ``physics_minefield.lab``.
"""

from gymnasium.envs.registration import WrapperSpec, register, registry

from physics_minefield.continuous import MinefieldContinuousEnv
from physics_minefield.env import MinefieldEnv
from physics_minefield.layout import Layout
from physics_minefield.motion import Move

__all__ = ["Layout", "MinefieldContinuousEnv", "MinefieldEnv", "Move"]

# no registered TimeLimit: the environments end an episode themselves at max_steps (default 30), with
# outcome="timeout"; gymnasium.make(..., max_episode_steps=N) sets their max_steps to N through OneHorizon (and a
# different max_steps given too is refused)
_ONE_HORIZON = (WrapperSpec("OneHorizon", "physics_minefield.horizon:OneHorizon", {}),)
if "Minefield-v0" not in registry:
    register(id="Minefield-v0", entry_point="physics_minefield.env:MinefieldEnv", additional_wrappers=_ONE_HORIZON)
if "MinefieldContinuous-v0" not in registry:
    register(
        id="MinefieldContinuous-v0",
        entry_point="physics_minefield.continuous:MinefieldContinuousEnv",
        additional_wrappers=_ONE_HORIZON,
    )
