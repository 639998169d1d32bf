"""One BLAS thread for coop-pin's own computations (its matrices are one robot's).

A second BLAS thread only waits for a core: on a 2-core machine, with numpy's OpenBLAS on its
default two threads, the base parameters' QR and least squares of a Panda (a 540 x 90 stack)
take several times as long as on one (`python benchmarks/blas_threads.py`, README Benchmarks).

- `coop-pin` sets the variables before numpy is imported (`one_thread_by_environment`); a
  sweep's worker processes inherit them.
- In a library session (a notebook, a script that imported numpy first), `one_blas_thread`
  limits the BLAS already loaded, through threadpoolctl, for the duration of a build, a plan or
  a run, and restores the user's setting after.

Either leaves a number the user set in one of `BLAS_THREAD_VARIABLES` as it is.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager

# the variables the BLAS builds numpy and scipy ship with (OpenBLAS, MKL, OpenMP) read
BLAS_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "OMP_NUM_THREADS")


def user_set() -> bool:
    """Whether one of `BLAS_THREAD_VARIABLES` is set (by the user, or by `coop-pin`)."""
    return any(name in os.environ for name in BLAS_THREAD_VARIABLES)


def one_thread_by_environment() -> None:
    """One BLAS thread per process, unless the user set a number (before numpy is imported)."""
    for name in BLAS_THREAD_VARIABLES:
        os.environ.setdefault(name, "1")


@contextmanager
def one_blas_thread() -> Iterator[None]:
    """The loaded BLAS on one thread inside the block (unless `user_set`); also a decorator."""
    if user_set():
        yield
        return
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1, user_api="blas"):
        yield
