"""How the ``llp`` command takes a stop: SIGTERM (a scheduler's, a worker's, ``kill``) as Ctrl-C, and
Ctrl-C as Python's own even where a shell started the command with it ignored; and the mark of llp's
own dask worker processes, which ignore Ctrl-C (the command stops them itself).

It imports nothing of the package and nothing heavy: the command's entry point
(:mod:`llpmodel.coupling.launch`) takes stops with it before the rest loads, and the package's
``__init__`` reads the mark before a worker loads its libraries.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager

#: set in the environment of the worker processes of
#: :func:`llpmodel.coupling.studies.sweep.local_cluster` as they are spawned
WORKER_MARK = "LLP_DASK_WORKER"


def _interrupt(signum: int, _frame: object) -> None:
    raise KeyboardInterrupt(signal.Signals(signum).name)


@contextmanager
def taken_as_interrupts() -> Iterator[None]:
    """SIGTERM raises a KeyboardInterrupt named for it, and SIGINT Python's own (a shell starts
    background jobs with SIGINT ignored, and Python then keeps it ignored), until leaving, when the
    handlers before are back; outside the main thread, where Python sets no handler, nothing."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, _interrupt)
    previous_int = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)
        signal.signal(signal.SIGINT, previous_int)
