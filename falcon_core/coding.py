"""Which entries of an input are complement-coded: the ART normalisation of x into (x, 1 - x)."""

from __future__ import annotations

import numpy as np

from falcon_core.errors import ParameterError


def resolve_indices(spec: object, length: int, name: str) -> np.ndarray:
    """Turn a complement-coding spec ("all", "none", True, False or indices) into sorted indices."""
    if spec is True or spec == "all":
        return np.arange(length, dtype=np.intp)
    if spec is False or spec is None or spec == "none":
        return np.zeros(0, dtype=np.intp)
    if isinstance(spec, str):
        raise ParameterError(f"{name}={spec!r} is not allowed: expected 'all', 'none' or a list of indices")
    indices = np.asarray(sorted(set(index_tuple(name, spec))), dtype=np.intp)
    if indices.size and (indices[0] < 0 or indices[-1] >= length):
        raise ParameterError(
            f"{name}={list(spec)!r} is not allowed: indices must lie in [0, {length - 1}]"  # type: ignore[call-overload]
        )
    return indices


def index_tuple(name: str, spec: object) -> tuple[int, ...]:
    """``spec`` as a tuple of integer indices; a non-integer entry (1.9, True, "1") is refused, never rounded."""
    allowed = "'all', 'none' or a list of integer indices"
    if isinstance(spec, (str, bytes)):
        raise ParameterError(f"{name}={spec!r} is not allowed: expected {allowed}")
    try:
        items = list(spec)  # type: ignore[call-overload]
    except TypeError:
        raise ParameterError(f"{name}={spec!r} is not allowed: expected {allowed}") from None
    if any(isinstance(i, (bool, np.bool_)) or not isinstance(i, (int, np.integer)) for i in items):
        raise ParameterError(f"{name}={spec!r} is not allowed: expected {allowed}")
    return tuple(int(i) for i in items)
