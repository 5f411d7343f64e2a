"""The equations of fusion ART and TD-FALCON that every NumPy path shares, one function each.

The numbers are the paper's (Tan, Lu and Xiao, IEEE Transactions on Neural Networks 19(2), 2008;
docs/explanation/method.md, sections 1 and 2). The network (``falcon_core.fusion_art``), its activation cache
and the NumPy backend (``falcon_core.reference``) compute with these; the compiled kernel
implements the same arithmetic and is kept in lockstep with them by tests.
"""

from __future__ import annotations

import numpy as np

MATCH_TRACKING_STEP = 0.001  # how far above the failed node's state match the vigilance is raised


def activation_terms(
    overlap: np.ndarray, input_norm: object, node_norms: np.ndarray, inverse: np.ndarray, gamma: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One channel's share of the choice (eq 1), its match (eq 3) and containment, from the overlaps |x ^ w_j|.

    ``inverse`` is 1 / (alpha + |w_j|), ``input_norm`` |x| (one number, or one per overlap). The
    choice term is gamma |x ^ w_j| / (alpha + |w_j|); the match |x ^ w_j| / |x|, 1 when |x| = 0
    (nothing to mismatch); the containment |x ^ w_j| / |w_j|, 1 exactly when node j's box holds x,
    and 1 for a node with |w| = 0 (an empty box is taken to contain every input).
    """
    term = (overlap * inverse) * gamma
    input_norm = np.broadcast_to(np.asarray(input_norm, dtype=np.float64), overlap.shape)
    match = np.ones_like(overlap)
    np.divide(overlap, input_norm, out=match, where=input_norm > 0.0)
    fit = np.ones_like(overlap)
    np.divide(overlap, node_norms, out=fit, where=node_norms > 0.0)
    return term, match, fit


def first_resonant(choice: np.ndarray, state_match: np.ndarray, other_ok: np.ndarray, rho: float) -> int:
    """The node a search with match tracking settles on (eq 2 and 3, without a loop).

    Candidates are taken in decreasing order of ``choice`` (ties: lowest index). A candidate
    resonates when ``state_match >= rho_eff`` and ``other_ok``; each reset raises the state
    vigilance to its state match plus ``MATCH_TRACKING_STEP`` (capped at 1), so the vigilance a
    candidate faces is a running maximum over the candidates before it.
    """
    top = int(np.argmax(choice))
    if other_ok[top] and state_match[top] >= rho:
        return top
    order = np.argsort(-choice, kind="stable")
    matches = state_match[order]
    vigilance = np.empty_like(matches)
    vigilance[0] = rho
    np.maximum.accumulate(matches[:-1], out=vigilance[1:])
    vigilance[1:] += MATCH_TRACKING_STEP
    np.clip(vigilance, rho, 1.0, out=vigilance)
    passed = other_ok[order] & (matches >= vigilance)
    return int(order[int(np.argmax(passed))])


def learned_row(row: np.ndarray, x: np.ndarray, beta: float, out: np.ndarray | None = None) -> np.ndarray:
    """A committed node's weights after learning the coded input ``x`` (eq 4): (1 - beta) w + beta (x ^ w), written
    to ``out`` when given (which may be ``row`` itself)."""
    out = np.empty_like(row) if out is None else out
    if beta == 1.0:
        return np.minimum(row, x, out=out)
    out[:] = row if beta == 0.0 else (1.0 - beta) * row + beta * np.minimum(row, x)
    return out


def td_update(q: float, td: float, rate: float, bound: str) -> float:
    """The new Q after a TD error ``td`` at learning rate ``rate`` (eq 10), clipped to [0, 1].

    ``bound`` "upper" is the paper's bounded rule Q + rate TD (1 - Q); "both" is that for TD >= 0
    and Q + rate TD Q for TD < 0 (a high Q can fall); "none" is Q + rate TD.
    """
    if bound == "upper" or (bound == "both" and td >= 0.0):
        q_new = q + rate * td * (1.0 - q)
    elif bound == "both":
        q_new = q + rate * td * q
    else:
        q_new = q + rate * td
    return min(1.0, max(0.0, q_new))


def box_centre(action_weights: np.ndarray, dim: int) -> np.ndarray:
    """The continuous action a node reads out (eq 7 for a box): the centre of its complement-coded action box."""
    return np.clip(0.5 * (action_weights[:dim] + 1.0 - action_weights[dim:]), 0.0, 1.0)


def lattice_point(action: np.ndarray, lattice: int | None) -> np.ndarray:
    """``action`` (in [0, 1]) moved to the nearest of ``lattice`` evenly spaced values per entry (None: unchanged)."""
    if lattice is None:
        return action
    return np.round(action * (lattice - 1)) / (lattice - 1)


def argmax_random(rng: np.random.Generator, values: np.ndarray) -> int:
    """Index of the largest value, ties broken at random (eq 8; a draw of ``rng`` only when there is a tie)."""
    best = np.flatnonzero(values == values.max())
    return int(best[0] if best.size == 1 else best[rng.integers(best.size)])


def random_valid(rng: np.random.Generator, valid: np.ndarray) -> int:
    """A valid action drawn uniformly (one draw of ``rng``): exploration, and a decision nothing is known about."""
    actions = np.flatnonzero(valid)
    return int(actions[rng.integers(actions.size)])
