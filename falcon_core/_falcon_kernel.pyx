# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True, initializedcheck=False
"""The compiled per-step path of TD-FALCON: one call per ``act`` and one per ``learn``.

``Kernel`` is a backend of ``TDFalcon`` as ``falcon_core.reference.Reference`` is. It holds its
look-ups (``_Lookups``: the activation caches, the searches, Q look-ups and max Q(s')), which read
the network through the pointers of its owner (``falcon_core._node_arrays.NodeArrays``); it writes it
only through the owner's C-level operations, and reproduces the reference's arithmetic operation
for operation, except that it sums left to right where NumPy sums pairwise: the two make the same
decisions and learn the same weights to rounding (the lockstep tests state the tolerance).
Random draws go through the agent's ``numpy`` Generator; inputs not already in the kernel's
form go to the agent's ``falcon_core.inputs.Inputs``, which converts them or raises.

``LoopBreaker`` is the compiled twin of ``falcon_core.loops.LoopBreaker`` (``loop_break``), which
the compiled backend takes: the same decisions and the same draws (tested in lockstep).
"""

import numpy as np

from falcon_core.agent import Decision
from falcon_core.equations import MATCH_TRACKING_STEP, lattice_point
from falcon_core.parameters import BOUNDS, TERMINALS

cimport numpy as cnp
from cpython.bytes cimport PyBytes_AS_STRING, PyBytes_GET_SIZE
from cpython.mem cimport PyMem_Free, PyMem_Realloc
from cpython.pycapsule cimport PyCapsule_GetPointer
from libc.math cimport INFINITY, NAN
from libc.stdint cimport int64_t, uint64_t
from libc.string cimport memcmp, memcpy, memmove, memset
from numpy.random cimport bitgen_t

from falcon_core._node_arrays cimport HELD, RELEASED, NodeArrays
from falcon_core._shared cimport data, fmin2, load_mask, load_unit_vector, overlap, row_sum

cnp.import_array()

cdef enum:
    SLOTS = 4  # cached inputs per channel: current and next state, the constant inputs

cdef double TRACKING_STEP = MATCH_TRACKING_STEP  # match tracking: vigilance rises to the failed match + this


# --------------------------------------------------------------------- the parameters, typed
cdef enum Bound:  # in the order of falcon_core.parameters.BOUNDS
    BOUND_UPPER = 0  # the paper's bounded rule
    BOUND_BOTH = 1
    BOUND_NONE = 2

cdef enum Terminal:  # in the order of falcon_core.parameters.TERMINALS
    TERMINAL_DIRECT = 0
    TERMINAL_BOOTSTRAP = 1
    TERMINAL_ABSORBING = 2


ctypedef struct Settings:
    double gamma[3]
    double rho[3]
    double learning_rate, discount, initial_q
    bint verify, use_containment, use_window, use_hold
    double verify_margin, containment, window_low, window_high, rule_hold
    bint lookup_vigilance, lookup_contain, learn_reward_choice
    Bound bound
    Terminal terminal
    int lattice  # continuous exploration on this many values per entry; 0: uniform


cdef Settings settings_of(object p) except *:
    """The kernel's settings, read once from a ``FalconParameters``."""
    cdef Settings s
    cdef int k
    for k in range(3):
        s.gamma[k] = p.gamma[k]
        s.rho[k] = p.rho[k]
    s.learning_rate, s.discount, s.initial_q = p.learning_rate, p.discount, p.initial_q
    s.verify = p.verify_margin is not None
    s.verify_margin = p.verify_margin if s.verify else 0.0
    s.use_containment = p.containment is not None
    s.containment = p.containment if s.use_containment else 0.0
    s.use_window = p.q_window is not None
    s.window_low, s.window_high = p.q_window if s.use_window else (0.0, 0.0)
    s.use_hold = p.rule_hold is not None
    s.rule_hold = p.rule_hold if s.use_hold else 0.0
    s.lookup_vigilance = p.lookup_vigilance
    s.lookup_contain = p.lookup_containment and s.use_containment
    s.learn_reward_choice = p.learn_reward_choice
    s.bound = <Bound> <int> BOUNDS.index(p.bound)
    s.terminal = <Terminal> <int> TERMINALS.index(p.terminal)
    s.lattice = 0 if p.explore_lattice is None else p.explore_lattice
    return s


cdef inline double _box_centre(const double* row, int i, int dim) noexcept nogil:
    """Entry i of the centre of a complement-coded action box of ``dim`` entries, clipped to [0, 1]."""
    cdef double centre = 0.5 * ((row[i] + 1.0) - row[dim + i])
    return 0.0 if centre < 0.0 else (1.0 if centre > 1.0 else centre)


cdef bint load_action(object action, double* out, int* index, int n_actions, int action_dim):
    """A discrete action (an integer below ``n_actions``, one-hot coded) or, when ``action_dim`` > 0, a continuous
    one (a vector in [0, 1], complement-coded); False when it is not in that form."""
    cdef int i
    cdef long a
    if action_dim == 0:
        if isinstance(action, (bool, np.bool_)) or not isinstance(action, (int, np.integer)):
            return False
        a = action
        if a < 0 or a >= n_actions:
            return False
        index[0] = a
        for i in range(n_actions):
            out[i] = 1.0 if i == a else 0.0
        return True
    if not load_unit_vector(action, out, action_dim):
        return False
    for i in range(action_dim):
        out[action_dim + i] = 1.0 - out[i]
    index[0] = -1
    return True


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
        self.keys = data(self.keys_array)
        self.resize(capacity)

    cdef void resize(self, Py_ssize_t capacity):
        self.capacity = capacity
        self.overlaps_array = np.zeros((SLOTS, capacity))
        self.overlaps = data(self.overlaps_array)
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
        self.choice = data(self.choice_array)
        self.ok = <char*> cnp.PyArray_DATA(self.ok_array)
        self.heap = <int*> cnp.PyArray_DATA(self.heap_array)


cdef enum Verify:
    NO_VERIFY = 0
    VERIFY_RESET = 1  # an unconfirmed candidate is reset (raises the state vigilance)


cdef class _Lookups:
    """What a decision and a target read of the network: activations, the search, Q look-ups, max Q(s').

    The kernel holds one; it writes the network through the owner and calls ``follow`` after each write.
    """

    # dimensions
    cdef readonly int state_dim, n_actions, action_dim
    cdef readonly bint continuous
    cdef int d1, d2, n_complement
    cdef cnp.ndarray complement_array
    cdef long* complement
    cdef Settings s
    cdef bint direct
    cdef public bint literal  # AE look-ups as one full pass per action (the benchmark's switch); same results
    # the network, read through its owner's pointers (taken again whenever its version moved without the kernel)
    cdef NodeArrays net
    cdef long seen  # the owner's version the pointers and caches are those of
    cdef readonly int n, capacity
    cdef double* w1
    cdef double* w2
    cdef double* w3
    cdef double* norm1
    cdef double* inv1
    cdef double* inv2
    cdef double* inv3
    cdef unsigned char* marks  # HELD, RELEASED or 0 (rule_hold)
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

    def __cinit__(self, int state_dim, object complement, int n_actions, int action_dim, object p, bint direct):
        """``p``: the agent's ``FalconParameters``, read once into typed settings."""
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
        self.q_of = data(self.action_buffers)
        self.looked_up = self.q_of + width
        self.node_of = <int*> (self.looked_up + width)
        self.picks = self.node_of + width
        self.s = settings_of(p)
        self.direct = direct
        self.literal = False
        self.inputs = np.zeros(2 * self.d1 + 4 * self.d2)
        self.x1 = data(self.inputs)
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
        self.seen = -1

    cdef void sync(self) except *:
        """Take the owner's pointers again when its version moved without the kernel (growth, a new network)."""
        if self.net.version != self.seen:
            self.rebind()

    cdef void rebind(self) except *:
        cdef NodeArrays net = self.net
        if net.dims != (self.d1, self.d2, 2):
            raise ValueError(f"the network's channels {net.dims} are not the kernel's {(self.d1, self.d2, 2)}")
        self.w1, self.w2, self.w3 = net.w[0], net.w[1], net.w[2]
        self.norm1 = net.norm[0]
        self.inv1, self.inv2, self.inv3 = net.inv[0], net.inv[1], net.inv[2]
        self.marks = net.mark_of
        self.n = net.n
        if net.capacity != self.capacity:
            self.capacity = net.capacity
            self.term_array = np.zeros(self.capacity)
            self.term1 = data(self.term_array)
            self.outer = _Search(self.capacity)
            self.inner = _Search(self.capacity)
            self.cache1.resize(self.capacity)
            self.cache2.resize(self.capacity)
        self.clear()
        self.seen = net.version

    def clear(self):
        """Forget every cached activation (after the weights changed outside the kernel)."""
        self.cache1.clear()
        self.cache2.clear()

    cdef void patch(self, int j) noexcept:
        """Node j's entries in the caches, after the owner changed its weights for the kernel."""
        self.cache1.patch(j, self.w1 + j * self.d1)
        if self.continuous:
            self.cache2.patch(j, self.w2 + j * self.d2)

    cdef void follow(self, int j) except *:
        """After the kernel wrote node j through the owner (learned, committed or assigned it): the caches follow."""
        if self.net.capacity != self.capacity:  # not reached: learn reserved the room
            self.rebind()
            return
        self.patch(j)
        if self.net.n != self.n:  # j was the uncommitted node: the next row is the new uncommitted one
            self.n = self.net.n
            self.patch(j + 1)
        self.seen = self.net.version

    # ----------------------------------------------------------------- inputs
    cdef bint load_state(self, object state, double* out):
        """Check a raw state (a float32 or float64 vector) and write it complement-coded to ``out``."""
        cdef int i
        if not load_unit_vector(state, out, self.state_dim):
            return False
        for i in range(self.n_complement):
            out[self.state_dim + i] = 1.0 - out[self.complement[i]]
        return True

    # ----------------------------------------------------------------- per-node quantities
    cdef inline double readout(self, int j) noexcept:
        return self.w3[2 * j]

    cdef inline bint outside(self, const double* over1, int j) noexcept:
        """Whether committed node j's state box holds the state (overlaps ``over1``) by less than the containment."""
        if j >= self.n:
            return False
        return (over1[j] / self.norm1[j] if self.norm1[j] > 0.0 else 1.0) < self.s.containment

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
            self.term1[j] = (over[j] * self.inv1[j]) * self.s.gamma[0]
        return slot

    # ----------------------------------------------------------------- the search
    cdef int search(self, _Search s, Py_ssize_t slot, int verify):
        """Match-tracking search: candidates by decreasing choice (ties: lowest index), choice -inf left out.

        ``s.ok[j]`` tells whether node j passes every channel but the state. Each reset raises
        the state vigilance to the reset node's state match plus the tracking step (at most 1).
        """
        cdef int j, top = -1, size = 0, i
        cdef bint first = True
        cdef double m, vigilance, highest = -INFINITY
        cdef double* choice = s.choice
        for j in range(self.n + 1):
            if choice[j] > -INFINITY and (top < 0 or choice[j] > choice[top]):
                top = j
        j = top
        while True:
            vigilance = fmin2(highest + TRACKING_STEP, 1.0)
            if vigilance < self.s.rho[0]:
                vigilance = self.s.rho[0]
            m = self.match_of(self.cache1, slot, j)
            if s.ok[j] and m >= vigilance:
                if not (verify == VERIFY_RESET and j < self.n and not self.confirmed(j, slot)):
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
            return self.q_coded(self.searched, self.proposed, -1) >= self.readout(j) - self.s.verify_margin
        for a in range(self.n_actions):
            value = row[a] * self.mask2[a]
            if value > top:
                top = value
                best = a
        if self.mask2[best] == 0.0:
            return False  # the proposed action is not valid: its look-up is -inf
        return self.lookup(slot, best) >= self.readout(j) - self.s.verify_margin

    cdef double lookup(self, Py_ssize_t slot, int a):
        """Q(s, a) of the state in cache slot ``slot``: (S, onehot(a), (1, 1)), reward left out of the choice."""
        cdef int j, node, top = 0
        cdef double c, w, best = -INFINITY
        cdef _Search s = self.inner
        cdef double* over1 = self.cache1.overlaps + slot * self.capacity
        if self.looked_up[a]:
            return self.q_of[a]
        for j in range(self.n + 1):
            w = self.w2[j * self.d2 + a]
            c = self.term1[j] + (w * self.inv2[j]) * self.s.gamma[1]
            if self.s.lookup_contain and self.outside(over1, j):  # only boxes that contain the state answer
                c = -INFINITY
            s.choice[j] = c
            s.ok[j] = w >= self.s.rho[1] or j == self.n
            if c > best:
                best = c
                top = j
        if not self.s.lookup_vigilance:
            node = top
        else:
            node = self.search(s, slot, NO_VERIFY)
        self.looked_up[a] = 1.0
        self.node_of[a] = node
        self.q_of[a] = self.s.initial_q if node == self.n else self.readout(node)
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
        for j in range(self.n + 1):
            o2 = overlap(action_input, self.w2 + j * self.d2, self.d2)
            o3 = overlap(self.greedy3, self.w3 + 2 * j, 2)
            c = (self.term1[j] + (o2 * self.inv2[j]) * self.s.gamma[1]) + (o3 * self.inv3[j]) * self.s.gamma[2]
            ok = True
            if self.s.use_containment and self.outside(over1, j):
                c = -INFINITY
                ok = False
            s.choice[j] = c
            s.ok[j] = ok
        if verify and self.s.verify:
            self.forget_lookups()
            self.searched = x
            return self.search(s, slot, VERIFY_RESET)
        return self.search(s, slot, NO_VERIFY)

    cdef double max_q(self, const double* y):
        """max_a' Q(s', a') for the state y and the valid actions in ``mask2``."""
        cdef int j
        if self.direct or self.continuous:
            j = self.direct_search(y, not self.continuous, False)
            return self.s.initial_q if j == self.n else self.readout(j)
        return self.best_lookup(y)

    cdef double best_lookup(self, const double* x):
        """AE: the best look-up Q(x, a) over the valid actions in ``mask2``, each kept in ``q_of`` and ``node_of``."""
        cdef int a
        cdef double best = -INFINITY
        self.state_terms(x)
        self.forget_lookups()
        for a in range(self.n_actions):
            if self.mask2[a] != 0.0:
                if self.literal:
                    self.state_terms(x)
                best = max(best, self.lookup(self.cache1.find(x, self.w1, self.n + 1), a))
        return best

    cdef double q_coded(self, const double* x, const double* xa, int a):
        """Q(s, a) for a coded state and action: the look-up of the action enumeration."""
        cdef Py_ssize_t slot = self.state_terms(x)
        cdef Py_ssize_t slot2
        cdef double* over1
        cdef int j, node, top = 0
        cdef double c
        cdef _Search s = self.inner
        if not self.continuous:
            self.forget_lookups()
            return self.lookup(slot, a)
        slot2 = self.cache2.find(xa, self.w2, self.n + 1)
        over1 = self.cache1.overlaps + slot * self.capacity
        for j in range(self.n + 1):
            c = self.term1[j] + (self.cache2.overlaps[slot2 * self.capacity + j] * self.inv2[j]) * self.s.gamma[1]
            if self.s.lookup_contain and self.outside(over1, j):  # only boxes that contain the state answer
                c = -INFINITY
            s.choice[j] = c
            s.ok[j] = self.match_of(self.cache2, slot2, j) >= self.s.rho[1] or j == self.n
            if c > s.choice[top]:
                top = j
        node = self.search(s, slot, NO_VERIFY) if self.s.lookup_vigilance else top
        return self.s.initial_q if node == self.n else self.readout(node)


cdef class Kernel:
    """The TD-FALCON step for one agent's network: DA and AE selection, TD learning, through the owner's writes.

    It holds the look-ups (``lookups``, a ``_Lookups``: the network's pointers, the caches and the searches), asks
    them what a decision or a target needs, writes the network only through its owner and has the look-ups follow.
    """

    cdef readonly _Lookups lookups  # typed: its cdef methods are C calls
    cdef NodeArrays net  # the owner of the network, written through its C-level operations
    cdef Settings s  # the look-ups' settings (the same values)
    cdef object rng, schedule, checker  # the agent's random stream, epsilon, input checks
    cdef object bit_generator  # the rng's, kept alive for ``bitgen``
    cdef bitgen_t* bitgen  # its C interface: next_double is exactly the draw of ``rng.random()``
    # the last decision
    cdef readonly int last_node  # -1: none (random or uncommitted)
    cdef readonly double last_q  # NaN: none
    cdef readonly bint last_explored

    def __cinit__(self, int state_dim, object complement, int n_actions, int action_dim, object p, bint direct):
        """``p``: the agent's ``FalconParameters``, read once into typed settings."""
        self.lookups = _Lookups(state_dim, complement, n_actions, action_dim, p, direct)
        self.s = self.lookups.s
        self.last_node = -1
        self.last_q = float("nan")
        self.last_explored = False

    def attach(self, object art, object rng, object schedule, object checker):
        """Serve an agent: its network (a ``FusionART`` whose ``nodes`` are the compiled ``NodeArrays``), random
        Generator, exploration schedule and input checks (a ``falcon_core.inputs.Inputs``)."""
        self.net = art.nodes
        self.lookups.net = self.net
        self.rng, self.schedule, self.checker = rng, schedule, checker
        self.bit_generator = rng.bit_generator
        self.bitgen = <bitgen_t*> PyCapsule_GetPointer(self.bit_generator.capsule, "BitGenerator")
        self.lookups.rebind()

    def clear(self):
        """Forget every cached activation (after the weights changed outside the kernel)."""
        self.lookups.clear()

    cdef inline bint explores(self, bint explore, double epsilon):
        """One draw of the epsilon-greedy coin (the same number ``rng.random()`` would give)."""
        if not explore:
            return False
        with self.bit_generator.lock:
            return self.bitgen.next_double(self.bitgen.state) < epsilon

    # ----------------------------------------------------------------- the public verbs
    @property
    def last_decision(self):
        """What the last ``act`` did: the winning node (None if random), its Q, whether it explored."""
        return Decision(None if self.last_node < 0 else self.last_node,
                        None if self.last_q != self.last_q else self.last_q, self.last_explored)

    def act(self, object state, object mask, bint explore):
        """Choose an action for ``state`` (random with probability epsilon if ``explore``) and count its node's win."""
        cdef double epsilon = self.schedule.value if explore else 0.0
        self.lookups.sync()
        action = self.decide(state, mask, self.rng, explore, epsilon)
        if action is None:  # not in the kernel's form: convert it, or raise naming what is wrong
            state = self.checker.state(state, "state")
            if not self.lookups.continuous:
                mask = self.checker.mask(mask, "mask")
            action = self.decide(state, mask, self.rng, explore, epsilon)
        if self.last_node >= 0:
            self.net.c_count_win(self.last_node)
        return action

    def learn(self, object state, object action, object reward, object next_state, bint done, object next_mask):
        """Learn one transition by the TD rule (or the terminal rule) and return the new Q."""
        cdef _Lookups look = self.lookups
        cdef double r, q_new
        look.sync()
        if look.n + 2 > look.capacity:  # a commit writes the next uncommitted row
            self.net.c_reserve(look.n + 2)
            look.rebind()
        if isinstance(reward, float) and 0.0 <= <double> reward <= 1.0:
            r = reward
        else:
            r = self.checker.reward(reward)
        q_new = self.update(state, action, r, next_state, done, next_mask)
        if q_new != q_new:  # an input not in the kernel's form: convert it, or raise naming what is wrong
            state = self.checker.state(state, "state")
            action = self.checker.action(action, "action")
            next_state = self.checker.state(next_state, "next_state")
            if not done and not look.continuous:
                next_mask = self.checker.mask(next_mask, "next_mask")
            q_new = self.update(state, action, r, next_state, done, next_mask)
        return q_new

    def q_value(self, object state, object action):
        """Q(state, action) read from the resonating node (``initial_q`` when none is known)."""
        self.lookups.sync()
        q = self.read_q(state, action)
        if q != q:
            q = self.read_q(self.checker.state(state, "state"), self.checker.action(action, "action"))
        return q

    # ----------------------------------------------------------------- choosing
    cdef object pick(self, object rng, int count, bint always):
        if count == 1 and not always:
            return self.lookups.picks[0]
        return self.lookups.picks[rng.integers(count)]

    cdef object random_valid(self, object rng):
        cdef _Lookups look = self.lookups
        cdef int a, count = 0
        for a in range(look.n_actions):
            if look.mask2[a] != 0.0:
                look.picks[count] = a
                count += 1
        return self.pick(rng, count, True)

    cdef object decide(self, object state, object mask, object rng, bint explore, double epsilon):
        """Choose an action (if ``explore``, a random one with probability ``epsilon``); None for an invalid input."""
        cdef _Lookups look = self.lookups
        cdef int j, a, count
        cdef double best
        if not look.load_state(state, look.x1):
            return None
        if look.continuous:
            return self.act_continuous(rng, explore, epsilon)
        if not load_mask(mask, look.mask2, look.n_actions):
            return None
        self.forget_decision()
        if self.explores(explore, epsilon):
            j = self.held_winner(True)
            if j < 0:
                self.last_explored = True
                return self.random_valid(rng)
            return self.read_out(j, rng)
        if not look.direct:
            best = look.best_lookup(look.x1)
            count = 0
            for a in range(look.n_actions):
                if look.mask2[a] != 0.0 and look.q_of[a] == best:
                    look.picks[count] = a
                    count += 1
            a = self.pick(rng, count, False)
            self.last_node = -1 if look.node_of[a] == look.n else look.node_of[a]
            self.last_q = look.q_of[a]
            return a
        j = look.direct_search(look.x1, True, True)
        if j == look.n:
            self.last_q = self.s.initial_q
            return self.random_valid(rng)
        return self.read_out(j, rng)

    cdef void forget_decision(self) noexcept:
        self.last_node = -1
        self.last_q = NAN
        self.last_explored = False

    cdef object read_out(self, int j, object rng):
        """Committed node j's action: its best valid one (ties at random)."""
        cdef _Lookups look = self.lookups
        cdef int a, count = 0
        cdef double best = -INFINITY, value
        cdef double* row = look.w2 + j * look.d2
        self.last_node = j
        self.last_q = look.readout(j)
        for a in range(look.n_actions):
            best = max(best, row[a] * look.mask2[a])
        if best <= 0.0:
            return self.random_valid(rng)
        for a in range(look.n_actions):
            value = row[a] * look.mask2[a]
            if value == best:
                look.picks[count] = a
                count += 1
        return self.pick(rng, count, False)

    cdef int held_winner(self, bint masked):
        """At an exploring step: the DA winner when it is a held rule with Q >= rule_hold, else -1."""
        cdef _Lookups look = self.lookups
        cdef int j
        cdef bint any_held = False
        if not self.s.use_hold:
            return -1
        for j in range(look.n):
            if look.marks[j] == HELD:
                any_held = True
                break
        if not any_held:
            return -1
        j = look.direct_search(look.x1, masked, True)
        if j < look.n and look.marks[j] == HELD and look.readout(j) >= self.s.rule_hold:
            return j
        return -1

    cdef object act_continuous(self, object rng, bint explore, double epsilon):
        cdef _Lookups look = self.lookups
        cdef int j, i
        cdef cnp.ndarray out
        cdef double* o
        cdef double* row
        self.forget_decision()
        if self.explores(explore, epsilon):
            j = self.held_winner(False)
            if j < 0:
                self.last_explored = True
                return self.random_action(rng)
        else:
            j = look.direct_search(look.x1, False, True)
        if j == look.n:
            self.last_q = self.s.initial_q
            return self.random_action(rng)
        self.last_node = j
        self.last_q = look.readout(j)
        out = np.empty(look.action_dim)
        o = data(out)
        row = look.w2 + j * look.d2
        for i in range(look.action_dim):
            o[i] = _box_centre(row, i, look.action_dim)
        return out

    cdef object random_action(self, object rng):
        return lattice_point(rng.random(self.lookups.action_dim), None if self.s.lattice == 0 else self.s.lattice)

    # ----------------------------------------------------------------- learning
    cdef double update(self, object state, object action, double reward, object next_state, bint done,
                       object next_mask) except? -1.0:
        """Learn one transition by the TD rule; the new Q, or NaN (nothing changed) when an input is invalid.

        There must be room for one more node (capacity >= committed nodes + 2): ``learn`` makes it.
        """
        cdef _Lookups look = self.lookups
        cdef int a = -1
        cdef double q, q_new, future, td
        cdef bint direct_end = done and self.s.terminal == TERMINAL_DIRECT
        if look.n + 2 > look.capacity:  # a commit writes the next uncommitted row
            raise ValueError(f"learn needs room for {look.n + 2} rows, the network has {look.capacity}: reserve first")
        if not look.load_state(state, look.x1) or not load_action(action, look.x2, &a, look.n_actions, look.action_dim):
            return float("nan")
        if done and not load_unit_vector(next_state, look.y1, look.state_dim):
            return float("nan")  # not read at a terminal step, but a wrong one is still the caller's mistake
        if direct_end:
            q_new = fmin2(1.0, max(0.0, reward))
            self.learn_target(look.x1, look.x2, a, q_new)
            return q_new
        q = look.q_coded(look.x1, look.x2, a)
        if done:
            future = reward if self.s.terminal == TERMINAL_BOOTSTRAP else 0.0
        else:
            if not look.load_state(next_state, look.y1):
                return float("nan")
            if not look.continuous and not load_mask(next_mask, look.mask2, look.n_actions):
                return float("nan")
            future = look.max_q(look.y1)
        td = reward + self.s.discount * future - q
        if self.s.bound == BOUND_UPPER or (self.s.bound == BOUND_BOTH and td >= 0.0):
            q_new = q + self.s.learning_rate * td * (1.0 - q)
        elif self.s.bound == BOUND_BOTH:
            q_new = q + self.s.learning_rate * td * q
        else:
            q_new = q + self.s.learning_rate * td
        q_new = fmin2(1.0, max(0.0, q_new))
        self.learn_target(look.x1, look.x2, a, q_new)
        return q_new

    cdef void learn_target(self, const double* x, const double* xa, int a, double q_new) except *:
        """Search for the node to learn (S, A, (Q, 1 - Q)) into and learn it (eq 4)."""
        cdef _Lookups look = self.lookups
        cdef Py_ssize_t slot = look.state_terms(x)
        cdef Py_ssize_t slot2 = 0
        cdef double* over1 = look.cache1.overlaps + slot * look.capacity
        cdef _Search s = look.outer
        cdef int j
        cdef double c, m2, o3, gap, w
        cdef bint ok, own, inside
        if look.continuous:
            slot2 = look.cache2.find(xa, look.w2, look.n + 1)
        for j in range(look.n + 1):
            if look.continuous:
                c = look.term1[j] + (look.cache2.overlaps[slot2 * look.capacity + j] * look.inv2[j]) * self.s.gamma[1]
                m2 = look.match_of(look.cache2, slot2, j)
            else:
                w = look.w2[j * look.d2 + a]
                c = look.term1[j] + (w * look.inv2[j]) * self.s.gamma[1]
                m2 = w
            o3 = fmin2(look.w3[2 * j], q_new) + fmin2(look.w3[2 * j + 1], 1.0 - q_new)
            if self.s.learn_reward_choice:
                c += (o3 * look.inv3[j]) * self.s.gamma[2]
            ok = m2 >= self.s.rho[1] and o3 >= self.s.rho[2]
            if self.s.use_window:
                gap = q_new - look.readout(j)
                ok = ok and gap >= self.s.window_low and gap <= self.s.window_high
            if self.s.use_hold and j < look.n and look.marks[j]:
                inside = look.norm1[j] <= 0.0 or over1[j] / look.norm1[j] >= 1.0
                if look.marks[j] == HELD:
                    own = inside and m2 >= self.s.rho[1]  # a held rule's action, a state in its box
                    if q_new < self.s.rule_hold:
                        if own:
                            self.net.c_mark(j, RELEASED)  # a held rule whose own action fails loses its hold for good
                        else:
                            ok = False  # the other held rules do not learn it
                    else:
                        ok = ok and own  # a held rule learns targets of its own action in its box only
                ok = ok and inside  # a given rule, held or released, learns only states its box contains
            s.choice[j] = c
            s.ok[j] = ok or j == look.n
        j = look.search(s, slot, NO_VERIFY)
        look.x3[0] = q_new
        look.x3[1] = 1.0 - q_new
        self.learn_into(j, x, xa)
        if self.s.use_hold and j < look.n and look.marks[j] == HELD:
            self.net.c_assign(2, j, look.x3)  # its Q is the target, up as well as down; its boxes stay
            look.follow(j)

    cdef void learn_into(self, int j, const double* x, const double* xa) except *:
        """The owner learns (x, xa, x3) into node j, committing the uncommitted node; the look-ups follow."""
        cdef const double* inputs[3]
        inputs[0] = x
        inputs[1] = xa
        inputs[2] = self.lookups.x3
        if j == self.lookups.n:
            self.net.c_commit(inputs)
        else:
            self.net.c_learn(j, inputs)
        self.lookups.follow(j)

    cdef double read_q(self, object state, object action) except? -1.0:
        """Q(state, action), or NaN when an input is invalid."""
        cdef _Lookups look = self.lookups
        cdef int a = -1
        if not look.load_state(state, look.y1) or not load_action(action, look.x2, &a, look.n_actions, look.action_dim):
            return float("nan")
        return look.q_coded(look.y1, look.x2, a)


def overlaps(cnp.ndarray x, cnp.ndarray weights):
    """|x ^ w_j| for every row of ``weights`` (float64, C-contiguous), as the kernel sums them."""
    cdef Py_ssize_t j, rows = weights.shape[0], dim = weights.shape[1]
    cdef cnp.ndarray out = np.empty(rows)
    if x.shape[0] != dim or x.dtype != np.float64 or weights.dtype != np.float64 or not weights.flags.c_contiguous:
        raise ValueError("overlaps expects a float64 vector and a C-contiguous float64 matrix of as many columns")
    for j in range(rows):
        (<double*> cnp.PyArray_DATA(out))[j] = overlap(data(x), data(weights) + j * dim, dim)
    return out


# --------------------------------------------------------------------- the loop memory (loop_break)
cdef inline uint64_t _hash(const unsigned char* key, Py_ssize_t size) noexcept nogil:
    """A hash of ``size`` bytes, eight at a time (a multiply and a shift a word)."""
    cdef uint64_t h = <uint64_t> size, word = 0
    cdef Py_ssize_t i = 0
    while i + 8 <= size:
        memcpy(&word, key + i, 8)
        h = (h ^ word) * <uint64_t> 0x9E3779B97F4A7C15ULL
        h ^= h >> 32
        i += 8
    while i < size:
        h = (h ^ key[i]) * <uint64_t> 0x100000001B3ULL
        i += 1
    return h ^ (h >> 29)


cdef void* _grown(void* block, size_t size) except NULL:
    cdef void* grown = PyMem_Realloc(block, size)
    if grown == NULL:
        raise MemoryError()
    return grown


cdef class _Numbered:
    """Byte strings, each numbered by its first appearance since the last ``clear``: an open-addressing table whose
    slots are taken when their stamp is the table's, so that ``clear`` is one increment."""

    cdef Py_ssize_t count, slots, entries, used, room  # keys; slots (a power of two); entries and bytes allocated
    cdef unsigned int stamp
    cdef unsigned int* stamps  # a slot's stamp
    cdef Py_ssize_t* slot_entry  # the key a slot holds
    cdef Py_ssize_t* start  # where key e's bytes start in the arena (they end where key e + 1's start)
    cdef uint64_t* hashes  # key e's hash
    cdef unsigned char* arena

    def __cinit__(self):
        self.entries, self.room = 32, 1024
        self.start = <Py_ssize_t*> _grown(NULL, (self.entries + 1) * sizeof(Py_ssize_t))
        self.hashes = <uint64_t*> _grown(NULL, self.entries * sizeof(uint64_t))
        self.arena = <unsigned char*> _grown(NULL, self.room)
        self.start[0] = 0
        self.stamp = 1
        self.rehash(64)

    def __dealloc__(self):
        PyMem_Free(self.start)
        PyMem_Free(self.hashes)
        PyMem_Free(self.arena)
        PyMem_Free(self.stamps)
        PyMem_Free(self.slot_entry)

    cdef void clear(self) noexcept:
        self.count = 0
        self.used = 0
        self.stamp += 1
        if self.stamp == 0:  # the stamps wrapped around: every slot is free again
            memset(self.stamps, 0, self.slots * sizeof(unsigned int))
            self.stamp = 1

    cdef Py_ssize_t find(self, const unsigned char* key, Py_ssize_t size, bint add) except -2:
        """The number of ``key`` (``size`` bytes); a key not seen since ``clear``: -1, or the next number if ``add``."""
        cdef uint64_t h = _hash(key, size)
        cdef Py_ssize_t slot = <Py_ssize_t> (h & <uint64_t> (self.slots - 1)), e
        while self.stamps[slot] == self.stamp:
            e = self.slot_entry[slot]
            if (self.hashes[e] == h and self.start[e + 1] - self.start[e] == size
                    and memcmp(self.arena + self.start[e], key, size) == 0):
                return e
            slot = (slot + 1) & (self.slots - 1)
        if not add:
            return -1
        e = self.count
        if e == self.entries:
            self.entries *= 2
            self.start = <Py_ssize_t*> _grown(self.start, (self.entries + 1) * sizeof(Py_ssize_t))
            self.hashes = <uint64_t*> _grown(self.hashes, self.entries * sizeof(uint64_t))
        while self.used + size > self.room:
            self.room *= 2
            self.arena = <unsigned char*> _grown(self.arena, self.room)
        memcpy(self.arena + self.used, key, size)
        self.used += size
        self.start[e + 1] = self.used
        self.hashes[e] = h
        self.count = e + 1
        if 2 * self.count > self.slots:
            self.rehash(2 * self.slots)
        else:
            self.place(e)
        return e

    cdef void place(self, Py_ssize_t e) noexcept:
        cdef Py_ssize_t slot = <Py_ssize_t> (self.hashes[e] & <uint64_t> (self.slots - 1))
        while self.stamps[slot] == self.stamp:
            slot = (slot + 1) & (self.slots - 1)
        self.stamps[slot] = self.stamp
        self.slot_entry[slot] = e

    cdef void rehash(self, Py_ssize_t slots) except *:
        cdef Py_ssize_t e
        self.stamps = <unsigned int*> _grown(self.stamps, slots * sizeof(unsigned int))
        self.slot_entry = <Py_ssize_t*> _grown(self.slot_entry, slots * sizeof(Py_ssize_t))
        memset(self.stamps, 0, slots * sizeof(unsigned int))
        self.slots = slots
        for e in range(self.count):
            self.place(e)


cdef class LoopBreaker:
    """The compiled twin of ``falcon_core.loops.LoopBreaker`` (the reference, which the NumPy backend uses): the
    episode memory of which runs of ``length`` (state, action) pairs an agent has taken, with the same decisions
    and the same draws of the agent's Generator. A state is its bytes (as the reference's ``tobytes()`` key),
    numbered in the episode; a run is its pairs of (state number, action)."""

    cdef readonly int length
    cdef public Py_ssize_t breaks  # decisions replaced since the memory was made (a diagnostic)
    cdef _Numbered states, runs
    cdef readonly int held  # the pairs before this one (at most length - 1): the first entries of ``run``
    cdef int64_t* run  # the run a decision would close: ``held`` pairs, then this one's

    def __cinit__(self, int length):
        if length < 1:
            raise ValueError(f"a run of {length} pairs: it must be at least 1")
        self.length = length
        self.breaks = 0
        self.states, self.runs = _Numbered(), _Numbered()
        self.run = <int64_t*> _grown(NULL, 2 * length * sizeof(int64_t))
        self.held = 0

    def __dealloc__(self):
        PyMem_Free(self.run)

    def begin(self):
        """Forget the episode (a new one starts)."""
        self.held = 0
        self.states.clear()
        self.runs.clear()

    def decide(self, object state, object action, object mask, object rng):
        """The action to take for ``state``: ``action``, or a random other valid one (``mask``: the valid actions,
        None for all) when taking it would repeat a run of pairs already taken in this episode."""
        cdef object key = None
        cdef const unsigned char* bytes_of
        cdef Py_ssize_t size
        cdef int64_t* pair = self.run + 2 * self.held
        cdef bint full = self.held + 1 == self.length
        if isinstance(state, cnp.ndarray) and cnp.PyArray_IS_C_CONTIGUOUS(<cnp.ndarray> state):
            bytes_of = <const unsigned char*> cnp.PyArray_DATA(<cnp.ndarray> state)
            size = cnp.PyArray_NBYTES(<cnp.ndarray> state)
        else:
            key = (state if isinstance(state, np.ndarray) else np.asarray(state, dtype=np.float64)).tobytes()
            bytes_of = <const unsigned char*> PyBytes_AS_STRING(key)
            size = PyBytes_GET_SIZE(key)
        pair[0] = self.states.find(bytes_of, size, True)
        pair[1] = action
        if full and self.runs.find(<const unsigned char*> self.run, 2 * self.length * sizeof(int64_t), False) >= 0:
            action = self.other(pair[1], action, mask, rng)
            pair[1] = action
        if full:
            self.runs.find(<const unsigned char*> self.run, 2 * self.length * sizeof(int64_t), True)
            memmove(self.run, self.run + 2, 2 * (self.length - 1) * sizeof(int64_t))  # the oldest pair leaves
        else:
            self.held += 1
        return action

    cdef object other(self, int64_t a, object action, object mask, object rng):
        """A random valid action other than ``action`` (``action`` itself when there is none), drawn as the
        reference draws it: one ``rng.integers`` over the other valid actions."""
        cdef cnp.ndarray valid
        cdef const char* m
        cdef Py_ssize_t n, i, count = 0, k
        if mask is None:
            return action
        if (isinstance(mask, cnp.ndarray) and cnp.PyArray_NDIM(<cnp.ndarray> mask) == 1
                and cnp.PyArray_IS_C_CONTIGUOUS(<cnp.ndarray> mask)
                and cnp.PyArray_TYPE(<cnp.ndarray> mask) in (cnp.NPY_BOOL, cnp.NPY_INT8, cnp.NPY_UINT8)):
            valid = <cnp.ndarray> mask
        else:  # as the reference reads it
            valid = np.ones(len(mask), dtype=bool)
            valid &= np.asarray(mask, dtype=bool)
        n = valid.shape[0]
        if a < -n or a >= n:
            raise IndexError(f"index {a} is out of bounds for axis 0 with size {n}")
        if a < 0:
            a += n
        m = <const char*> cnp.PyArray_DATA(valid)
        for i in range(n):
            if i != a and m[i] != 0:
                count += 1
        if count == 0:
            return action
        self.breaks += 1
        k = rng.integers(count)
        for i in range(n):
            if i != a and m[i] != 0:
                if k == 0:
                    return i
                k -= 1
