# cython: language_level=3
"""Array checks of the compiled law (`control/_law_kernel.pyx`; inline: compiled into it).

The law checks its arrays with `is_float64_c` and the shape it needs, and on a mismatch
raises through `refuse_array` (whose message is built only then).
"""

cimport numpy as cnp


cdef inline bint is_float64_c(object value):
    """Whether `value` is a C-contiguous float64 numpy array."""
    return (
        cnp.PyArray_Check(value)
        and cnp.PyArray_TYPE(<cnp.ndarray> value) == cnp.NPY_DOUBLE
        and cnp.PyArray_IS_C_CONTIGUOUS(<cnp.ndarray> value)
    )


cdef inline int refuse_array(object value, str name, str expected) except -1:
    """Raise why `value` is not the array `name` needs: TypeError (not numpy) or ValueError."""
    if not cnp.PyArray_Check(value):
        raise TypeError(f"{name}: expected a numpy array, got {type(value).__name__}")
    raise ValueError(f"{name}: expected {expected}, got dtype {value.dtype}, shape {value.shape}")


cdef inline double* checked_data(object value, Py_ssize_t size, str name) except NULL:
    """The first entry of a float64 C-contiguous numpy array of `size` entries (checked)."""
    if not (is_float64_c(value) and cnp.PyArray_SIZE(<cnp.ndarray> value) == size):
        refuse_array(value, name, f"a C-contiguous float64 array of {size} entries")
    return <double*> cnp.PyArray_DATA(<cnp.ndarray> value)


cdef inline cnp.ndarray new_vector(Py_ssize_t size):
    """A new uninitialised float64 vector."""
    cdef cnp.npy_intp dims[1]
    dims[0] = size
    return cnp.PyArray_EMPTY(1, dims, cnp.NPY_DOUBLE, 0)
