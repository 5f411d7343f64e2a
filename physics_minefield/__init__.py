"""The minefield navigation task of Tan (2007) on a pymunk world, as two Gymnasium environments.

Importing the package registers ``Minefield-v0``, ``MinefieldContinuous-v0`` and ``-v1``, and the named
harder variants of ``VARIANTS`` (each documented on its card in docs/environments.md); it loads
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
# v1: the same world, steering on an observation that carries the target's bearing as (sin, cos) of its angle,
# chosen by measurement over the octant (v0's) and a reading of the target's distance (docs/environments.md)
if "MinefieldContinuous-v1" not in registry:
    register(
        id="MinefieldContinuous-v1",
        entry_point="physics_minefield.continuous:MinefieldContinuousEnv",
        kwargs={"bearing": "continuous"},
        additional_wrappers=_ONE_HORIZON,
    )

#: named harder tasks, so that a study can name its task: id -> (entry point, arguments); the clean grid task is
#: saturated (a scripted rule reaches 99.7%), these are not
VARIANTS = {
    "MinefieldNoisy-v0": ("physics_minefield.env:MinefieldEnv", {"noise": "sonar_gauss=1"}),
    "MinefieldCorrelated-v0": ("physics_minefield.env:MinefieldEnv", {"noise": "sonar_ar1=1"}),
    "MinefieldVortex-v0": (
        "physics_minefield.continuous:MinefieldContinuousEnv",
        {"controller": "moves", "current": "vortex=0.3"},
    ),
    "MinefieldShear-v0": (
        "physics_minefield.continuous:MinefieldContinuousEnv",
        {"controller": "moves", "current": "shear=0.4"},
    ),
}
for _id, (_entry, _arguments) in VARIANTS.items():
    if _id not in registry:
        register(id=_id, entry_point=_entry, kwargs=_arguments, additional_wrappers=_ONE_HORIZON)
