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
    try:
        indices = np.asarray(sorted(set(int(i) for i in spec)), dtype=np.intp)  # type: ignore[union-attr]
    except (TypeError, ValueError):
        raise ParameterError(f"{name}={spec!r} is not allowed: expected 'all', 'none' or a list of indices") from None
    if indices.size and (indices[0] < 0 or indices[-1] >= length):
        raise ParameterError(
            f"{name}={list(spec)!r} is not allowed: indices must lie in [0, {length - 1}]"  # type: ignore[call-overload]
        )
    return indices
