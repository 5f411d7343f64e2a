"""TD-FALCON with direct code access: a self-organizing neural network for reinforcement learning.

Imports numpy and the standard library only; works on any vector observation in [0, 1].
"""

from falcon_core.agent import Decision
from falcon_core.backends import NumpyBackendWarning, backend
from falcon_core.bp_q import BPParameters, BPQLearner
from falcon_core.errors import ParameterError
from falcon_core.exploration import EpsilonSchedule
from falcon_core.fusion_art import Channel, FusionART
from falcon_core.io import AgentFileError
from falcon_core.parameters import FalconParameters
from falcon_core.presets import PRESETS
from falcon_core.td_falcon import TDFalcon

__version__ = "0.1.0"

__all__ = [
    "AgentFileError",
    "BPParameters",
    "BPQLearner",
    "Channel",
    "Decision",
    "NumpyBackendWarning",
    "EpsilonSchedule",
    "FalconParameters",
    "FusionART",
    "PRESETS",
    "ParameterError",
    "TDFalcon",
    "backend",
    "load_agent",
]


def load_agent(path: str) -> TDFalcon | BPQLearner:
    """Load whichever agent a ``.npz`` file holds (TD-FALCON or the BP baseline)."""
    try:
        return TDFalcon.load(path)
    except AgentFileError as error:
        if "holds a 'BPQLearner'" not in str(error):
            raise
    return BPQLearner.load(path)
