# cython: language_level=3
"""Small dense linear algebra of the compiled law (`control/_law_kernel.pyx`; inline).

Row-major n x n matrices of a robot's size (a few rows): a call into LAPACK costs more than the
arithmetic, and without it the law imports no scipy (start-up).
"""

from libc.math cimport sqrt


cdef inline int cholesky(double* A, Py_ssize_t n) noexcept nogil:
    """A = L L' in place (Cholesky-Crout, column by column; A symmetric, row-major).

    L is left in the lower triangle (A[i * n + j], i >= j), the upper triangle untouched, as
    LAPACK's dpotrf does. Returns 0, or the order of the leading minor that is not positive
    definite (dpotrf's info; a NaN pivot counts as one, an infinite one does not).
    """
    cdef Py_ssize_t i, j, k
    cdef double d, s
    for j in range(n):
        d = A[j * n + j]
        for k in range(j):
            d -= A[j * n + k] * A[j * n + k]
        if not d > 0.0:  # also false for NaN
            return <int> j + 1
        d = sqrt(d)
        A[j * n + j] = d
        for i in range(j + 1, n):
            s = A[i * n + j]
            for k in range(j):
                s -= A[i * n + k] * A[j * n + k]
            A[i * n + j] = s / d
    return 0


cdef inline void cholesky_solve(const double* L, Py_ssize_t n, double* x) noexcept nogil:
    """x <- (L L')^-1 x on the factor of `cholesky` (forward, then back substitution)."""
    cdef Py_ssize_t i, k
    cdef double s
    for i in range(n):
        s = x[i]
        for k in range(i):
            s -= L[i * n + k] * x[k]
        x[i] = s / L[i * n + i]
    for i in range(n - 1, -1, -1):
        s = x[i]
        for k in range(i + 1, n):
            s -= L[k * n + i] * x[k]
        x[i] = s / L[i * n + i]
