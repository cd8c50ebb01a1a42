"""One thread per run, for processes that run several runs side by side (llp report, llp sweep).

Environment variables alone do not do it: numba reads NUMBA_NUM_THREADS when it
is imported, and a worker process (a forked pool worker, a dask worker) has
usually imported it already, so its prange loops would start one thread per
core in every worker and the workers would spin against each other (measured:
two dask workers each 3.6x slower than one alone; docs/benchmarks.md).
"""

from __future__ import annotations

import os

VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS")


def environment() -> None:
    """The variables, for the processes this one starts (safe before a fork: nothing is loaded)."""
    for var in VARIABLES:
        os.environ[var] = "1"


def single_threaded() -> None:
    """Hold BLAS, OpenMP, MKL and numba to one thread in this process, loaded or not.

    This starts numba's OpenMP layer, after which GNU OpenMP kills any child this
    process forks (a process pool's workers): call it in the process that runs, never
    in one that forks workers afterwards (:func:`environment` is for that one).
    """
    import sys

    loaded = "numba" in sys.modules
    environment()
    import numba
    from threadpoolctl import threadpool_limits

    if loaded:
        # numba sized its pool from NUMBA_NUM_THREADS when it was imported, and re-reads the
        # variable at every compilation: once the pool has started, a value that differs makes
        # that compilation raise (seen: every run of a dask worker with an empty numba cache).
        # The variable keeps the size numba read; the mask below holds this thread to one.
        os.environ["NUMBA_NUM_THREADS"] = str(numba.config.NUMBA_NUM_THREADS)
    threadpool_limits(limits=1)
    numba.set_num_threads(1)
