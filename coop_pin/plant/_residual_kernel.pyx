# cython: language_level=3, boundscheck=False, wraparound=False
"""The grasps' constraint-error norms of `ClosedChainDynamics.constraint_errors`, compiled.

The same Pinocchio reads (each constraint's placement and velocity error), their Euclidean
norms taken in C instead of by a numpy dot product each.
"""

cimport numpy as cnp
from libc.math cimport sqrt

import numpy as np

cnp.import_array()


cdef double _norm(object value) except -1.0:
    if not isinstance(value, np.ndarray):
        raise TypeError(f"a constraint error is a {type(value).__name__}, not a numpy array")
    cdef cnp.ndarray array = <cnp.ndarray> value
    if cnp.PyArray_TYPE(array) != cnp.NPY_DOUBLE or not cnp.PyArray_IS_C_CONTIGUOUS(array):
        array = np.ascontiguousarray(value, dtype=np.float64)
    cdef const double* x = <const double*> cnp.PyArray_DATA(array)
    cdef Py_ssize_t j, size = cnp.PyArray_SIZE(array)
    cdef double s = 0.0
    for j in range(size):
        s += x[j] * x[j]
    return sqrt(s)


def error_norms(list errors):
    """(position norms, velocity norms), one per (data, position_of, velocity_of) of `errors`."""
    cdef Py_ssize_t k, m = len(errors)
    cdef cnp.npy_intp dims[1]
    dims[0] = m
    cdef cnp.ndarray positions = cnp.PyArray_EMPTY(1, dims, cnp.NPY_DOUBLE, 0)
    cdef cnp.ndarray velocities = cnp.PyArray_EMPTY(1, dims, cnp.NPY_DOUBLE, 0)
    cdef double* p = <double*> cnp.PyArray_DATA(positions)
    cdef double* v = <double*> cnp.PyArray_DATA(velocities)
    for k in range(m):
        data, position_of, velocity_of = errors[k]
        p[k] = _norm(position_of(data))
        v[k] = _norm(velocity_of(data))
    return positions, velocities
