"""One BLAS thread per process for the command line and a sweep's workers.

coop-pin's matrices are one robot's (a few hundred rows): a second BLAS thread only waits for a
core. On a 2-core machine with every core busy (a sweep's workers), the base parameters' QR and
least squares of two Pandas took about twice as long on numpy's default two OpenBLAS threads as
on one (`python benchmarks/blas_threads.py --busy`).

`coop-pin` sets each of `BLAS_THREAD_VARIABLES` that the user did not set, before numpy is
imported; a sweep's worker processes inherit them. The library leaves a user's session alone: in
a notebook, set `OPENBLAS_NUM_THREADS=1` before importing numpy for the same effect.
"""

from __future__ import annotations

import os

# the variables the BLAS builds numpy and scipy ship with (OpenBLAS, MKL, OpenMP) read
BLAS_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "OMP_NUM_THREADS")


def one_thread_by_environment() -> None:
    """One BLAS thread per process, unless the user set a number (before numpy is imported)."""
    for name in BLAS_THREAD_VARIABLES:
        os.environ.setdefault(name, "1")
