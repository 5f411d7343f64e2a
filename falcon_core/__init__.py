"""TD-FALCON with direct code access: a self-organizing neural network for reinforcement learning.

Imports numpy and the standard library only; works on any vector observation in [0, 1].
"""

import os
from importlib import metadata

from falcon_core.agent import Agent, Decision
from falcon_core.backends import NumpyBackendWarning, backend
from falcon_core.bp_q import BPParameters, BPQLearner
from falcon_core.errors import ParameterError
from falcon_core.exploration import EpsilonSchedule
from falcon_core.fusion_art import Channel, FusionART
from falcon_core.io import AgentFileError, read_agent
from falcon_core.parameters import FalconParameters
from falcon_core.presets import PRESETS
from falcon_core.rules import Rule, load_rules
from falcon_core.td_falcon import TDFalcon

try:
    __version__ = metadata.version("td-falcon-minefield")
except metadata.PackageNotFoundError:  # run from a source tree that was never installed
    __version__ = "0+unknown"

__all__ = [
    "Agent",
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
    "Rule",
    "ParameterError",
    "TDFalcon",
    "backend",
    "load_agent",
    "load_rules",
]


def load_agent(path: str | os.PathLike) -> TDFalcon | BPQLearner:
    """Load whichever agent a ``.npz`` file holds (TD-FALCON or the BP baseline)."""
    classes = {"TDFalcon": TDFalcon, "BPQLearner": BPQLearner}

    def build(header: dict, arrays: dict) -> TDFalcon | BPQLearner:
        if header.get("class") not in classes:
            raise AgentFileError(f"it holds a {header.get('class')!r}, expected a TDFalcon or a BPQLearner")
        return classes[header["class"]].from_archive(header, arrays)

    return read_agent(path, build)
