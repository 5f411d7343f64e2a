# cython: language_level=3
"""What the compiled parts of falcon_core share: sums in a fixed order and the checks of inputs and arrays.

Every sum runs left to right (NumPy sums pairwise), so the kernels' results are the same from
one build to the next; inputs are read into C buffers only when they are already in form.
"""

cimport numpy as cnp


cdef inline double fmin2(double a, double b) noexcept nogil:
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
        res += fmin2(w[i], x[i])
    return res


cdef inline double* data(cnp.ndarray array):
    return <double*> cnp.PyArray_DATA(array)


cdef inline void check_array(str name, object array, int rows, int columns) except *:
    """Refuse an array a kernel would index out of bounds: not float64, not C-contiguous, or the wrong shape."""
    cdef cnp.ndarray a
    cdef int ndim = 2 if columns else 1
    if not isinstance(array, cnp.ndarray):
        raise ValueError(f"{name} is not a NumPy array")
    a = <cnp.ndarray> array
    if (cnp.PyArray_TYPE(a) != cnp.NPY_FLOAT64 or not cnp.PyArray_IS_C_CONTIGUOUS(a) or not cnp.PyArray_ISWRITEABLE(a)
            or a.ndim != ndim or a.shape[0] != rows or (columns and a.shape[1] != columns)):
        expected = f"({rows}, {columns})" if columns else f"({rows},)"
        got = (<object> array).shape
        raise ValueError(f"{name}: expected a writable C-contiguous float64 array of shape {expected}, "
                         f"got {a.dtype} {got}")


cdef inline bint load_unit_vector(object value, double* out, Py_ssize_t n):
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


cdef inline bint load_mask(object mask, double* out, Py_ssize_t n):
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
