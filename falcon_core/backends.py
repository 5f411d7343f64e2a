"""Which implementation runs the per-step path: the compiled kernel or the NumPy reference.

The compiled parts (the network's arrays ``falcon_core._node_arrays``, TD-FALCON's kernel
``falcon_core._falcon_kernel`` and the BP baseline's ``falcon_core._bp_kernel``) are built by
``pip install .`` where a C compiler exists; the NumPy backend (``falcon_core.reference`` on
``falcon_core.node_arrays``) implements the same equations in readable vectorised form, and the
two make the same decisions (the tests run them in lockstep).
"""

from __future__ import annotations

import warnings
from typing import TYPE_CHECKING, Protocol

import numpy as np

from falcon_core.agent import Decision
from falcon_core.errors import ParameterError, check_choice
from falcon_core.loops import LoopBreaker
from falcon_core.node_arrays import NodeArrays
from falcon_core.reference import Reference

if TYPE_CHECKING:
    from falcon_core.td_falcon import TDFalcon

try:
    from falcon_core import _bp_kernel, _falcon_kernel, _node_arrays
except ImportError:  # built without a compiler: the NumPy backend serves alone
    _bp_kernel = _falcon_kernel = _node_arrays = None

BACKENDS = ("auto", "compiled", "numpy")
_warned = False


class NumpyBackendWarning(RuntimeWarning):
    """The compiled kernel is not built, so agents run on the (slower) NumPy backend."""


def backend() -> str:
    """The backend that ``backend="auto"`` selects on this installation: "compiled" or "numpy"."""
    return "numpy" if _falcon_kernel is None else "compiled"


def resolve_backend(name: str) -> str:
    """Turn a requested backend into the one that will run, warning once when "auto" falls back to NumPy."""
    global _warned
    check_choice("backend", name, BACKENDS)
    if name == "numpy":
        return "numpy"
    if _falcon_kernel is None:
        if name == "compiled":
            raise ParameterError(
                "backend='compiled' is not available: falcon_core's compiled extensions were not built "
                "(reinstall with a C compiler present, `pip install .`), or pass backend='numpy'"
            )
        if not _warned:
            warnings.warn(
                "falcon_core's compiled kernel is not built; running the NumPy backend (same decisions, about 40 "
                "times slower per step for direct code access at 42 nodes, 5 times for action enumeration at 700). "
                "Reinstall with a C compiler present to build it.",
                NumpyBackendWarning,
                stacklevel=3,
            )
            _warned = True
        return "numpy"
    return "compiled"


def node_arrays(name: str) -> type:
    """The owner of a network's arrays for the backend ``name`` ("compiled" or "numpy", as ``resolve_backend``
    gave it): the kernel reads and writes the compiled one."""
    return NodeArrays if name == "numpy" else _node_arrays.NodeArrays


def loop_memory(name: str, length: int) -> object:
    """The episode memory of ``loop_break=length`` for the backend ``name`` ("compiled" or "numpy", as
    ``resolve_backend`` gave it): the kernel's compiled ``LoopBreaker``, or ``falcon_core.loops.LoopBreaker``, the
    reference it is tested against in lockstep (the same decisions and the same draws of the agent's Generator)."""
    return LoopBreaker(length) if name == "numpy" else _falcon_kernel.LoopBreaker(length)


def bp_kernel(state_dim: int, n_actions: int, params: object) -> object:
    """The BP baseline's compiled kernel for these sizes and ``BPParameters``."""
    if _bp_kernel is None:
        raise ParameterError("the compiled kernel is not built")
    return _bp_kernel.BPKernel(state_dim, n_actions, params)


class FalconBackend(Protocol):
    """What ``TDFalcon`` asks of a backend: the per-step verbs on the network it was made for.

    ``act`` chooses and counts the winning node's win; ``learn`` takes a transition whose end
    the agent has already decided (``done``) and returns the new Q; both raise the error of
    ``falcon_core.inputs`` for an input that is wrong.
    """

    @property
    def last_decision(self) -> Decision:
        """What the last ``act`` did: the winning node (None if it explored), its Q, whether it explored."""
        ...

    def act(self, state: object, mask: object, explore: bool) -> int | np.ndarray:
        """The action of the node that wins ``state`` among the valid actions, or an explored one."""
        ...

    def learn(self, *transition: object) -> float:
        """(state, action, reward, next_state, done, next_mask) -> the new Q."""
        ...

    def q_value(self, state: object, action: object) -> float:
        """The network's Q value of ``action`` in ``state``: the Q of the node that wins them."""
        ...


def falcon_backend(agent: TDFalcon) -> FalconBackend:
    """The backend ``agent.backend`` names ("compiled" or "numpy", as ``resolve_backend`` gave it), made
    for the agent's network, parameters, input checks, random Generator and exploration schedule.

    With ``enumeration="literal"`` the compiled kernel's action enumeration runs one full search per action.
    """
    direct = agent.selection == "direct"
    if agent.backend == "numpy":
        return Reference(agent.art, agent.params, agent.inputs, direct, agent.rng, agent.exploration)
    inputs = agent.inputs
    kernel = _falcon_kernel.Kernel(
        inputs.state_dim,
        agent.art.channels[0].indices,
        inputs.n_actions or 0,
        inputs.action_dim or 0,
        agent.params,
        direct,
    )
    kernel.lookups.literal = agent.enumeration == "literal"
    kernel.attach(agent.art, agent.rng, agent.exploration, inputs)
    return kernel
