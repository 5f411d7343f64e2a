# cython: language_level=3
"""The compiled owner of a network's arrays: what the kernel may call on it (C-level) and read of it."""

cimport numpy as cnp

cdef enum:
    MAX_CHANNELS = 8  # channels a compiled network holds (TD-FALCON has three)
    HELD = 1  # a node given from outside, still trusted (falcon_core.node_arrays.HELD)
    RELEASED = 2  # given, no longer trusted


cdef class NodeArrays:
    cdef readonly int n, capacity
    cdef readonly long version
    cdef readonly tuple dims, alphas, betas
    cdef int channels
    cdef int dim[MAX_CHANNELS]
    cdef double alpha[MAX_CHANNELS]
    cdef double beta[MAX_CHANNELS]
    # read-only for everyone but this class: the rows of every channel, their norms and inverse denominators
    cdef double* w[MAX_CHANNELS]
    cdef double* norm[MAX_CHANNELS]
    cdef double* inv[MAX_CHANNELS]
    cdef cnp.int64_t* win
    cdef unsigned char* mark_of
    cdef list arrays  # the NumPy arrays behind the pointers

    cdef int c_commit(self, const double** inputs) except -1
    cdef void c_learn(self, int j, const double** inputs) noexcept
    cdef void c_assign(self, int k, int j, const double* row) noexcept
    cdef void c_mark(self, int j, unsigned char value) noexcept
    cdef void c_count_win(self, int j) noexcept
    cdef bint c_reserve(self, int rows) except -1
    cdef void refresh(self, int j) noexcept
    cdef void point(self)
    cdef int _channel(self, int k) except -1
    cdef int _node(self, long j) except -1
    cdef list _rows(self, object inputs, const double** rows)
