"""An AUV with a differential drive in a tidal current: the water's flow turns with time, and a reward of its own
that charges for energy (so its rewards lie in [-energy, 1 - energy], the range it declares as ``reward_range``).

Run it in the lab:  minefield train --env examples/variants/auv_current.py:TidalAUV --env-arg tide=0.3
"""

import math

import gymnasium as gym

from physics_minefield import MinefieldContinuousEnv


class TidalAUV(MinefieldContinuousEnv):
    """Two thrusters (the ``differential`` controller) in water that flows at ``tide`` cells/s in a direction that
    turns once every ``period`` decisions; each decision costs ``energy`` of reward."""

    def __init__(self, tide: float = 0.3, period: int = 40, energy: float = 0.0, **arguments: object) -> None:
        super().__init__(controller="differential", **arguments)
        if not 0.0 <= tide <= 1.0:
            raise ValueError(f"tide={tide!r} is not allowed: expected cells/s in [0, 1]")
        if not isinstance(period, int) or period < 1:
            raise ValueError(f"period={period!r} is not allowed: expected an integer >= 1")
        if not 0.0 <= energy <= 1.0:
            raise ValueError(f"energy={energy!r} is not allowed: expected a reward cost in [0, 1]")
        self.tide, self.period, self.energy = tide, period, energy
        self.reward_range = (-energy, 1.0 - energy)  # the rewards' range, which the lab maps into the agents' [0, 1]

    def water_velocity(self, position: tuple[float, float]) -> tuple[float, float]:
        turn = 2.0 * math.pi * self.steps / self.period
        return (self.tide * math.cos(turn), self.tide * math.sin(turn))

    def reward(self) -> float:
        return super().reward() - self.energy


if "TidalAUV-v0" not in gym.registry:
    gym.register("TidalAUV-v0", entry_point=TidalAUV)
