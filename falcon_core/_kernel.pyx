# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True, initializedcheck=False
"""The compiled per-step path of TD-FALCON: one call per ``act`` and one per ``learn``.

``Kernel`` is a backend of ``TDFalcon`` as ``falcon_core.reference.Reference`` is: it works on
the arrays that ``FusionART`` owns (bound again whenever the network's version moved without
it) and reproduces the reference's arithmetic operation for operation, except that it sums left to
right where NumPy sums pairwise: the two make the same decisions and learn the same weights to
rounding (the lockstep tests state the tolerance).
Random draws go through the agent's ``numpy`` Generator; inputs not already in the kernel's
form go to the agent's ``falcon_core.inputs.Inputs``, which converts them or raises.
"""

import numpy as np

from falcon_core.agent import Decision
from falcon_core.exploration import lattice_point

cimport numpy as cnp
from cpython.pycapsule cimport PyCapsule_GetPointer
from libc.math cimport INFINITY, isfinite
from numpy.random cimport bitgen_t
from libc.string cimport memcmp, memcpy

cnp.import_array()

cdef enum:
    SLOTS = 4  # cached inputs per channel: current and next state, the constant inputs

cdef double TRACKING_STEP = 0.001  # match tracking: vigilance rises to the failed match + this
cdef enum:  # falcon_core.fusion_art's marks of a node given from outside (rule_hold)
    HELD = 1  # still trusted
    RELEASED = 2  # no longer trusted


# --------------------------------------------------------------------- sums
cdef inline double _min(double a, double b) noexcept nogil:
    return a if a < b else b


cdef inline double row_sum(const double* a, Py_ssize_t n) noexcept nogil:
    """Sum of a[0:n], left to right."""
    cdef double res = 0.0
    cdef Py_ssize_t i
    for i in range(n):
        res += a[i]
    return res


cdef inline double overlap(const double* x, const double* w, Py_ssize_t n) noexcept nogil:
    """|x ^ w| = sum of min(x_i, w_i), left to right."""
    cdef double res = 0.0
    cdef Py_ssize_t i
    for i in range(n):
        res += _min(w[i], x[i])
    return res


cdef inline double _box_centre(const double* row, int i, int dim) noexcept nogil:
    """Entry i of the centre of a complement-coded action box of ``dim`` entries, clipped to [0, 1]."""
    cdef double centre = 0.5 * ((row[i] + 1.0) - row[dim + i])
    return 0.0 if centre < 0.0 else (1.0 if centre > 1.0 else centre)


cdef inline double* _data(cnp.ndarray array):
    return <double*> cnp.PyArray_DATA(array)


cdef int _rows(object array) except -1:
    if not isinstance(array, cnp.ndarray) or (<cnp.ndarray> array).ndim < 1:
        raise ValueError("bind expects NumPy arrays")
    return (<cnp.ndarray> array).shape[0]


cdef void _check_array(str name, object array, int rows, int columns) except *:
    """Refuse an array the kernel would index out of bounds: not float64, not C-contiguous, or the wrong shape."""
    if not isinstance(array, np.ndarray):
        raise ValueError(f"{name} is not a NumPy array")
    a = array
    cdef tuple shape = (rows,)
    if columns:
        shape = (rows, columns)
    if a.dtype != np.float64 or not a.flags.c_contiguous or not a.flags.writeable or tuple(a.shape) != shape:
        raise ValueError(f"{name}: expected a writable C-contiguous float64 array of shape {shape}, "
                         f"got {a.dtype} {tuple(a.shape)}")


cdef bint load_unit_vector(object value, double* out, Py_ssize_t n):
    """Copy a C-contiguous float32 or float64 vector of ``n`` values in [0, 1] into ``out``; False otherwise."""
    cdef cnp.ndarray array
    cdef Py_ssize_t i
    cdef int kind
    cdef double v
    if not isinstance(value, cnp.ndarray):
        return False
    array = <cnp.ndarray> value
    if cnp.PyArray_NDIM(array) != 1 or array.shape[0] != n or not cnp.PyArray_ISCARRAY_RO(array):
        return False
    kind = cnp.PyArray_TYPE(array)
    for i in range(n):
        if kind == cnp.NPY_FLOAT64:
            v = (<double*> cnp.PyArray_DATA(array))[i]
        elif kind == cnp.NPY_FLOAT32:
            v = (<float*> cnp.PyArray_DATA(array))[i]
        else:
            return False
        if not (v >= 0.0 and v <= 1.0):
            return False
        out[i] = v
    return True


cdef bint load_mask(object mask, double* out, Py_ssize_t n):
    """Copy a mask of ``n`` booleans or int8/uint8 0/1 values (None: all valid) into ``out``; False
    unless one is valid."""
    cdef cnp.ndarray array
    cdef char* m
    cdef Py_ssize_t a
    cdef int count = 0
    if mask is None:
        for a in range(n):
            out[a] = 1.0
        return True
    if not isinstance(mask, cnp.ndarray):
        return False
    array = <cnp.ndarray> mask
    if cnp.PyArray_TYPE(array) not in (cnp.NPY_BOOL, cnp.NPY_INT8, cnp.NPY_UINT8) or cnp.PyArray_NDIM(array) != 1:
        return False
    if array.shape[0] != n or not cnp.PyArray_ISCARRAY_RO(array):
        return False
    m = <char*> cnp.PyArray_DATA(array)
    for a in range(n):
        if m[a] != 0 and m[a] != 1:  # [0, 2, 1, 0, 0] is no mask: the checker names it
            return False
        out[a] = m[a]
        count += m[a]
    return count > 0


# --------------------------------------------------------------------- activation cache
cdef class _Cache:
    """Every node's overlap |x ^ w_j| for the last few inputs of one channel, patched on learning."""

    cdef Py_ssize_t dim, capacity, used, next_slot
    cdef cnp.ndarray keys_array, overlaps_array
    cdef double* keys
    cdef double* overlaps
    cdef double norms[SLOTS]  # |x| of each cached input

    def __cinit__(self, Py_ssize_t dim, Py_ssize_t capacity):
        self.dim = dim
        self.keys_array = np.zeros((SLOTS, dim))
        self.keys = _data(self.keys_array)
        self.resize(capacity)

    cdef void resize(self, Py_ssize_t capacity):
        self.capacity = capacity
        self.overlaps_array = np.zeros((SLOTS, capacity))
        self.overlaps = _data(self.overlaps_array)
        self.used = 0
        self.next_slot = 0

    cdef void clear(self) noexcept:
        self.used = 0
        self.next_slot = 0

    cdef Py_ssize_t find(self, const double* x, const double* w, Py_ssize_t rows) noexcept:
        """The slot of input ``x``, filled over ``rows`` nodes of ``w`` when it is not cached."""
        cdef Py_ssize_t s, j
        cdef double* row
        for s in range(self.used):
            if memcmp(self.keys + s * self.dim, x, self.dim * sizeof(double)) == 0:
                return s
        s = self.next_slot
        self.next_slot = (s + 1) % SLOTS
        if self.used < SLOTS:
            self.used += 1
        memcpy(self.keys + s * self.dim, x, self.dim * sizeof(double))
        self.norms[s] = row_sum(x, self.dim)
        row = self.overlaps + s * self.capacity
        for j in range(rows):
            row[j] = overlap(x, w + j * self.dim, self.dim)
        return s

    cdef void patch(self, Py_ssize_t j, const double* wj) noexcept:
        cdef Py_ssize_t s
        for s in range(self.used):
            self.overlaps[s * self.capacity + j] = overlap(self.keys + s * self.dim, wj, self.dim)


# --------------------------------------------------------------------- candidate order
cdef inline bint _before(const double* choice, int a, int b) noexcept nogil:
    """True when candidate a is tried before b: higher choice first, ties by lower index."""
    return choice[a] > choice[b] or (choice[a] == choice[b] and a < b)


cdef void _sift_down(int* heap, int size, int start, const double* choice) noexcept nogil:
    cdef int root = start, child, best, tmp
    while True:
        child = 2 * root + 1
        if child >= size:
            return
        best = child
        if child + 1 < size and _before(choice, heap[child + 1], heap[child]):
            best = child + 1
        if not _before(choice, heap[best], heap[root]):
            return
        tmp = heap[root]; heap[root] = heap[best]; heap[best] = tmp
        root = best



cdef class _Search:
    """The buffers of one match-tracking search: choice, the other-channel test, the heap."""

    cdef cnp.ndarray choice_array, ok_array, heap_array
    cdef double* choice
    cdef char* ok
    cdef int* heap

    def __cinit__(self, Py_ssize_t capacity):
        self.choice_array = np.zeros(capacity)
        self.ok_array = np.zeros(capacity, dtype=np.uint8)
        self.heap_array = np.zeros(capacity, dtype=np.int32)
        self.choice = _data(self.choice_array)
        self.ok = <char*> cnp.PyArray_DATA(self.ok_array)
        self.heap = <int*> cnp.PyArray_DATA(self.heap_array)


cdef enum Verify:
    NO_VERIFY = 0
    VERIFY_RESET = 1  # an unconfirmed candidate is reset (raises the state vigilance)


cdef class Kernel:
    """The TD-FALCON step for one agent's network: DA and AE selection, look-ups, TD learning."""

    # dimensions
    cdef readonly int state_dim, n_actions, action_dim
    cdef readonly bint continuous
    cdef int d1, d2, n_complement
    cdef cnp.ndarray complement_array
    cdef long* complement
    # parameters
    cdef double alpha[3]
    cdef double beta[3]
    cdef double gamma[3]
    cdef double rho[3]
    cdef double learning_rate, discount, initial_q, verify_margin, containment, window_low, window_high
    cdef bint direct, verify, use_containment, use_window
    cdef bint perfect_mismatch, lookup_vigilance, learn_reward_choice, sarsa, terminal_direct, lookup_contain
    cdef int bound  # 0: upper (the paper's rule), 1: both sides, 2: none
    cdef object explore_lattice  # continuous: random actions on this many values per entry (None: uniform)
    cdef bint terminal_reward
    cdef public bint literal  # AE look-ups as one full pass per action (the paper's timing); same results
    # the network (FusionART's arrays)
    cdef readonly int n, capacity
    cdef list arrays
    cdef object art, rng, schedule, checker  # the network, the agent's random stream, epsilon, input checks
    cdef object bit_generator  # the rng's, kept alive for ``bitgen``
    cdef bitgen_t* bitgen  # its C interface: next_double is exactly the draw of ``rng.random()``
    cdef long bound_version  # the network's version the bound arrays and caches are those of
    cdef cnp.int64_t* wins
    cdef unsigned char* held  # 1: the node holds an inserted rule (rule_hold)
    cdef bint use_hold
    cdef double rule_hold
    cdef double* w1
    cdef double* w2
    cdef double* w3
    cdef double* norm1
    cdef double* norm2
    cdef double* norm3
    cdef double* inv1
    cdef double* inv2
    cdef double* inv3
    # caches and buffers
    cdef _Cache cache1, cache2
    cdef _Search outer, inner
    cdef cnp.ndarray term_array, inputs
    cdef double* term1
    cdef double* x1
    cdef double* y1
    cdef double* x2
    cdef double* ones2
    cdef double* mask2
    cdef double* proposed  # the coded action a candidate proposes (continuous verification)
    cdef const double* searched  # the state of the direct-access search under way
    cdef double x3[2]
    cdef double greedy3[2]
    cdef cnp.ndarray action_buffers  # q_of, looked_up, node_of and picks: n_actions entries each
    cdef double* q_of  # the look-ups of one decision, by action
    cdef double* looked_up  # 1 once q_of holds this decision's look-up of the action
    cdef int* node_of
    cdef int* picks
    # the last decision
    cdef readonly int last_node  # -1: none (random or uncommitted)
    cdef readonly double last_q  # NaN: none
    cdef readonly bint last_explored

    def __cinit__(self, int state_dim, object complement, int n_actions, int action_dim, dict p, bint direct):
        cdef int k, width
        self.state_dim = state_dim
        self.complement_array = np.ascontiguousarray(complement, dtype=np.int_)
        self.complement = <long*> cnp.PyArray_DATA(self.complement_array)
        self.n_complement = self.complement_array.shape[0]
        self.d1 = state_dim + self.n_complement
        self.continuous = action_dim > 0
        self.n_actions = n_actions
        self.action_dim = action_dim
        self.d2 = 2 * action_dim if self.continuous else n_actions
        # the per-action buffers, sized for any number of actions (two doubles, then two ints, an action)
        width = max(n_actions, 1)
        self.action_buffers = np.zeros(3 * width, dtype=np.float64)
        self.q_of = _data(self.action_buffers)
        self.looked_up = self.q_of + width
        self.node_of = <int*> (self.looked_up + width)
        self.picks = self.node_of + width
        for k in range(3):
            self.alpha[k] = p["alpha"][k]
            self.beta[k] = p["beta"][k]
            self.gamma[k] = p["gamma"][k]
            self.rho[k] = p["rho"][k]
        self.learning_rate = p["learning_rate"]
        self.discount = p["discount"]
        self.initial_q = p["initial_q"]
        self.direct = direct
        self.verify = p["verify_margin"] is not None
        self.verify_margin = p["verify_margin"] if self.verify else 0.0
        self.use_containment = p["containment"] is not None
        self.containment = p["containment"] if self.use_containment else 0.0
        self.use_window = p["q_window"] is not None
        self.window_low = p["q_window"][0] if self.use_window else 0.0
        self.window_high = p["q_window"][1] if self.use_window else 0.0
        self.perfect_mismatch = p["perfect_mismatch"]
        self.lookup_vigilance = p["lookup_vigilance"]
        self.lookup_contain = p["lookup_containment"] and self.use_containment
        self.learn_reward_choice = p["learn_reward_choice"]
        self.bound = ("upper", "both", "none").index(p["bound"])
        self.explore_lattice = p["explore_lattice"]
        self.use_hold = p["rule_hold"] is not None
        self.rule_hold = p["rule_hold"] if self.use_hold else 0.0
        self.sarsa = p["td_rule"] == "sarsa"
        self.terminal_direct = p["terminal"] == "direct"
        self.terminal_reward = p["terminal"] == "bootstrap"
        self.literal = False
        self.inputs = np.zeros(2 * self.d1 + 4 * self.d2)
        self.x1 = _data(self.inputs)
        self.y1 = self.x1 + self.d1
        self.x2 = self.y1 + self.d1
        self.ones2 = self.x2 + self.d2
        self.mask2 = self.ones2 + self.d2
        self.proposed = self.mask2 + self.d2
        for k in range(self.d2):
            self.ones2[k] = 1.0
        self.greedy3[0] = 1.0
        self.greedy3[1] = 0.0
        self.cache1 = _Cache(self.d1, 2)
        self.cache2 = _Cache(self.d2, 2)
        self.last_node = -1
        self.last_q = float("nan")
        self.last_explored = False
        self.bound_version = -1

    def attach(self, object art, object rng, object schedule, object checker):
        """Serve an agent: its network (a ``FusionART``), random Generator, exploration schedule and
        input checks (a ``falcon_core.inputs.Inputs``)."""
        self.art, self.rng, self.schedule, self.checker = art, rng, schedule, checker
        self.bit_generator = rng.bit_generator
        self.bitgen = <bitgen_t*> PyCapsule_GetPointer(self.bit_generator.capsule, "BitGenerator")
        self.bound_version = -1

    cdef inline bint explores(self, bint explore, double epsilon):
        """One draw of the epsilon-greedy coin (the same number ``rng.random()`` would give)."""
        if not explore:
            return False
        with self.bit_generator.lock:
            return self.bitgen.next_double(self.bitgen.state) < epsilon

    cdef void sync(self) except *:
        """Bind the network's arrays again when its version moved without the kernel (growth, set_weights)."""
        if self.art.version != self.bound_version:
            weights, norms, inverses, wins, held = self.art.storage()
            self.bind(list(weights), list(norms), list(inverses), wins, held, self.art.n_nodes)
            self.bound_version = self.art.version

    def bind(self, list weights, list norms, list inverses, object wins, object held, int n):
        """Work on these arrays (FusionART's, capacity rows each) with ``n`` committed nodes; clears the caches.

        Every array is checked here, once per growth, so that no call can read or write outside
        it: a wrong array raises ``ValueError`` and leaves the kernel bound as it was.
        """
        cdef int capacity, k
        cdef int dims[3]
        dims[0] = self.d1; dims[1] = self.d2; dims[2] = 2
        if len(weights) != 3 or len(norms) != 3 or len(inverses) != 3:
            raise ValueError("bind expects three weight, norm and inverse-denominator arrays, one per channel")
        capacity = _rows(weights[0])
        for k in range(3):
            _check_array(f"weights[{k}]", weights[k], capacity, dims[k])
            _check_array(f"norms[{k}]", norms[k], capacity, 0)
            _check_array(f"inverses[{k}]", inverses[k], capacity, 0)
        if not isinstance(wins, np.ndarray) or wins.dtype != np.int64 or not wins.flags.c_contiguous \
                or not wins.flags.writeable or tuple(wins.shape) != (capacity,):
            raise ValueError(f"wins: expected a writable C-contiguous int64 array of shape ({capacity},)")
        if not isinstance(held, np.ndarray) or held.dtype != np.uint8 or not held.flags.c_contiguous \
                or not held.flags.writeable or tuple(held.shape) != (capacity,):
            raise ValueError(f"held: expected a writable C-contiguous uint8 array of shape ({capacity},)")
        if n < 0 or n + 1 > capacity:
            raise ValueError(f"n={n} committed nodes does not fit arrays of {capacity} rows (expected n + 1 <= rows)")
        self.arrays = weights + norms + inverses + [wins, held]  # kept alive while the pointers below are used
        self.wins = <cnp.int64_t*> cnp.PyArray_DATA(wins)
        self.held = <unsigned char*> cnp.PyArray_DATA(held)
        self.w1 = _data(weights[0]); self.w2 = _data(weights[1]); self.w3 = _data(weights[2])
        self.norm1 = _data(norms[0]); self.norm2 = _data(norms[1]); self.norm3 = _data(norms[2])
        self.inv1 = _data(inverses[0]); self.inv2 = _data(inverses[1]); self.inv3 = _data(inverses[2])
        self.n = n
        if capacity != self.capacity:
            self.capacity = capacity
            self.term_array = np.zeros(capacity)
            self.term1 = _data(self.term_array)
            self.outer = _Search(capacity)
            self.inner = _Search(capacity)
            self.cache1.resize(capacity)
            self.cache2.resize(capacity)
        self.clear()

    def clear(self):
        """Forget every cached activation (after the weights changed outside the kernel)."""
        self.cache1.clear()
        self.cache2.clear()

    # ----------------------------------------------------------------- inputs
    cdef bint load_state(self, object state, double* out):
        """Check a raw state (a float32 or float64 vector) and write it complement-coded to ``out``."""
        cdef int i
        if not load_unit_vector(state, out, self.state_dim):
            return False
        for i in range(self.n_complement):
            out[self.state_dim + i] = 1.0 - out[self.complement[i]]
        return True

    cdef bint load_action(self, object action, double* out, int* index):
        """A discrete action (an integer) or a continuous one (a vector in [0, 1], complement-coded)."""
        cdef int i
        cdef long a
        if not self.continuous:
            if isinstance(action, (bool, np.bool_)) or not isinstance(action, (int, np.integer)):
                return False
            a = action
            if a < 0 or a >= self.n_actions:
                return False
            index[0] = a
            for i in range(self.d2):
                out[i] = 1.0 if i == a else 0.0
            return True
        if not load_unit_vector(action, out, self.action_dim):
            return False
        for i in range(self.action_dim):
            out[self.action_dim + i] = 1.0 - out[i]
        index[0] = -1
        return True

    # ----------------------------------------------------------------- per-node quantities
    cdef inline double readout(self, int j) noexcept:
        return self.w3[2 * j]

    cdef inline bint outside(self, const double* over1, int j) noexcept:
        """Whether committed node j's state box holds the state (overlaps ``over1``) by less than the containment."""
        if j >= self.n:
            return False
        return (over1[j] / self.norm1[j] if self.norm1[j] > 0.0 else 1.0) < self.containment

    cdef inline double match_of(self, _Cache cache, Py_ssize_t slot, int j) noexcept:
        cdef double norm = cache.norms[slot]
        if j == self.n or norm <= 0.0:
            return 1.0
        return cache.overlaps[slot * cache.capacity + j] / norm

    cdef Py_ssize_t state_terms(self, const double* x) noexcept:
        """Fill term1 with gamma_1 |x ^ w_j| / (alpha_1 + |w_j|) for every node; return x's cache slot."""
        cdef Py_ssize_t slot
        cdef double* over
        cdef int j
        if self.literal:
            self.cache1.clear()
        slot = self.cache1.find(x, self.w1, self.n + 1)
        over = self.cache1.overlaps + slot * self.capacity
        for j in range(self.n + 1):
            self.term1[j] = (over[j] * self.inv1[j]) * self.gamma[0]
        return slot

    # ----------------------------------------------------------------- the search
    cdef int search(self, _Search s, Py_ssize_t slot, int verify, bint perfect, bint* overwrite):
        """Match-tracking search: candidates by decreasing choice (ties: lowest index), choice -inf left out.

        ``s.ok[j]`` tells whether node j passes every channel but the state. Each reset raises
        the state vigilance to the reset node's state match plus the tracking step (at most 1).
        """
        cdef int j, top = -1, size = 0, i
        cdef bint first = True
        cdef double m, vigilance, highest = -INFINITY
        cdef double* choice = s.choice
        overwrite[0] = False
        for j in range(self.n + 1):
            if choice[j] > -INFINITY and (top < 0 or choice[j] > choice[top]):
                top = j
        j = top
        while True:
            vigilance = _min(highest + TRACKING_STEP, 1.0)
            if vigilance < self.rho[0]:
                vigilance = self.rho[0]
            m = self.match_of(self.cache1, slot, j)
            if s.ok[j] and m >= vigilance:
                if not (verify == VERIFY_RESET and j < self.n and not self.confirmed(j, slot)):
                    return j
            elif perfect and m == 1.0:
                overwrite[0] = True
                return j
            if m > highest:
                highest = m
            if first:
                first = False
                for i in range(self.n + 1):
                    if i != top and choice[i] > -INFINITY:
                        s.heap[size] = i
                        size += 1
                for i in range(size // 2 - 1, -1, -1):
                    _sift_down(s.heap, size, i, choice)
            if size == 0:
                return self.n  # not reached: the uncommitted node always resonates
            j = s.heap[0]
            size -= 1
            s.heap[0] = s.heap[size]
            _sift_down(s.heap, size, 0, choice)

    cdef bint confirmed(self, int j, Py_ssize_t slot):
        """Verification: the look-up of the action node j proposes is at least its Q minus the margin."""
        cdef int a, best = 0, i
        cdef double value, top = -INFINITY, centre
        cdef double* row = self.w2 + j * self.d2
        if self.continuous:  # the steering it proposes is its box centre
            for i in range(self.action_dim):
                centre = _box_centre(row, i, self.action_dim)
                self.proposed[i] = centre
                self.proposed[self.action_dim + i] = 1.0 - centre
            return self.q_coded(self.searched, self.proposed, -1) >= self.readout(j) - self.verify_margin
        for a in range(self.n_actions):
            value = row[a] * self.mask2[a]
            if value > top:
                top = value
                best = a
        if self.mask2[best] == 0.0:
            return False  # the proposed action is not valid: its look-up is -inf
        return self.lookup(slot, best) >= self.readout(j) - self.verify_margin

    cdef double lookup(self, Py_ssize_t slot, int a):
        """Q(s, a) of the state in cache slot ``slot``: (S, onehot(a), (1, 1)), reward left out of the choice."""
        cdef int j, node, top = 0
        cdef double c, w, best = -INFINITY
        cdef bint unused
        cdef _Search s = self.inner
        cdef double* over1 = self.cache1.overlaps + slot * self.capacity
        if self.looked_up[a]:
            return self.q_of[a]
        for j in range(self.n + 1):
            w = self.w2[j * self.d2 + a]
            c = self.term1[j] + (w * self.inv2[j]) * self.gamma[1]
            if self.lookup_contain and self.outside(over1, j):  # only boxes that contain the state answer
                c = -INFINITY
            s.choice[j] = c
            s.ok[j] = w >= self.rho[1] or j == self.n
            if c > best:
                best = c
                top = j
        if not self.lookup_vigilance:
            node = top
        else:
            node = self.search(s, slot, NO_VERIFY, False, &unused)
        self.looked_up[a] = 1.0
        self.node_of[a] = node
        self.q_of[a] = self.initial_q if node == self.n else self.readout(node)
        return self.q_of[a]

    cdef void forget_lookups(self) noexcept:
        cdef int a
        for a in range(self.n_actions):
            self.looked_up[a] = 0.0

    cdef int direct_search(self, const double* x, bint masked, bint verify):
        """DA: one search with (S, the valid actions, (1, 0)) over all three channels."""
        cdef Py_ssize_t slot = self.state_terms(x)
        cdef double* action_input = self.mask2 if masked else self.ones2
        cdef double* over1 = self.cache1.overlaps + slot * self.capacity
        cdef _Search s = self.outer
        cdef int j
        cdef double c, o2, o3
        cdef bint ok
        cdef bint unused
        for j in range(self.n + 1):
            o2 = overlap(action_input, self.w2 + j * self.d2, self.d2)
            o3 = overlap(self.greedy3, self.w3 + 2 * j, 2)
            c = (self.term1[j] + (o2 * self.inv2[j]) * self.gamma[1]) + (o3 * self.inv3[j]) * self.gamma[2]
            ok = True
            if self.use_containment and self.outside(over1, j):
                c = -INFINITY
                ok = False
            s.choice[j] = c
            s.ok[j] = ok
        if verify and self.verify:
            self.forget_lookups()
            self.searched = x
            return self.search(s, slot, VERIFY_RESET, False, &unused)
        return self.search(s, slot, NO_VERIFY, False, &unused)

    cdef double max_q(self, const double* y):
        """max_a' Q(s', a') for the state y and the valid actions in ``mask2``."""
        cdef int a, j
        cdef double best = -INFINITY
        if self.direct or self.continuous:
            j = self.direct_search(y, not self.continuous, False)
            return self.initial_q if j == self.n else self.readout(j)
        self.state_terms(y)
        self.forget_lookups()
        for a in range(self.n_actions):
            if self.mask2[a] != 0.0:
                if self.literal:
                    self.state_terms(y)
                best = max(best, self.lookup(self.cache1.find(y, self.w1, self.n + 1), a))
        return best

    cdef double q_coded(self, const double* x, const double* xa, int a):
        """Q(s, a) for a coded state and action: the look-up of the action enumeration."""
        cdef Py_ssize_t slot = self.state_terms(x)
        cdef Py_ssize_t slot2
        cdef double* over1
        cdef int j, node, top = 0
        cdef double c
        cdef bint unused
        cdef _Search s = self.inner
        if not self.continuous:
            self.forget_lookups()
            return self.lookup(slot, a)
        slot2 = self.cache2.find(xa, self.w2, self.n + 1)
        over1 = self.cache1.overlaps + slot * self.capacity
        for j in range(self.n + 1):
            c = self.term1[j] + (self.cache2.overlaps[slot2 * self.capacity + j] * self.inv2[j]) * self.gamma[1]
            if self.lookup_contain and self.outside(over1, j):  # only boxes that contain the state answer
                c = -INFINITY
            s.choice[j] = c
            s.ok[j] = self.match_of(self.cache2, slot2, j) >= self.rho[1] or j == self.n
            if c > s.choice[top]:
                top = j
        node = self.search(s, slot, NO_VERIFY, False, &unused) if self.lookup_vigilance else top
        return self.initial_q if node == self.n else self.readout(node)

    # ----------------------------------------------------------------- learning
    cdef void learn_target(self, const double* x, const double* xa, int a, double q_new):
        """Search for the node to learn (S, A, (Q, 1 - Q)) into and learn it (eq 4)."""
        cdef Py_ssize_t slot = self.state_terms(x)
        cdef Py_ssize_t slot2 = 0
        cdef double* over1 = self.cache1.overlaps + slot * self.capacity
        cdef _Search s = self.outer
        cdef int j
        cdef double c, m2, o3, gap, w
        cdef bint ok, overwrite, own, inside
        if self.continuous:
            slot2 = self.cache2.find(xa, self.w2, self.n + 1)
        for j in range(self.n + 1):
            if self.continuous:
                c = self.term1[j] + (self.cache2.overlaps[slot2 * self.capacity + j] * self.inv2[j]) * self.gamma[1]
                m2 = self.match_of(self.cache2, slot2, j)
            else:
                w = self.w2[j * self.d2 + a]
                c = self.term1[j] + (w * self.inv2[j]) * self.gamma[1]
                m2 = w
            o3 = _min(self.w3[2 * j], q_new) + _min(self.w3[2 * j + 1], 1.0 - q_new)
            if self.learn_reward_choice:
                c += (o3 * self.inv3[j]) * self.gamma[2]
            ok = m2 >= self.rho[1] and o3 >= self.rho[2]
            if self.use_window:
                gap = q_new - self.readout(j)
                ok = ok and gap >= self.window_low and gap <= self.window_high
            if self.use_hold and j < self.n and self.held[j]:
                inside = self.norm1[j] <= 0.0 or over1[j] / self.norm1[j] >= 1.0
                if self.held[j] == HELD:
                    own = inside and m2 >= self.rho[1]  # a held rule's action, a state in its box
                    if q_new < self.rule_hold:
                        if own:
                            self.held[j] = RELEASED  # a held rule whose own action fails loses its hold for good
                        else:
                            ok = False  # the other held rules do not learn it
                    else:
                        ok = ok and own  # a held rule learns targets of its own action in its box only
                ok = ok and inside  # a given rule, held or released, learns only states its box contains
            s.choice[j] = c
            s.ok[j] = ok or j == self.n
        j = self.search(s, slot, NO_VERIFY, self.perfect_mismatch, &overwrite)
        self.x3[0] = q_new
        self.x3[1] = 1.0 - q_new
        self.learn_node(j, overwrite, x, xa)
        if self.use_hold and j < self.n and self.held[j] == HELD:
            self.w3[2 * j] = q_new  # its Q is the target, up as well as down; its boxes stay (the state inside)
            self.w3[2 * j + 1] = 1.0 - q_new
            self.refresh(j)

    cdef void learn_node(self, int j, bint overwrite, const double* x, const double* xa):
        cdef int k, i, dim
        cdef double b
        cdef double* row
        cdef const double* inputs[3]
        cdef double* weights[3]
        cdef int dims[3]
        inputs[0] = x; inputs[1] = xa; inputs[2] = self.x3
        weights[0] = self.w1; weights[1] = self.w2; weights[2] = self.w3
        dims[0] = self.d1; dims[1] = self.d2; dims[2] = 2
        if j == self.n:
            for k in range(3):
                memcpy(weights[k] + j * dims[k], inputs[k], dims[k] * sizeof(double))
                row = weights[k] + (j + 1) * dims[k]
                for i in range(dims[k]):
                    row[i] = 1.0
            self.n += 1
            self.refresh(j)
            self.refresh(j + 1)
            return
        for k in range(3):
            dim = dims[k]
            row = weights[k] + j * dim
            b = self.beta[k]
            if overwrite:
                memcpy(row, inputs[k], dim * sizeof(double))
            elif b == 1.0:
                for i in range(dim):
                    row[i] = _min(row[i], inputs[k][i])
            elif b > 0.0:
                for i in range(dim):
                    row[i] = (1.0 - b) * row[i] + b * _min(row[i], inputs[k][i])
        self.refresh(j)

    cdef void refresh(self, int j) noexcept:
        """Recompute node j's norms and inverse denominators and patch the caches."""
        cdef double norm
        norm = row_sum(self.w1 + j * self.d1, self.d1)
        self.norm1[j] = norm
        self.inv1[j] = 1.0 / (self.alpha[0] + norm)
        norm = row_sum(self.w2 + j * self.d2, self.d2)
        self.norm2[j] = norm
        self.inv2[j] = 1.0 / (self.alpha[1] + norm)
        norm = row_sum(self.w3 + 2 * j, 2)
        self.norm3[j] = norm
        self.inv3[j] = 1.0 / (self.alpha[2] + norm)
        self.cache1.patch(j, self.w1 + j * self.d1)
        if self.continuous:
            self.cache2.patch(j, self.w2 + j * self.d2)

    # ----------------------------------------------------------------- the public verbs
    cdef object pick(self, object rng, int count, bint always):
        if count == 1 and not always:
            return self.picks[0]
        return self.picks[rng.integers(count)]

    cdef object random_valid(self, object rng):
        cdef int a, count = 0
        for a in range(self.n_actions):
            if self.mask2[a] != 0.0:
                self.picks[count] = a
                count += 1
        return self.pick(rng, count, True)

    @property
    def last_decision(self):
        """What the last ``act`` did: the winning node (None if random), its Q, whether it explored."""
        return Decision(None if self.last_node < 0 else self.last_node,
                        None if self.last_q != self.last_q else self.last_q, self.last_explored)

    def act(self, object state, object mask, bint explore):
        """Choose an action for ``state`` (random with probability epsilon if ``explore``) and count its node's win."""
        cdef double epsilon = self.schedule.value if explore else 0.0
        self.sync()
        action = self.decide(state, mask, self.rng, explore, epsilon)
        if action is None:  # not in the kernel's form: convert it, or raise naming what is wrong
            state = self.checker.state(state, "state")
            if not self.continuous:
                mask = self.checker.mask(mask, "mask")
            action = self.decide(state, mask, self.rng, explore, epsilon)
        if self.last_node >= 0:
            self.wins[self.last_node] += 1
        return action

    def learn(self, object state, object action, object reward, object next_state, bint done,
              object next_mask, object next_action):
        """Learn one transition by the TD rule (or the terminal rule) and return the new Q."""
        cdef double r, q_new
        cdef int committed
        self.sync()
        if self.n + 2 > self.capacity:  # a commit writes the next uncommitted row
            self.art.reserve(self.n + 2)
            self.sync()
        committed = self.n
        if isinstance(reward, float) and 0.0 <= <double> reward <= 1.0:
            r = reward
        else:
            r = self.checker.reward(reward)
        q_new = self.update(state, action, r, next_state, done, next_mask, next_action)
        if q_new != q_new:  # an input not in the kernel's form: convert it, or raise naming what is wrong
            state = self.checker.state(state, "state")
            action = self.checker.action(action, "action")
            next_state = self.checker.state(next_state, "next_state")
            if not done:
                if self.sarsa:
                    next_action = self.checker.action(next_action, "next_action")
                elif not self.continuous:
                    next_mask = self.checker.mask(next_mask, "next_mask")
            q_new = self.update(state, action, r, next_state, done, next_mask, next_action)
        if self.n != committed:
            self.art.committed(self.n)
        self.bound_version += 1
        self.art.version = self.bound_version
        return q_new

    def q_value(self, object state, object action):
        """Q(state, action) read from the resonating node (``initial_q`` when none is known)."""
        self.sync()
        q = self.read_q(state, action)
        if q != q:
            q = self.read_q(self.checker.state(state, "state"), self.checker.action(action, "action"))
        return q

    cdef object decide(self, object state, object mask, object rng, bint explore, double epsilon):
        """Choose an action (if ``explore``, a random one with probability ``epsilon``); None for an invalid input."""
        cdef int j, a, count
        cdef double best, value
        cdef double* row
        if not self.load_state(state, self.x1):
            return None
        if self.continuous:
            return self.act_continuous(rng, explore, epsilon)
        if not load_mask(mask, self.mask2, self.n_actions):
            return None
        self.last_node = -1
        self.last_q = float("nan")
        self.last_explored = False
        if self.explores(explore, epsilon):
            j = self.held_winner(True)
            if j < 0:
                self.last_explored = True
                return self.random_valid(rng)
            return self.read_out(j, rng)
        if not self.direct:
            self.state_terms(self.x1)
            self.forget_lookups()
            best = -INFINITY
            for a in range(self.n_actions):
                if self.mask2[a] != 0.0:
                    if self.literal:
                        self.state_terms(self.x1)
                    self.lookup(self.cache1.find(self.x1, self.w1, self.n + 1), a)
                    best = max(best, self.q_of[a])
            count = 0
            for a in range(self.n_actions):
                if self.mask2[a] != 0.0 and self.q_of[a] == best:
                    self.picks[count] = a
                    count += 1
            a = self.pick(rng, count, False)
            self.last_node = -1 if self.node_of[a] == self.n else self.node_of[a]
            self.last_q = self.q_of[a]
            return a
        j = self.direct_search(self.x1, True, True)
        if j == self.n:
            self.last_q = self.initial_q
            return self.random_valid(rng)
        return self.read_out(j, rng)

    cdef object read_out(self, int j, object rng):
        """Committed node j's action: its best valid one (ties at random)."""
        cdef int a, count = 0
        cdef double best = -INFINITY, value
        cdef double* row = self.w2 + j * self.d2
        self.last_node = j
        self.last_q = self.readout(j)
        for a in range(self.n_actions):
            best = max(best, row[a] * self.mask2[a])
        if best <= 0.0:
            return self.random_valid(rng)
        for a in range(self.n_actions):
            value = row[a] * self.mask2[a]
            if value == best:
                self.picks[count] = a
                count += 1
        return self.pick(rng, count, False)

    cdef int held_winner(self, bint masked):
        """At an exploring step: the DA winner when it is a held rule with Q >= rule_hold, else -1."""
        cdef int j
        cdef bint any_held = False
        if not self.use_hold:
            return -1
        for j in range(self.n):
            if self.held[j] == HELD:
                any_held = True
                break
        if not any_held:
            return -1
        j = self.direct_search(self.x1, masked, True)
        if j < self.n and self.held[j] == HELD and self.readout(j) >= self.rule_hold:
            return j
        return -1

    cdef object act_continuous(self, object rng, bint explore, double epsilon):
        cdef int j, i
        cdef cnp.ndarray out
        cdef double* o
        cdef double* row
        self.last_node = -1
        self.last_q = float("nan")
        self.last_explored = False
        if self.explores(explore, epsilon):
            j = self.held_winner(False)
            if j < 0:
                self.last_explored = True
                return lattice_point(rng.random(self.action_dim), self.explore_lattice)
        else:
            j = self.direct_search(self.x1, False, True)
        if j == self.n:
            self.last_q = self.initial_q
            return lattice_point(rng.random(self.action_dim), self.explore_lattice)
        self.last_node = j
        self.last_q = self.readout(j)
        out = np.empty(self.action_dim)
        o = _data(out)
        row = self.w2 + j * self.d2
        for i in range(self.action_dim):
            o[i] = _box_centre(row, i, self.action_dim)
        return out

    cdef double update(self, object state, object action, double reward, object next_state, bint done,
                       object next_mask, object next_action) except? -1.0:
        """Learn one transition by the TD rule; the new Q, or NaN (nothing changed) when an input is invalid.

        There must be room for one more node (capacity >= committed nodes + 2): ``learn`` makes it.
        """
        cdef int a = -1
        cdef double q, q_new, future, td
        if self.n + 2 > self.capacity:  # a commit writes the next uncommitted row
            raise ValueError(f"learn needs room for {self.n + 2} rows, the bound arrays have {self.capacity}: "
                             "reserve and bind first")
        if not self.load_state(state, self.x1) or not self.load_action(action, self.x2, &a):
            return float("nan")
        if done and not load_unit_vector(next_state, self.y1, self.state_dim):
            return float("nan")  # not read at a terminal step, but a wrong one is still the caller's mistake
        q = 0.0
        if not (done and self.terminal_direct):
            q = self.q_coded(self.x1, self.x2, a)
        if done and self.terminal_direct:
            q_new = _min(1.0, max(0.0, reward))
            self.learn_target(self.x1, self.x2, a, q_new)
            return q_new
        if done:
            future = reward if self.terminal_reward else 0.0
        else:
            if not self.load_state(next_state, self.y1):
                return float("nan")
            if self.sarsa:
                future = self.q_sarsa(next_action)
                if future != future:
                    return float("nan")
            else:
                if not self.continuous and not load_mask(next_mask, self.mask2, self.n_actions):
                    return float("nan")
                future = self.max_q(self.y1)
        td = reward + self.discount * future - q
        if self.bound == 0 or (self.bound == 1 and td >= 0.0):
            q_new = q + self.learning_rate * td * (1.0 - q)
        elif self.bound == 1:
            q_new = q + self.learning_rate * td * q
        else:
            q_new = q + self.learning_rate * td
        q_new = _min(1.0, max(0.0, q_new))
        self.learn_target(self.x1, self.x2, a, q_new)
        return q_new

    cdef double q_sarsa(self, object next_action):
        cdef int a = -1
        cdef cnp.ndarray coded = np.empty(self.d2)
        if next_action is None or not self.load_action(next_action, _data(coded), &a):
            return float("nan")
        return self.q_coded(self.y1, _data(coded), a)

    cdef double read_q(self, object state, object action) except? -1.0:
        """Q(state, action), or NaN when an input is invalid."""
        cdef int a = -1
        if not self.load_state(state, self.y1) or not self.load_action(action, self.x2, &a):
            return float("nan")
        return self.q_coded(self.y1, self.x2, a)


# --------------------------------------------------------------------- the backprop baseline
from libc.math cimport exp


cdef class BPKernel:
    """Forward and backward passes of the BP Q-learner's 1-hidden-layer sigmoid network, in place.

    The weights are the learner's arrays: ``w1`` (state + actions + bias rows, hidden columns),
    ``w2`` (hidden + bias), and their momentum terms ``dw1``, ``dw2``.
    """

    cdef int state_dim, n_actions, hidden, rows
    cdef double bp_rate, momentum, learning_rate, discount
    cdef bint bounded, terminal_reward
    cdef list arrays
    cdef double* w1
    cdef double* w2
    cdef double* dw1
    cdef double* dw2
    cdef cnp.ndarray buffers
    cdef double* s
    cdef double* s2
    cdef double* base
    cdef double* h
    cdef double* grad
    cdef cnp.ndarray action_buffers
    cdef double* q_of
    cdef double* valid
    cdef cnp.ndarray pick_buffer
    cdef int* picks
    cdef readonly double last_q  # NaN: explored

    def __cinit__(self, int state_dim, int n_actions, dict p):
        self.action_buffers = np.zeros(2 * max(n_actions, 1))  # any number of actions
        self.q_of = _data(self.action_buffers)
        self.valid = self.q_of + max(n_actions, 1)
        self.pick_buffer = np.zeros(max(n_actions, 1), dtype=np.intc)
        self.picks = <int*> cnp.PyArray_DATA(self.pick_buffer)
        self.state_dim = state_dim
        self.n_actions = n_actions
        self.hidden = p["hidden"]
        self.rows = state_dim + n_actions + 1
        self.bp_rate = p["bp_rate"]
        self.momentum = p["momentum"]
        self.learning_rate = p["learning_rate"]
        self.discount = p["discount"]
        self.bounded = p["bounded"]
        self.terminal_reward = p["terminal"] == "bootstrap"
        self.buffers = np.zeros(2 * state_dim + 3 * self.hidden)
        self.s = _data(self.buffers)
        self.s2 = self.s + state_dim
        self.base = self.s2 + state_dim
        self.h = self.base + self.hidden
        self.grad = self.h + self.hidden
        self.last_q = float("nan")

    def bind(self, cnp.ndarray w1, cnp.ndarray w2, cnp.ndarray dw1, cnp.ndarray dw2):
        """Work on these weight and momentum arrays (C-contiguous float64), checked so no call leaves them."""
        _check_array("w1", w1, self.rows, self.hidden)
        _check_array("dw1", dw1, self.rows, self.hidden)
        _check_array("w2", w2, self.hidden + 1, 0)
        _check_array("dw2", dw2, self.hidden + 1, 0)
        self.arrays = [w1, w2, dw1, dw2]
        self.w1 = _data(w1); self.w2 = _data(w2); self.dw1 = _data(dw1); self.dw2 = _data(dw2)

    cdef void share(self, const double* s) noexcept:
        """The state's and the bias's share of every hidden unit's input."""
        cdef int i, j
        cdef double* row
        for j in range(self.hidden):
            self.base[j] = self.w1[(self.rows - 1) * self.hidden + j]
        for i in range(self.state_dim):
            row = self.w1 + i * self.hidden
            for j in range(self.hidden):
                self.base[j] += s[i] * row[j]

    cdef double q(self, int a) noexcept:
        """Q(s, a) from the shared state input in ``base``; leaves the hidden activations in ``h``."""
        cdef int j
        cdef double z = self.w2[self.hidden]
        cdef double* row = self.w1 + (self.state_dim + a) * self.hidden
        for j in range(self.hidden):
            self.h[j] = 1.0 / (1.0 + exp(-(self.base[j] + row[j])))
            z += self.w2[j] * self.h[j]
        return 1.0 / (1.0 + exp(-z))

    def act(self, object state, object mask, object rng, bint explore, double epsilon):
        """Epsilon-greedy action over the valid ones; None when an input is not in the kernel's form."""
        cdef int a, count = 0
        cdef double best = -INFINITY
        if not load_unit_vector(state, self.s, self.state_dim) or not load_mask(mask, self.valid, self.n_actions):
            return None
        self.last_q = float("nan")
        if explore and rng.random() < epsilon:
            for a in range(self.n_actions):
                if self.valid[a]:
                    self.picks[count] = a
                    count += 1
            return self.picks[rng.integers(count)]
        self.share(self.s)
        for a in range(self.n_actions):
            if self.valid[a]:
                self.q_of[a] = self.q(a)
                if self.q_of[a] > best:
                    best = self.q_of[a]
        for a in range(self.n_actions):
            if self.valid[a] and self.q_of[a] == best:
                self.picks[count] = a
                count += 1
        self.last_q = best
        return self.picks[0] if count == 1 else self.picks[rng.integers(count)]

    def learn(self, object state, int action, double reward, object next_state, bint done, object next_mask):
        """One online backprop step toward the TD target; the target, or NaN when an input is not in form."""
        cdef int a, i, j
        cdef double future = -INFINITY, q, td, target, step
        cdef double* row
        if not isfinite(reward) or action < 0 or action >= self.n_actions or not load_unit_vector(state, self.s, self.state_dim):
            return float("nan")
        if done:
            future = reward if self.terminal_reward else 0.0
        else:
            if not load_unit_vector(next_state, self.s2, self.state_dim) or not load_mask(next_mask, self.valid, self.n_actions):
                return float("nan")
            self.share(self.s2)
            for a in range(self.n_actions):
                if self.valid[a]:
                    future = max(future, self.q(a))
        self.share(self.s)
        q = self.q(action)
        td = reward + self.discount * future - q
        target = q + self.learning_rate * td * (1.0 - q) if self.bounded else q + self.learning_rate * td
        target = _min(1.0, max(0.0, target))
        step = self.bp_rate * (target - q) * q * (1.0 - q)
        for j in range(self.hidden):
            self.grad[j] = (step * self.w2[j]) * self.h[j] * (1.0 - self.h[j])
            self.dw2[j] = self.momentum * self.dw2[j] + step * self.h[j]
        self.dw2[self.hidden] = self.momentum * self.dw2[self.hidden] + step
        for i in range(self.rows):
            row = self.dw1 + i * self.hidden
            if i < self.state_dim:
                for j in range(self.hidden):
                    row[j] = self.momentum * row[j] + self.s[i] * self.grad[j]
            elif i == self.state_dim + action or i == self.rows - 1:
                for j in range(self.hidden):
                    row[j] = self.momentum * row[j] + self.grad[j]
            else:
                for j in range(self.hidden):
                    row[j] = self.momentum * row[j]
        for j in range(self.rows * self.hidden):
            self.w1[j] += self.dw1[j]
        for j in range(self.hidden + 1):
            self.w2[j] += self.dw2[j]
        return target

    def q_value(self, object state, int action):
        """Q(state, action), or NaN when the state is not in the kernel's form."""
        if action < 0 or action >= self.n_actions or not load_unit_vector(state, self.s, self.state_dim):
            return float("nan")
        self.share(self.s)
        return self.q(action)


def overlaps(cnp.ndarray x, cnp.ndarray weights):
    """|x ^ w_j| for every row of ``weights`` (float64, C-contiguous), as the kernel sums them."""
    cdef Py_ssize_t j, rows = weights.shape[0], dim = weights.shape[1]
    cdef cnp.ndarray out = np.empty(rows)
    if x.shape[0] != dim or x.dtype != np.float64 or weights.dtype != np.float64 or not weights.flags.c_contiguous:
        raise ValueError("overlaps expects a float64 vector and a C-contiguous float64 matrix of as many columns")
    for j in range(rows):
        (<double*> cnp.PyArray_DATA(out))[j] = overlap(_data(x), _data(weights) + j * dim, dim)
    return out
