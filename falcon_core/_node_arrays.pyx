# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True, initializedcheck=False
"""The arrays of a fusion ART network's nodes, and the only code that writes them (compiled).

The same owner as ``falcon_core.node_arrays.NodeArrays``, with the same Python interface, and
C-level calls (``c_commit``, ``c_learn``, ``c_assign``, ``c_mark``, ``c_count_win``,
``c_reserve``) for the kernel, which reads the arrays through the pointers it is given and
writes nothing itself. Norms are summed left to right.
"""

import numpy as np

from falcon_core.errors import ParameterError
from falcon_core.node_arrays import checked_network

cimport numpy as cnp
from libc.string cimport memcpy

from falcon_core._shared cimport check_array, data, fmin2, row_sum

cnp.import_array()


cdef class NodeArrays:
    """Weights, norms, inverse denominators, win counts and marks of the nodes of one network (compiled)."""

    def __cinit__(self, object dims, object alphas, object betas, int capacity):
        cdef int k
        self.dims = tuple(int(d) for d in dims)
        self.alphas = tuple(float(a) for a in alphas)
        self.betas = tuple(float(b) for b in betas)
        if not 1 <= len(self.dims) <= MAX_CHANNELS or len(self.alphas) != len(self.dims) \
                or len(self.betas) != len(self.dims):
            raise ParameterError(f"dims={self.dims!r}: expected 1 to {MAX_CHANNELS} channels, one alpha and beta each")
        self.channels = len(self.dims)
        for k in range(self.channels):
            self.dim[k] = self.dims[k]
            self.alpha[k] = self.alphas[k]
            self.beta[k] = self.betas[k]
        self.n = 0
        self.capacity = max(capacity, 2)
        self.version = 0
        self.arrays = []
        for k in range(self.channels):
            norm = np.full(self.capacity, float(self.dim[k]))
            self.arrays += [np.ones((self.capacity, self.dim[k])), norm, 1.0 / (self.alpha[k] + norm)]
        self.arrays += [np.zeros(self.capacity, dtype=np.int64), np.zeros(self.capacity, dtype=np.uint8)]
        self.point()

    cdef void point(self):
        """Take the pointers of the arrays (after they were made or replaced)."""
        cdef int k
        for k in range(self.channels):
            self.w[k] = data(self.arrays[3 * k])
            self.norm[k] = data(self.arrays[3 * k + 1])
            self.inv[k] = data(self.arrays[3 * k + 2])
        self.win = <cnp.int64_t*> cnp.PyArray_DATA(self.arrays[3 * self.channels])
        self.mark_of = <unsigned char*> cnp.PyArray_DATA(self.arrays[3 * self.channels + 1])

    # ----------------------------------------------------------------- the C-level writes
    cdef int c_commit(self, const double** inputs) except -1:
        """The uncommitted node takes the coded inputs and a new uncommitted node follows; its index."""
        cdef int j = self.n, k, i
        cdef double* row
        self.c_reserve(j + 2)
        for k in range(self.channels):
            memcpy(self.w[k] + j * self.dim[k], inputs[k], self.dim[k] * sizeof(double))
            row = self.w[k] + (j + 1) * self.dim[k]
            for i in range(self.dim[k]):
                row[i] = 1.0
        self.n = j + 1
        self.refresh(j)
        self.refresh(j + 1)
        self.version += 1
        return j

    cdef void c_learn(self, int j, const double** inputs) noexcept:
        """Committed node j learns the coded inputs (eq 4, each channel at its own rate)."""
        cdef int k, i
        cdef double b
        cdef double* row
        for k in range(self.channels):
            row = self.w[k] + j * self.dim[k]
            b = self.beta[k]
            if b == 1.0:
                for i in range(self.dim[k]):
                    row[i] = fmin2(row[i], inputs[k][i])
            elif b > 0.0:
                for i in range(self.dim[k]):
                    row[i] = (1.0 - b) * row[i] + b * fmin2(row[i], inputs[k][i])
        self.refresh(j)
        self.version += 1

    cdef void c_assign(self, int k, int j, const double* row) noexcept:
        """Committed node j's channel-k weights become ``row``."""
        memcpy(self.w[k] + j * self.dim[k], row, self.dim[k] * sizeof(double))
        self.refresh(j)
        self.version += 1

    cdef void c_mark(self, int j, unsigned char value) noexcept:
        self.mark_of[j] = value

    cdef void c_count_win(self, int j) noexcept:
        self.win[j] += 1

    cdef bint c_reserve(self, int rows) except -1:
        """Make room for ``rows`` rows (doubling); True when the arrays were replaced."""
        cdef int old = self.capacity, k
        if rows <= old:
            return False
        while self.capacity < rows:
            self.capacity *= 2
        grown = []
        for k in range(self.channels):
            w = np.ones((self.capacity, self.dim[k]))
            w[:old] = self.arrays[3 * k]
            norm = np.full(self.capacity, float(self.dim[k]))
            norm[:old] = self.arrays[3 * k + 1]
            inv = 1.0 / (self.alpha[k] + norm)
            inv[:old] = self.arrays[3 * k + 2]
            grown += [w, norm, inv]
        grown += [np.pad(a, (0, self.capacity - old)) for a in self.arrays[3 * self.channels:]]
        self.arrays = grown
        self.point()
        self.version += 1
        return True

    cdef void refresh(self, int j) noexcept:
        """Node j's norms and inverse denominators after its weights changed."""
        cdef int k
        cdef double norm
        for k in range(self.channels):
            norm = row_sum(self.w[k] + j * self.dim[k], self.dim[k])
            self.norm[k][j] = norm
            self.inv[k][j] = 1.0 / (self.alpha[k] + norm)

    # ----------------------------------------------------------------- reads
    def weights(self, int k):
        """Channel ``k``'s weights, one row a node, the uncommitted node last (read-only)."""
        return _read_only(self.arrays[3 * self._channel(k)][: self.n + 1])

    def norms(self, int k):
        """|w_j^k| of every node (read-only)."""
        return _read_only(self.arrays[3 * self._channel(k) + 1][: self.n + 1])

    def inverses(self, int k):
        """1 / (alpha_k + |w_j^k|) of every node (read-only)."""
        return _read_only(self.arrays[3 * self._channel(k) + 2][: self.n + 1])

    def node(self, int k, int j):
        """Node ``j``'s channel-``k`` row (read-only), its norm and its inverse denominator."""
        if not 0 <= j <= self.n:
            raise ParameterError(f"node {j} does not exist: expected 0 to {self.n}")
        k = self._channel(k)
        return _read_only(self.arrays[3 * k][j]), self.norm[k][j], self.inv[k][j]

    def wins(self):
        """How many decisions each committed node has won (read-only)."""
        return _read_only(self.arrays[3 * self.channels][: self.n])

    def marks(self):
        """Each committed node's mark: 0, ``HELD`` or ``RELEASED`` (read-only)."""
        return _read_only(self.arrays[3 * self.channels + 1][: self.n])

    # ----------------------------------------------------------------- the Python interface of the writes
    def commit(self, object inputs):
        """The uncommitted node takes the coded inputs (one a channel) and a new uncommitted node follows; its index."""
        cdef const double* rows[MAX_CHANNELS]
        kept = self._rows(inputs, rows)
        return self.c_commit(rows)

    def learn(self, int j, object inputs):
        """Committed node ``j`` learns the coded inputs (eq 4, each channel at its own rate)."""
        cdef const double* rows[MAX_CHANNELS]
        kept = self._rows(inputs, rows)
        self._node(j)
        self.c_learn(j, rows)

    def assign(self, int k, int j, object row):
        """Committed node ``j``'s channel-``k`` weights become ``row`` (a learning rule of the caller's)."""
        coded = np.array(row, dtype=np.float64)
        check_array(f"row of channel {k}", coded, self.dim[self._channel(k)], 0)
        self._node(j)
        self.c_assign(k, j, data(coded))

    def mark(self, object nodes, int value):
        """Mark committed ``nodes`` with ``value`` (0, ``HELD`` or ``RELEASED``)."""
        nodes = np.asarray(nodes, dtype=np.int64).ravel()
        for j in nodes:  # every node checked before any is marked
            self._node(j)
        for j in nodes:
            self.c_mark(j, value)

    def count_win(self, int j):
        """Committed node ``j`` won a decision."""
        self._node(j)
        self.c_count_win(j)

    def set_wins(self, object counts):
        """The win counts become ``counts``, one per committed node."""
        counts = np.asarray(counts, dtype=np.int64)
        if counts.shape != (self.n,):
            raise ParameterError(f"wins has {counts.size} counts, expected {self.n}: one per committed node")
        self.arrays[3 * self.channels][: self.n] = counts

    def replace(self, object weights, object wins=None):
        """The whole network becomes ``weights`` (one array a channel, the uncommitted row last), its win counts
        ``wins`` (zeros when not given); no node is marked."""
        cdef int k, j, n
        n, counts = checked_network(weights, wins, self.dims)
        self.c_reserve(n + 1)
        self.n = n
        self.arrays[3 * self.channels][:] = 0
        self.arrays[3 * self.channels][:n] = counts
        self.arrays[3 * self.channels + 1][:] = 0
        for k, w in enumerate(weights):
            self.arrays[3 * k][: n + 1] = w
            self.arrays[3 * k][n] = 1.0
        for j in range(n + 1):
            self.refresh(j)
        self.version += 1

    def reserve(self, int rows):
        """Make room for ``rows`` rows in every channel (doubling); True when the arrays were replaced."""
        return self.c_reserve(rows)

    cdef int _channel(self, int k) except -1:
        if not 0 <= k < self.channels:
            raise ParameterError(f"channel {k} does not exist: expected 0 to {self.channels - 1}")
        return k

    cdef int _node(self, long j) except -1:
        if not 0 <= j < self.n:
            raise ParameterError(f"node {j} is not committed: expected 0 to {self.n - 1}")
        return j

    cdef list _rows(self, object inputs, const double** rows):
        """Point ``rows`` at C-contiguous float64 copies of one coded input a channel; the copies, kept alive."""
        cdef int k
        if len(inputs) != self.channels:
            raise ParameterError(f"inputs has {len(inputs)} channels, expected {self.channels}")
        kept = [np.array(x, dtype=np.float64) for x in inputs]  # copies: a read-only view is refused below
        for k in range(self.channels):
            check_array(f"inputs[{k}]", kept[k], self.dim[k], 0)
            rows[k] = data(kept[k])
        return kept


def _read_only(view):
    view.flags.writeable = False
    return view
