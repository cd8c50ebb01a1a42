"""One thread per run (coupling/run/threads.py) in a process that loaded numba before."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

#: a dask worker's history: numba imported with no NUMBA_NUM_THREADS, its pool started, then the
#: run holds itself to one thread and compiles a function it has no cache for
SCRIPT = """
import numba, numpy as np
from numba import njit, prange

@njit(parallel=True)
def first(x):
    s = 0.0
    for i in prange(x.size):
        s += x[i]
    return s

first(np.ones(8))
from llpmodel.coupling.run.threads import single_threaded
single_threaded()

@njit(parallel=True)
def fresh(x):
    s = 0.0
    for i in prange(x.size):
        s += 2.0 * x[i]
    return s

print(fresh(np.ones(8)), numba.get_num_threads())
"""


def test_single_threaded_after_numba_started_still_compiles() -> None:
    env = {k: v for k, v in os.environ.items() if not k.startswith("NUMBA_") and not k.endswith("_NUM_THREADS")}
    env["PYTHONPATH"] = str(ROOT)
    out = subprocess.run([sys.executable, "-c", SCRIPT], env=env, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.split() == ["16.0", "1"]
