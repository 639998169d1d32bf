"""One BLAS thread for coop-pin's own computations (its matrices are one robot's).

A second BLAS thread only waits for a core: on a 2-core machine with every core busy (a
sweep's workers), the base parameters' QR and least squares of two Pandas (540 x 90 stacks)
took about twice as long on numpy's default two OpenBLAS threads as on one
(`python benchmarks/blas_threads.py --busy`, README Benchmarks).

- `coop-pin` sets each of `BLAS_THREAD_VARIABLES` that the user did not set, before numpy is
  imported (`one_thread_by_environment`); a sweep's worker processes inherit them.
- In a library session (a notebook, a script that imported numpy first), `one_blas_thread`
  limits the BLAS already loaded, through threadpoolctl, for the duration of a build, a plan or
  a run, and restores the user's setting after. When any of the variables is set, it takes that
  as the user's choice and does nothing.

The limit is the process's (a BLAS has one thread count), so it is set in the main thread only,
where a library session runs: in other threads (a thread pool's workers) the block does
nothing. Threads that overlapped could not each restore the count, and OpenBLAS did not always
take a count set back from another thread (measured here with two threads on a busy machine:
the process stayed on one thread).
"""

from __future__ import annotations

import os
import threading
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
    """The loaded BLAS on one thread inside the block, in the main thread and unless `user_set`.

    Also a decorator; blocks nest (each restores what it found).
    """
    if user_set() or threading.current_thread() is not threading.main_thread():
        yield
        return
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1, user_api="blas"):
        yield
