"""A process pool that a stop ends: ``llp report``'s runs side by side.

``concurrent.futures.ProcessPoolExecutor`` on its own outlives a Ctrl-C or SIGTERM of the
command: leaving its ``with`` block waits for the runs in progress to end, and its workers
(which never got the signal) compute on for minutes. Here a stop of the command is passed on
to the workers: each one's run stops as the command's own would (its temporary folder
removed, its checkpoint kept for a later resume) and the worker exits; one that does not
within :data:`GRACE_S` is killed.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor
from contextlib import contextmanager
from typing import Any, TypeVar

from llpmodel.coupling.run.threads import single_threaded

T = TypeVar("T")
R = TypeVar("R")

#: how long a stopped worker has to remove its run's temporary folder and exit (s) before it is
#: killed; a run's cleanup is a folder removal, well under a second on an idle machine
GRACE_S = 20.0

#: set in a worker while it runs a task: a signal then stops the task, else it ends the worker
_busy = False


def _stop_worker(signum: int, _frame: object) -> None:
    if _busy:
        raise KeyboardInterrupt(signal.Signals(signum).name)
    os._exit(130)               # idle, waiting for work: nothing to clean up, and no traceback


def _start_worker() -> None:
    """Each worker: one thread per library, and a stop that ends its task, then itself."""
    single_threaded()
    signal.signal(signal.SIGTERM, _stop_worker)
    signal.signal(signal.SIGINT, _stop_worker)


def interruption(error: BaseException) -> KeyboardInterrupt | None:
    """The Ctrl-C or SIGTERM behind ``error``, if any. A signal handler that runs while a compiled
    (numba) function calls back into Python has its KeyboardInterrupt wrapped in a SystemError."""
    seen: BaseException | None = error
    while seen is not None and not isinstance(seen, KeyboardInterrupt):
        seen = seen.__cause__ or seen.__context__
    return seen


def _task(fn: Callable[[T], R], arg: T) -> R:
    global _busy
    _busy = True
    try:
        return fn(arg)
    except (KeyboardInterrupt, SystemError) as error:
        if interruption(error) is None:
            raise
        # the task's own cleanup (its finally blocks) has run on the way here; the command that
        # owns this pool is stopping, so this worker ends rather than take the next task
        os._exit(130)
    finally:
        _busy = False


class StoppablePool:
    """The pool's ``map``, its tasks wrapped so that a worker stops with the command."""

    def __init__(self, pool: ProcessPoolExecutor) -> None:
        self._pool = pool

    def map(self, fn: Callable[[T], R], args: list[T]) -> Iterator[R]:
        """The results in the order of ``args``. Unlike the executor's own map, a stop does not cancel
        the tasks not yet started: Python 3.11's pool, broken by its stopped workers, then fails them
        and raises InvalidStateError on each one already cancelled, a traceback on stderr."""
        futures = [self._pool.submit(_task, fn, arg) for arg in args]
        return (future.result() for future in futures)


def _stop_children(others: set[multiprocessing.process.BaseProcess]) -> None:
    """SIGTERM each child of this process but ``others`` (those it had before the pool: a caller of the
    API may have its own), wait :data:`GRACE_S` for all, then kill the rest."""
    children = [child for child in multiprocessing.active_children() if child not in others]
    for child in children:
        child.terminate()
    for child in children:
        child.join(GRACE_S)
    for child in children:
        if child.is_alive():
            child.kill()
            child.join()


@contextmanager
def process_pool(workers: int) -> Iterator[Any]:
    """``workers`` single-threaded processes; on any exception (a stop among them) their tasks end
    with the command, within seconds, before the exception goes on."""
    others = set(multiprocessing.active_children())
    pool = ProcessPoolExecutor(max_workers=workers, initializer=_start_worker)
    try:
        yield StoppablePool(pool)
    except BaseException:
        _stop_children(others)
        pool.shutdown(wait=True)       # the workers gone, the pool is broken: its futures fail at once
        raise
    pool.shutdown(wait=True)
