"""Which implementation runs the per-step path: the compiled kernel or the NumPy reference.

The kernel (``falcon_core._kernel``) is built by ``pip install .`` where a C compiler exists;
the NumPy backend implements the same equations in readable vectorised form, and the two
make the same decisions (the tests run them in lockstep).
"""

from __future__ import annotations

import warnings

from falcon_core.errors import ParameterError, check_choice

try:
    from falcon_core import _kernel
except ImportError:  # built without a compiler: the NumPy backend serves alone
    _kernel = None

BACKENDS = ("auto", "compiled", "numpy")
_warned = False


class NumpyBackendWarning(RuntimeWarning):
    """The compiled kernel is not built, so agents run on the (slower) NumPy backend."""


def backend() -> str:
    """The backend that ``backend="auto"`` selects on this installation: "compiled" or "numpy"."""
    return "numpy" if _kernel is None else "compiled"


def resolve_backend(name: str) -> str:
    """Turn a requested backend into the one that will run, warning once when "auto" falls back to NumPy."""
    global _warned
    check_choice("backend", name, BACKENDS)
    if name == "numpy":
        return "numpy"
    if _kernel is None:
        if name == "compiled":
            raise ParameterError(
                "backend='compiled' is not available: the extension falcon_core._kernel was not built "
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


def new_kernel(name: str, *args: object) -> object:
    """A compiled kernel object (``Kernel`` for TD-FALCON, ``BPKernel`` for the BP baseline)."""
    if _kernel is None:
        raise ParameterError("the compiled kernel is not built")
    return getattr(_kernel, name)(*args)
