# cython: language_level=3, boundscheck=False, wraparound=False
"""One row of the run log gathered from its parts, compiled (`coop_pin.log.LogBuffer.write`).

`np.concatenate(parts, out=row)` with each part checked (float64, contiguous) and copied, and
the row's sum of squares taken on the way (finite exactly when every entry is).
"""

cimport numpy as cnp

import numpy as np

cnp.import_array()


def gather(list parts, cnp.ndarray row):
    """Copy the 1-D `parts`, in order, into the C-contiguous float64 `row`; its sum of squares."""
    cdef Py_ssize_t offset = 0, size, j, total = cnp.PyArray_SIZE(row)
    cdef cnp.ndarray array
    cdef double* out
    cdef const double* x
    cdef double squares = 0.0
    if cnp.PyArray_TYPE(row) != cnp.NPY_DOUBLE or not cnp.PyArray_IS_C_CONTIGUOUS(row):
        raise ValueError("row: expected a C-contiguous float64 array")
    out = <double*> cnp.PyArray_DATA(row)
    for part in parts:
        if not isinstance(part, np.ndarray):
            raise TypeError(f"a log part is a {type(part).__name__}, not a numpy array")
        array = <cnp.ndarray> part
        if cnp.PyArray_TYPE(array) != cnp.NPY_DOUBLE or not cnp.PyArray_IS_C_CONTIGUOUS(array):
            array = np.ascontiguousarray(part, dtype=np.float64)
        size = cnp.PyArray_SIZE(array)
        if offset + size > total:
            raise ValueError(f"the parts have more than the row's {total} entries")
        x = <const double*> cnp.PyArray_DATA(array)
        for j in range(size):
            out[offset + j] = x[j]
            squares += x[j] * x[j]
        offset += size
    if offset != total:
        raise ValueError(f"the parts have {offset} entries, the row {total}")
    return squares
