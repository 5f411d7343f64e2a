# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True, initializedcheck=False
"""The map filter's per-ray Bayes update, compiled: the same arithmetic as ``OccupancyMap._update`` in NumPy (the
reference, which the tests hold it to), in one pass over each ray's hypotheses instead of fifteen array operations."""

import numpy as np

cimport numpy as cnp

cnp.import_array()

cdef double ONE_MOVE = 1.0 + 1e-9  # a hypothesis this near is adjacent (the grid reading of 1)


def update_rays(double[::1] p, const cnp.int64_t[:, ::1] slots, const double[:, ::1] hits,
                const double[:, ::1] likelihood, const double[::1] z, double quantile, double[::1] out,
                double[::1] adjacent):
    """Update ``p`` in place from one reading ``z`` per ray and write each ray's reported distance to ``out``
    and its posterior probability that the first obstacle lies within one move to ``adjacent``; a ray whose
    reading no hypothesis explains reports the reading as it is (its cells unchanged).

    ``slots`` (rays, K + 2): a free slot, the K crossed cells (padded with free slots), the wall's slot;
    ``hits`` and ``likelihood`` (rays, K + 1): each hypothesis's distance and the reading's likelihood there.
    """
    cdef Py_ssize_t rays = slots.shape[0], width = hits.shape[1], r, k
    cdef double survive, total, prior, post, earlier, cumulative
    cdef Py_ssize_t chosen
    cdef double[::1] weight = np.empty(width)
    for r in range(rays):
        survive = 1.0
        total = 0.0
        for k in range(width):
            prior = p[slots[r, k + 1]]
            weight[k] = survive * prior * likelihood[r, k]
            total += weight[k]
            survive *= 1.0 - prior
        if not total > 0.0:
            out[r] = z[r]
            adjacent[r] = 1.0 if z[r] <= ONE_MOVE else 0.0
            continue
        earlier = 0.0
        cumulative = 0.0
        chosen = -1
        adjacent[r] = 0.0
        for k in range(width):
            post = weight[k] / total
            if k < width - 1:  # a cell: its marginal; the wall's slot stays certain
                p[slots[r, k + 1]] = post + p[slots[r, k + 1]] * earlier
            earlier += post
            cumulative += post
            if hits[r, k] <= ONE_MOVE:
                adjacent[r] += post
            if chosen < 0 and cumulative >= quantile:
                chosen = k
        out[r] = hits[r, width - 1 if chosen < 0 else chosen]
