# cython: language_level=3, boundscheck=False, wraparound=False
"""`LogBuffer.write` compiled: one sample's parts copied into its row, and the row's squares.

The numpy form is `np.concatenate(parts, out=row)` and `row.dot(row)`; here each part is one
memcpy (every part is checked: a float64 C-contiguous array, the sizes adding up to the row's)
and the sum of squares one loop. The sum is used only for being finite (`simulate._quiet`), so
its rounding may differ from BLAS's.
"""

cimport numpy as cnp
from libc.string cimport memcpy

from coop_pin._arrays cimport is_float64_c, refuse_array

cnp.import_array()


def write_row(cnp.ndarray row, list parts):
    """Copy the 1-D float64 `parts` into `row` end to end; the row's sum of squares."""
    cdef Py_ssize_t size = cnp.PyArray_SIZE(row), at = 0, n, j
    cdef double* out = <double*> cnp.PyArray_DATA(row)
    cdef double s = 0.0
    cdef cnp.ndarray array
    if not is_float64_c(row):
        refuse_array(row, "the row", "a C-contiguous float64 array")
    for part in parts:
        if not (is_float64_c(part) and cnp.PyArray_NDIM(<cnp.ndarray> part) == 1):
            refuse_array(part, "a log part", "a 1-D C-contiguous float64 array")
        array = <cnp.ndarray> part
        n = cnp.PyArray_SIZE(array)
        if at + n > size:
            raise ValueError(f"the parts have more than the row's {size} entries")
        memcpy(out + at, cnp.PyArray_DATA(array), n * sizeof(double))
        at += n
    if at != size:
        raise ValueError(f"the parts have {at} entries, the row {size}")
    for j in range(size):
        s += out[j] * out[j]
    return s
