# cython: language_level=3
"""Array checks shared by the compiled kernels (inline: compiled into each kernel that uses them)."""

cimport numpy as cnp


cdef inline double* checked_data(object value, Py_ssize_t size, str name) except NULL:
    """The first entry of a float64 C-contiguous numpy array of `size` entries (checked)."""
    if not cnp.PyArray_Check(value):
        raise TypeError(f"{name}: expected a numpy array, got {type(value).__name__}")
    cdef cnp.ndarray array = <cnp.ndarray> value
    if (
        cnp.PyArray_TYPE(array) != cnp.NPY_DOUBLE
        or not cnp.PyArray_IS_C_CONTIGUOUS(array)
        or cnp.PyArray_SIZE(array) != size
    ):
        raise ValueError(
            f"{name}: expected a C-contiguous float64 array of {size} entries, "
            f"got dtype {value.dtype}, shape {value.shape}"
        )
    return <double*> cnp.PyArray_DATA(array)


cdef inline cnp.ndarray new_vector(Py_ssize_t size):
    """A new uninitialised float64 vector."""
    cdef cnp.npy_intp dims[1]
    dims[0] = size
    return cnp.PyArray_EMPTY(1, dims, cnp.NPY_DOUBLE, 0)
