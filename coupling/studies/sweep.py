"""``llp sweep SPEC``: the runs of a sweep file on dask.distributed, one table, its figures.

Every run is an ordinary run folder under ``OUT/<sweep>/runs/<run>`` (the
same folders ``llp run`` and ``llp mech`` write), made by one task on a
dask.distributed cluster: by default a ``LocalCluster`` on this machine,
one single-threaded worker process per core (BLAS, OpenMP and numba held to
one thread each), or an existing cluster (``--scheduler ADDRESS``).

A sweep survives:

- a run that raises is recorded with its one-line error (status
  ``failed``) and the others go on;
- a worker that dies has its task rerun elsewhere by the scheduler, and
  since every run checkpoints and starts with ``resume``, the rerun
  continues from the run's last checkpoint;
- rerunning the same sweep skips every run already complete with the same
  resolved configuration and physics code, and resumes the unfinished ones.

The table ``sweep.csv`` (one row per run: the swept keys, the seed, the
distance, the stress readings, the polarity time, wall time, status and
error) and the figures are written when all runs have ended.
"""

from __future__ import annotations

import asyncio
import contextlib
import csv
import functools
import json
import logging
import os
import signal
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from llpmodel.coupling.cases.case import CaseError
from llpmodel.coupling.figures import sweep as figures_sweep
from llpmodel.coupling.limits import LimitError, limit
from llpmodel.coupling.run.output import RunFailed, complete_run, replaced_together
from llpmodel.coupling.studies.report import distinct_chemistries
from llpmodel.coupling.run.threads import single_threaded
# the mark of local_cluster's workers: each ignores SIGINT from its first import of llpmodel
# (llpmodel.coupling's __init__), before it loads its libraries and long before dask_setup runs
from llpmodel.coupling.stops import WORKER_MARK
from llpmodel.coupling.cases.sweepspec import Sweep, SweepRun

STRESS = ("von_mises_llp", "von_mises_cells", "von_mises_ecm", "pressure_llp")
FIELDS = ("name", "seed", "status", "distance_um", "mean_stress_pa", "von_mises_llp_pa", "von_mises_cells_pa",
          "von_mises_ecm_pa", "pressure_llp_pa", "polarity_h", "wall_s", "reused", "error")


def row(run: SweepRun, summary: dict[str, Any] | None, status: str, error: str, wall: float,
        reused: bool) -> dict[str, Any]:
    """The table's row for one run (its summary may be None: a run that failed before writing one)."""
    s = summary or {}
    readings = {name: r["run_mean_pa"] for name, r in s.get("stress_readings", {}).items()}
    per_step = s.get("mean_stress_pa", [])[1:]          # step 0 is the unloaded start
    return {**run.overrides, "base": run.base, "name": run.name, "seed": run.seed, "status": status,
            "distance_um": s.get("bow_displacement_um"),
            "mean_stress_pa": sum(per_step) / len(per_step) if per_step else None,
            **{f"{name}_pa": readings.get(name) for name in STRESS},
            "polarity_h": s.get("polarity", {}).get("time_h"), "wall_s": wall, "reused": reused, "error": error}


def reused(run: SweepRun, parent: Path) -> dict[str, Any] | None:
    """The row of ``run`` if its folder holds it complete (same configuration and physics code)."""
    if not complete_run(run.case, parent):
        return None
    summary = json.loads((parent / run.name / "summary.json").read_text())
    return row(run, summary, "complete", "", float(summary.get("wall_s", 0.0)), True)


def run_one(kind: str, run: SweepRun, parent: Path) -> dict[str, Any]:
    """Make one run (reusing it if complete, resuming its checkpoint if it has one) and return its
    row; never raises."""
    from llpmodel.coupling.run.coupledrun import run_coupled
    from llpmodel.coupling.run.mechrun import run_mech

    done = reused(run, parent)       # a task rerun after its result was lost with a worker
    if done:
        return done
    _worker_process()
    start = time.perf_counter()
    try:
        if kind == "run":
            summary = run_coupled(run.case, parent, progress=False, resume=True).summary
        else:
            summary = run_mech(run.case, parent, progress=False, resume=True).summary
        return row(run, summary, "complete", "", time.perf_counter() - start, False)
    except RunFailed as failed:
        summary = json.loads((failed.folder / "summary.json").read_text())
        return row(run, summary, "failed", str(failed), time.perf_counter() - start, False)
    except Exception as err:                 # any other error of this run: recorded, the sweep goes on
        line = f"{type(err).__name__}: {err}".splitlines()[0]
        return row(run, None, "failed", line, time.perf_counter() - start, False)


def _prepare_chemistry(case) -> str:
    from llpmodel.coupling.run.coupledrun import prepare_chemistry

    _worker_process()
    return str(prepare_chemistry(case))


def _worker_process() -> None:
    """Ready this worker process for a run, whatever the cluster's environment: its libraries on one
    thread each, and the progress bars' lock a lock of this process.  tqdm's default lock is a POSIX
    semaphore, for bars shared between processes (a worker's never are), which a worker that is
    killed (lost, or stopped by force at the cluster's close) never releases: the resource tracker
    then ended the sweep's output with a warning of a leaked semaphore."""
    from tqdm import tqdm

    single_threaded()
    tqdm.set_lock(threading.RLock())


#: how long a closing cluster lets each worker process take to exit (s) before killing it.  A worker
#: that holds a run's libraries (numba, FiPy, gmsh) takes 1-2 s to tear them down on an idle machine
#: and more beside other work; dask's own 4 s ended many sweeps with "Worker process still alive
#: after 4.0 seconds, killing".
WORKER_EXIT_S = 60.0
#: how long a worker process has to exit when the command is stopped (s): its run is abandoned, so it
#: is killed (its temporary folder then removed by :func:`llpmodel.coupling.files.remove_orphans_under`)
STOPPED_EXIT_S = 2.0


@functools.cache
def _patient_nanny() -> type:
    """dask's nanny, waiting :data:`WORKER_EXIT_S` for its worker process to exit when it closes, or
    its ``exit_s`` once :func:`hurry` has shortened it."""
    from distributed import Nanny

    class PatientNanny(Nanny):
        exit_s = WORKER_EXIT_S

        async def close(self, timeout: float | None = None, reason: str = "nanny-close"):
            return await super().close(timeout=self.exit_s if timeout is None else timeout, reason=reason)

    return PatientNanny


def hurry(cluster) -> None:
    """A stopped command's cluster: its workers are given :data:`STOPPED_EXIT_S`, not
    :data:`WORKER_EXIT_S`, to exit as it closes (a worker busy with a run never exits of itself:
    issue 36 saw a stopped sweep wait 48 s on its nannies)."""
    for nanny in getattr(cluster, "workers", {}).values():
        nanny.exit_s = STOPPED_EXIT_S


def dask_setup(worker) -> None:
    """dask's preload hook, run in each worker process of :func:`local_cluster` as it starts, in its
    main thread.  The command stops its workers itself (it closes the cluster on a Ctrl-C or a
    SIGTERM), and a Ctrl-C at the terminal reaches the whole process group: so a worker ignores
    SIGINT, which ended it in a KeyboardInterrupt traceback on the command's stderr; and it logs
    nothing of dask's, whose lines at a stop were a task that "ended with CancelledError" and, the
    scheduler gone first, a failed heartbeat's traceback (each run's outcome is the command's own
    line, and a worker lost is logged by its nanny, in the command)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    logging.getLogger("distributed").setLevel(logging.CRITICAL + 1)


def held_stops() -> Callable[[], None]:
    """A Ctrl-C or SIGTERM of this process kept, not acted on, until the function returned is called,
    which then delivers it as it would have been (a KeyboardInterrupt for the command): for the second
    or more that a cluster takes to start, where a stop left dask half started, with its tracebacks.
    Only the main thread handles signals; elsewhere it holds nothing."""
    if threading.current_thread() is not threading.main_thread():
        return lambda: None
    kept: list[int] = []
    stops = [s for s in (signal.SIGINT, signal.SIGTERM) if signal.getsignal(s) is not None]
    previous = {s: signal.signal(s, lambda signum, _frame: kept.append(signum)) for s in stops}

    def release() -> None:
        for s, handler in previous.items():
            signal.signal(s, handler)
        if kept:
            signal.raise_signal(kept[0])

    return release


#: the loggers of dask and of the event loops under it, silenced while a stopped command's cluster closes
_NOISY = ("distributed", "tornado", "asyncio")


@contextlib.contextmanager
def silenced() -> Iterator[None]:
    """dask's loggers in this process silenced, then restored: while a stopped command closes its
    client and cluster, whose nannies and comms log the workers they kill and the tasks they cancel
    (a Ctrl-C of llp calibrate added up to 48 lines and three CancelledError tracebacks to its one)."""
    loggers = [logging.getLogger(name) for name in _NOISY]
    levels = [logger.level for logger in loggers]
    for logger in loggers:
        logger.setLevel(logging.CRITICAL + 1)
    try:
        yield
    finally:
        for logger, level in zip(loggers, levels):
            logger.setLevel(level)


def local_cluster(workers: int | None = None, processes: bool = True):
    """One worker per core (or ``workers``), one task at a time, as processes unless told otherwise
    (each task holds its libraries to one thread: :func:`llpmodel.coupling.run.threads.single_threaded`)."""
    import dask
    from distributed import LocalCluster

    n = workers or os.cpu_count() or 1
    # Two of dask's defaults cost these runs half their speed (docs/benchmarks.md): its
    # MALLOC_TRIM_THRESHOLD_ turns off glibc's adaptive mmap threshold, so every large numpy
    # temporary is mapped and page-faulted afresh; and its sampling profiler takes the GIL
    # every 10 ms from a loop of short compiled calls.
    # each worker process readied by :func:`dask_setup` (not threads: it sets a process's signals)
    preload = {"distributed.worker.preload": [__name__],
               f"distributed.nanny.pre-spawn-environ.{WORKER_MARK}": "1"} if processes else {}
    with dask.config.set({"distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None,
                          "distributed.worker.profile.enabled": False, **preload}):
        # no dashboard; the scheduler's HTTP server (its health routes, always started) on a free
        # port of this machine: on dask's 8787, taken by any other cluster here, it warned "Port 8787
        # is already in use ... Hosting the HTTP server on port ... instead"
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=processes, dashboard_address=None,
                               scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
                               **({"worker_class": _patient_nanny()} if processes else {}))
    # dask's nanny, in this process, sets a worker's environment in its own os.environ to spawn it:
    # the mark is for the workers, not for this process's own later children
    os.environ.pop(WORKER_MARK, None)
    return cluster


async def _identity(address: str, security) -> dict[str, Any]:
    """What ``address`` says it is, asked as dask asks (its handshake, then the identity call)."""
    from distributed.comm import connect

    comm = await connect(address, **security.get_connection_args("client"))
    try:
        await comm.write({"op": "identity", "reply": True})
        return await comm.read()
    finally:
        comm.abort()


def _answer(address: str, seconds: float) -> dict[str, Any] | BaseException | None:
    """The identity ``address`` gives within ``seconds``, the error asking it raised, or None for no
    answer in time.  Asked from a thread of its own, on an event loop of its own, so that no answer
    (a server that accepts and stays silent: dask's handshake waits for ever) is abandoned at the
    deadline, and a caller's running loop (a notebook's) is not in the way."""
    from distributed.security import Security

    security = Security()
    reply: list[dict[str, Any] | BaseException] = []

    def ask() -> None:
        try:
            reply.append(asyncio.run(asyncio.wait_for(_identity(address, security), seconds)))
        except TimeoutError:
            pass
        except BaseException as err:     # whatever a stranger's bytes make of the reader (MemoryError)
            reply.append(err)

    thread = threading.Thread(target=ask, name="llp scheduler check", daemon=True)
    thread.start()
    thread.join(seconds + 1.0)           # the loop's own deadline ends it first: this is a backstop
    return reply[0] if reply else None


def scheduler_client(address: str):
    """A client of the dask scheduler at ``address``; a one-line CaseError unless something there answers
    as a dask scheduler within ``LLP_SCHEDULER_TIMEOUT`` seconds.  ``distributed.Client(address,
    timeout=...)`` alone hung for ever on a server that accepts and stays silent (the handshake has
    no deadline) and ended in a MemoryError traceback on an HTTP server, whose reply it read as a
    frame length of exabytes."""
    from distributed import Client

    try:
        seconds = limit("LLP_SCHEDULER_TIMEOUT")
    except LimitError as err:
        raise CaseError(str(err)) from None
    where = f"--scheduler {address}: cannot connect to a dask scheduler there"
    answer = _answer(address, seconds)
    if answer is None:
        raise CaseError(f"{where}: no answer as one within {seconds} s (LLP_SCHEDULER_TIMEOUT)")
    if isinstance(answer, BaseException):
        why = " ".join(f"{type(answer).__name__}: {answer}".split())[:200]
        if isinstance(answer, (OSError, TimeoutError)):
            raise CaseError(f"{where} ({why})")
        raise CaseError(f"{where}: what answers is not one ({why})")
    kind = answer.get("type") if isinstance(answer, dict) else None
    if kind != "Scheduler":
        raise CaseError(f"{where}: what answers is {'a dask ' + kind if isinstance(kind, str) else 'not one'}"
                        f"{', not a scheduler' if isinstance(kind, str) else ''}")
    try:
        return Client(address, timeout=seconds)
    except (OSError, TimeoutError, ValueError) as err:
        raise CaseError(f"{where} ({' '.join(str(err).split())[:200]})") from None


def run_sweep(sweep: Sweep, out: Path, client, log: Callable[[str], None] = print) -> list[dict[str, Any]]:
    """Every run of ``sweep`` not already complete in ``out/<sweep>/runs``, on ``client``; the rows."""
    rows = run_all(sweep.kind, sweep.runs, sweep.runs_folder(out), client, log, sweep.name)
    ordered = [rows[run.name] for run in sweep.runs]
    folder = out / sweep.name
    write_csv(folder / "sweep.csv", [*sweep.swept, *FIELDS], ordered)
    stats = figures_sweep.spread(ordered, sweep.swept)
    write_csv(folder / "spread.csv", [*sweep.swept, "seeds", "mean_um", "std_um", "min_um", "max_um"], stats)
    figures_sweep.distance_png(folder / "distance.png", ordered, sweep.swept,
                               f"{sweep.name}: {sweep.description}" if sweep.description else sweep.name)
    return ordered


def run_all(kind: str, runs: tuple[SweepRun, ...] | list[SweepRun], parent: Path, client,
            log: Callable[[str], None] = print, name: str = "sweep") -> dict[str, dict[str, Any]]:
    """The rows of ``runs`` (each a folder of ``parent``), by run name: the complete ones reused, the
    others run on ``client`` (each distinct chemistry first, once); ``name`` labels the log and the
    tasks."""
    from distributed import as_completed

    rows: dict[str, dict[str, Any]] = {}
    todo = []
    for run in runs:
        done = reused(run, parent)
        if done:
            rows[run.name] = done
        else:
            todo.append(run)
    log(f"sweep {name}: {len(runs)} runs, {len(rows)} complete already, {len(todo)} to run")
    start = time.perf_counter()
    if todo and kind == "run":
        # each distinct chemistry once, before the runs that share it (e.g. every E_ecm of the wild type)
        distinct = distinct_chemistries([r.case for r in todo])
        for future in as_completed(client.map(_prepare_chemistry, distinct, pure=False)):
            future.result()
        log(f"sweep {name}: {len(distinct)} chemistries ready after {time.perf_counter() - start:.0f} s")
    futures = {client.submit(run_one, kind, run, parent, key=f"{name}/{run.name}", pure=False): run
               for run in todo}
    for future in as_completed(futures):
        run = futures[future]
        try:
            rows[run.name] = future.result()
        except Exception as err:             # the task itself was lost (its workers kept dying)
            rows[run.name] = row(run, None, "failed", f"{type(err).__name__}: {err}".splitlines()[0],
                                 0.0, False)
        r = rows[run.name]
        distance = "" if r["distance_um"] is None else f", {r['distance_um']:.1f} µm"
        log(f"sweep {name}: {run.name} {r['status']}{distance}, {r['wall_s']:.0f} s"
            + (f" - {r['error']}" if r["error"] else ""))
    # released before the cluster closes: its shutdown would otherwise rerun the tasks whose
    # results die with their workers (seen: a complete run restarted from nothing)
    client.cancel(list(futures))
    return rows


def write_csv(path: Path, fields: list[str], rows: list[dict[str, Any]]) -> None:
    """A CSV table, written whole or not at all (:func:`~llpmodel.coupling.run.output.replaced_together`:
    a full disk is one line, and the table it would replace is left as it was)."""
    with replaced_together(path) as (tmp,), tmp.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=fields)
        writer.writeheader()
        for r in rows:
            writer.writerow({k: "" if r.get(k) is None else r.get(k) for k in fields})
