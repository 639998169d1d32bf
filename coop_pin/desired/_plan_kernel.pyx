# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True
"""The plan's small dense solves compiled: [J; S] x = b, and the Cholesky tests and solves.

Each knot of a plan (`coop_pin.desired.signals`) makes about ten solves with matrices of 2 to 14
rows, where numpy's `linalg` spends more on its checks and dispatch around LAPACK than LAPACK
on the arithmetic (`python benchmarks/kernels.py` times the plan without this kernel). These
are the same factorizations, unblocked:

- `solve`: LU with partial pivoting (LAPACK's dgesv); a zero or NaN pivot is a singular
  matrix (`numpy.linalg.LinAlgError`);
- `spd_solve`: Cholesky (dpotrf, then the two triangular solves), None when the matrix is not
  positive definite (a NaN or infinite pivot included, as the numpy form refuses them);
- `positive_definite`: whether that Cholesky succeeds.

Their rounding differs from LAPACK's blocked kernels in the last bits; the plan's tests hold the
signals to their contracts, and `tests/test_plan_kernel.py` holds each to numpy.
"""

cimport numpy as cnp
from libc.math cimport INFINITY, fabs
from libc.stdlib cimport free, malloc

from coop_pin._arrays cimport is_float64_c, new_vector, refuse_array
from coop_pin._dense cimport cholesky, cholesky_solve

cnp.import_array()


cdef const double* _matrix(object value, Py_ssize_t n, str name) except NULL:
    """The entries of a C-contiguous float64 n x n numpy array (checked)."""
    if not (
        is_float64_c(value)
        and cnp.PyArray_NDIM(<cnp.ndarray> value) == 2
        and cnp.PyArray_DIM(<cnp.ndarray> value, 0) == n
        and cnp.PyArray_DIM(<cnp.ndarray> value, 1) == n
    ):
        refuse_array(value, name, f"a C-contiguous float64 {n} x {n} array")
    return <const double*> cnp.PyArray_DATA(<cnp.ndarray> value)


cdef const double* _vector(object value, str name, Py_ssize_t* size) except NULL:
    """The entries of a 1-D C-contiguous float64 numpy array, and its size (checked)."""
    if not (is_float64_c(value) and cnp.PyArray_NDIM(<cnp.ndarray> value) == 1):
        refuse_array(value, name, "a 1-D C-contiguous float64 array")
    size[0] = cnp.PyArray_DIM(<cnp.ndarray> value, 0)
    return <const double*> cnp.PyArray_DATA(<cnp.ndarray> value)


cdef double* _work(Py_ssize_t n) except NULL:
    cdef double* work = <double*> malloc(n * n * sizeof(double))
    if work == NULL:
        raise MemoryError()
    return work


def solve(A, b):
    """x with A x = b (A square, n x n; b n entries), a new array.

    Raises:
        numpy.linalg.LinAlgError: A zero or NaN pivot: A is singular.
    """
    cdef Py_ssize_t n, i, j, k, pivot
    cdef const double* bp = _vector(b, "b", &n)
    cdef const double* Ap = _matrix(A, n, "A")
    cdef cnp.ndarray out = new_vector(n)
    cdef double* x = <double*> cnp.PyArray_DATA(out)
    cdef double* LU = _work(n)
    cdef double largest, factor, s
    for i in range(n * n):
        LU[i] = Ap[i]
    for i in range(n):
        x[i] = bp[i]
    try:
        for k in range(n):  # elimination, the rows swapped to the largest pivot (dgetf2)
            pivot, largest = k, fabs(LU[k * n + k])
            for i in range(k + 1, n):
                if fabs(LU[i * n + k]) > largest:
                    pivot, largest = i, fabs(LU[i * n + k])
            if not largest > 0.0:  # zero, or NaN (which LAPACK's pivot search can pass on)
                import numpy as np

                raise np.linalg.LinAlgError("Singular matrix")
            if pivot != k:
                for j in range(n):
                    LU[k * n + j], LU[pivot * n + j] = LU[pivot * n + j], LU[k * n + j]
                x[k], x[pivot] = x[pivot], x[k]
            for i in range(k + 1, n):
                factor = LU[i * n + k] / LU[k * n + k]
                LU[i * n + k] = factor
                for j in range(k + 1, n):
                    LU[i * n + j] -= factor * LU[k * n + j]
                x[i] -= factor * x[k]
        for i in range(n - 1, -1, -1):  # back substitution on U
            s = x[i]
            for j in range(i + 1, n):
                s -= LU[i * n + j] * x[j]
            x[i] = s / LU[i * n + i]
    finally:
        free(LU)
    return out


cdef bint _factored(double* L, Py_ssize_t n) noexcept nogil:
    """`cholesky` of L in place, its pivots finite: False when not positive definite.

    An infinite pivot is refused too, as the numpy form refuses a factor that is not finite.
    """
    cdef Py_ssize_t j
    if cholesky(L, n):
        return False
    for j in range(n):
        if not L[j * n + j] < INFINITY:
            return False
    return True


def positive_definite(A):
    """Whether the symmetric A (n x n, its lower triangle read) is positive definite."""
    if not (cnp.PyArray_Check(A) and cnp.PyArray_NDIM(<cnp.ndarray> A) == 2):
        refuse_array(A, "A", "a square C-contiguous float64 array")
    cdef Py_ssize_t n = cnp.PyArray_DIM(<cnp.ndarray> A, 0), i
    cdef const double* Ap = _matrix(A, n, "A")
    cdef double* L = _work(n)
    cdef bint ok
    for i in range(n * n):
        L[i] = Ap[i]
    ok = _factored(L, n)
    free(L)
    return ok


def spd_solve(A, b):
    """x with A x = b for a symmetric positive definite A (its lower triangle read), or None.

    None when A is not positive definite (the Cholesky factorization fails).
    """
    cdef Py_ssize_t n, i
    cdef const double* bp = _vector(b, "b", &n)
    cdef const double* Ap = _matrix(A, n, "A")
    cdef double* L = _work(n)
    cdef cnp.ndarray out
    cdef double* x
    try:
        for i in range(n * n):
            L[i] = Ap[i]
        if not _factored(L, n):
            return None
        out = new_vector(n)
        x = <double*> cnp.PyArray_DATA(out)
        for i in range(n):
            x[i] = bp[i]
        cholesky_solve(L, n, x)
        return out
    finally:
        free(L)
