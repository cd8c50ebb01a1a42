"""A sweep's table and its reuse of runs (coupling/studies/sweep.py), with the runs and the cluster faked:
each row's numbers are worked out by hand from the summary it is read from."""

from __future__ import annotations

import csv
import json
import os
from pathlib import Path
from types import SimpleNamespace

import pytest

from llpmodel.coupling.studies import sweep as S
from llpmodel.coupling.run.output import RunFailed, source_version
from llpmodel.coupling.cases.sweepspec import Sweep, SweepRun


def case(name: str, config: dict | None = None) -> SimpleNamespace:
    config = config or {"name": name, "x": 1}
    return SimpleNamespace(name=name, resolved=lambda: config, chem=name)


def srun(name: str, seed: int = 0, **overrides) -> SweepRun:
    return SweepRun(name, "wt", overrides, seed, case(name))


SUMMARY = {"bow_displacement_um": 120.5, "mean_stress_pa": [0.0, 10.0, 20.0, 60.0],
           "stress_readings": {n: {"run_mean_pa": 100.0 * (k + 1)} for k, n in enumerate(S.STRESS)},
           "polarity": {"time_h": 1.75}, "wall_s": 33.0}


def test_a_row_reads_the_distance_the_stresses_and_the_polarity_of_a_summary() -> None:
    r = S.row(srun("a", 3, **{"mechanics.E_ecm": "1 kPa"}), SUMMARY, "complete", "", 12.5, False)
    assert r == {"mechanics.E_ecm": "1 kPa", "base": "wt", "name": "a", "seed": 3, "status": "complete",
                 "distance_um": 120.5, "mean_stress_pa": 30.0,          # (10 + 20 + 60) / 3: step 0 is the start
                 "von_mises_llp_pa": 100.0, "von_mises_cells_pa": 200.0, "von_mises_ecm_pa": 300.0,
                 "pressure_llp_pa": 400.0, "polarity_h": 1.75, "wall_s": 12.5, "reused": False, "error": ""}
    bare = S.row(srun("b"), None, "failed", "boom", 0.0, False)
    assert [bare[k] for k in ("distance_um", "mean_stress_pa", "von_mises_llp_pa", "polarity_h")] == [None] * 4
    only_start = S.row(srun("c"), {"mean_stress_pa": [0.0]}, "failed", "x", 0.0, False)
    assert only_start["mean_stress_pa"] is None and set(S.FIELDS) <= set(only_start)


def complete(parent: Path, run: SweepRun, summary: dict = SUMMARY) -> None:
    folder = parent / run.name
    folder.mkdir(parents=True)
    (folder / "config.json").write_text(json.dumps(run.case.resolved()))
    (folder / "versions.json").write_text(json.dumps({"physics_code": source_version()}))
    (folder / "summary.json").write_text(json.dumps({"status": "complete", **summary}))


def test_a_complete_run_is_reused_with_its_recorded_wall_time(tmp_path: Path) -> None:
    run = srun("a")
    assert S.reused(run, tmp_path) is None
    complete(tmp_path, run)
    r = S.reused(run, tmp_path)
    assert r["reused"] and r["status"] == "complete" and r["wall_s"] == 33.0 and r["distance_um"] == 120.5
    other = srun("b")
    complete(tmp_path, other, {"bow_displacement_um": 1.0})
    assert S.reused(other, tmp_path)["wall_s"] == 0.0


@pytest.fixture
def runs(monkeypatch):
    """run_coupled / run_mech replaced by recorders; a run named "fail*" fails, "crash*" raises."""
    import llpmodel.coupling.run.coupledrun as coupledrun
    import llpmodel.coupling.run.mechrun as mechrun

    calls = []

    def fake(kind):
        def run(case, parent, progress, resume):
            calls.append((kind, case.name, parent, progress, resume))
            if case.name.startswith("fail"):
                folder = parent / case.name
                folder.mkdir(parents=True)
                (folder / "summary.json").write_text(json.dumps({"bow_displacement_um": 5.0, "status": "failed"}))
                raise RunFailed(f"{case.name}: step 3: Newton failed", folder)
            if case.name.startswith("crash"):
                raise ValueError("bad value\nsecond line")
            return SimpleNamespace(summary={"bow_displacement_um": 7.0, "mean_stress_pa": [0.0, 4.0]})
        return run

    monkeypatch.setattr(coupledrun, "run_coupled", fake("run"))
    monkeypatch.setattr(mechrun, "run_mech", fake("mech"))
    monkeypatch.setattr(coupledrun, "prepare_chemistry", lambda c: Path("/chem") / c.name)
    threads = []
    monkeypatch.setattr(S, "single_threaded", lambda: threads.append(1))
    from tqdm import tqdm

    monkeypatch.setattr(tqdm, "_lock", tqdm.get_lock())      # a worker's lock for the bars: undone after
    return SimpleNamespace(calls=calls, threads=threads)


def test_one_run_of_either_kind_resumes_and_is_recorded_whatever_happens(tmp_path: Path, runs) -> None:
    r = S.run_one("run", srun("a"), tmp_path)
    assert runs.calls == [("run", "a", tmp_path, False, True)] and runs.threads == [1]
    assert r["status"] == "complete" and r["distance_um"] == 7.0 and r["mean_stress_pa"] == 4.0
    assert not r["reused"] and 0.0 <= r["wall_s"] < 60.0
    assert S.run_one("mech", srun("m"), tmp_path)["status"] == "complete"
    assert runs.calls[-1] == ("mech", "m", tmp_path, False, True)
    failed = S.run_one("mech", srun("fail1"), tmp_path)
    assert failed["status"] == "failed" and failed["error"] == "fail1: step 3: Newton failed"
    assert failed["distance_um"] == 5.0 and 0.0 <= failed["wall_s"] < 60.0 and failed["reused"] is False
    crashed = S.run_one("run", srun("crash1"), tmp_path)
    assert crashed["status"] == "failed" and crashed["error"] == "ValueError: bad value"
    assert crashed["distance_um"] is None and 0.0 <= crashed["wall_s"] < 60.0 and crashed["reused"] is False
    done = srun("done")
    complete(tmp_path, done)
    n = len(runs.calls), len(runs.threads)
    assert S.run_one("run", done, tmp_path)["reused"] and (len(runs.calls), len(runs.threads)) == n
    assert S._prepare_chemistry(case("wt")) == "/chem/wt" and len(runs.threads) == n[1] + 1


def test_the_local_cluster_has_one_single_threaded_worker_per_core(monkeypatch) -> None:
    import dask
    import distributed

    made = []

    def cluster(**kwargs):
        made.append((kwargs, dask.config.get("distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_"),
                     dask.config.get("distributed.worker.profile.enabled")))
        return "cluster"

    monkeypatch.setattr(distributed, "LocalCluster", cluster)
    monkeypatch.setattr(S.os, "cpu_count", lambda: 6)
    assert S.local_cluster() == "cluster"
    # no dashboard, the scheduler's HTTP server on a free port of this machine, patient nannies
    assert made[0] == ({"n_workers": 6, "threads_per_worker": 1, "processes": True, "dashboard_address": None,
                        "scheduler_kwargs": {"dashboard_address": "127.0.0.1:0"},
                        "worker_class": S._patient_nanny()}, None, False)
    S.local_cluster(3, processes=False)
    assert made[1][0]["n_workers"] == 3 and made[1][0]["processes"] is False
    assert "worker_class" not in made[1][0]                  # threads in this process: no nanny
    monkeypatch.setattr(S.os, "cpu_count", lambda: None)
    S.local_cluster()
    assert made[2][0]["n_workers"] == 1


def test_the_workers_are_marked_in_their_environment_and_this_process_is_not(monkeypatch) -> None:
    """dask's nanny spawns a worker from this process's own os.environ, updated with the workers' env:
    the mark that makes a worker ignore SIGINT from its first import is taken out of it again."""
    import dask
    import distributed

    seen = []

    def cluster(**kwargs):
        env = dask.config.get("distributed.nanny.pre-spawn-environ")
        seen.append(env.get(S.WORKER_MARK))
        os.environ.update({k: str(v) for k, v in env.items() if v is not None})      # as the nanny does
        return "cluster"

    monkeypatch.setattr(distributed, "LocalCluster", cluster)
    monkeypatch.delenv(S.WORKER_MARK, raising=False)
    assert S.WORKER_MARK == "LLP_DASK_WORKER" and S.local_cluster(2) == "cluster"
    assert seen == ["1"] and S.WORKER_MARK not in os.environ
    S.local_cluster(2, processes=False)                # threads: no process to mark
    assert seen[1] is None and S.WORKER_MARK not in os.environ


@pytest.mark.parametrize("mark, ignored", [("1", True), ("0", False), (None, False)])
def test_a_marked_process_ignores_sigint_from_its_first_import_of_llpmodel(mark, ignored: bool) -> None:
    import subprocess
    import sys

    env = {k: v for k, v in os.environ.items() if k != S.WORKER_MARK} | ({S.WORKER_MARK: mark} if mark else {})
    # Python's own handler first, whatever the suite inherited (a background job starts with SIGINT ignored)
    probe = ("import signal; signal.signal(signal.SIGINT, signal.default_int_handler); import llpmodel.coupling; "
             "print(signal.getsignal(signal.SIGINT) is signal.SIG_IGN)")
    out = subprocess.run([sys.executable, "-c", probe], env=env, capture_output=True, text=True, check=True)
    assert out.stdout == f"{ignored}\n"


@pytest.fixture
def python_sigint():
    """Python's own SIGINT handler for the test, whatever the suite inherited (a background job starts
    with SIGINT ignored), then the one before."""
    import signal

    before = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, before)


def test_a_stop_while_a_cluster_starts_is_kept_then_delivered_as_it_would_have_been(python_sigint) -> None:
    import signal

    before = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    release = S.held_stops()
    signal.raise_signal(signal.SIGINT)               # kept: no KeyboardInterrupt here
    signal.raise_signal(signal.SIGTERM)              # only the first stop is delivered
    with pytest.raises(KeyboardInterrupt):
        release()
    assert {s: signal.getsignal(s) for s in before} == before
    S.held_stops()()                                  # nothing kept: nothing delivered
    assert {s: signal.getsignal(s) for s in before} == before


def test_a_thread_other_than_the_main_one_holds_nothing() -> None:
    import signal
    import threading

    got, before = [], signal.getsignal(signal.SIGINT)
    worker = threading.Thread(target=lambda: got.append(S.held_stops()))
    worker.start()
    worker.join()
    assert got[0]() is None and signal.getsignal(signal.SIGINT) is before


def test_a_closing_cluster_waits_for_its_worker_processes_to_exit(monkeypatch) -> None:
    """dask's nanny kills a worker process still alive 4 s into its close; a sweep's waits longer."""
    import asyncio

    import distributed

    closed = []

    async def close(self, timeout: float = 5, reason: str = "nanny-close"):
        closed.append((timeout, reason))

    monkeypatch.setattr(distributed.Nanny, "close", close)
    nanny = S._patient_nanny()
    assert issubclass(nanny, distributed.Nanny) and nanny is S._patient_nanny()       # one class
    asyncio.run(nanny.close(object.__new__(nanny)))
    asyncio.run(nanny.close(object.__new__(nanny), 2.0, "nanny-restart"))
    assert closed == [(S.WORKER_EXIT_S, "nanny-close"), (2.0, "nanny-restart")] and S.WORKER_EXIT_S >= 30


def test_a_worker_process_runs_single_threaded_and_its_bars_share_no_semaphore(monkeypatch, runs) -> None:
    """tqdm's default lock is a semaphore between processes, which a killed worker leaks."""
    import threading

    from tqdm import tqdm

    S._worker_process()
    assert runs.threads == [1] and type(tqdm.get_lock()) is type(threading.RLock())


class Future:
    def __init__(self, fn, args, lost=False) -> None:
        self.fn, self.args, self.lost = fn, args, lost

    def result(self):
        if self.lost:
            raise RuntimeError("KilledWorker: the task's workers kept dying\nmore")
        return self.fn(*self.args)


class Client:
    """Runs each task when its result is asked; the run named ``lost`` loses its task."""

    def __init__(self) -> None:
        self.mapped, self.submitted, self.cancelled = [], [], None

    def map(self, fn, items, pure):
        assert pure is False
        self.mapped.append(list(items))
        return [Future(fn, (i,)) for i in items]

    def submit(self, fn, *args, key, pure):
        assert pure is False
        self.submitted.append(key)
        return Future(fn, args, lost=args[1].name == "lost")

    def cancel(self, futures):
        self.cancelled = futures


def test_a_sweep_reuses_what_is_complete_runs_the_rest_and_writes_its_table(tmp_path: Path, runs,
                                                                             monkeypatch) -> None:
    import distributed

    monkeypatch.setattr(distributed, "as_completed", lambda futures: list(futures)[::-1])     # any order
    monkeypatch.setattr(S, "distinct_chemistries", lambda cases: cases[:1])
    titles, drawn = [], S.figures_sweep.distance_png
    monkeypatch.setattr(S.figures_sweep, "distance_png", lambda path, rows, keys, title: (
        titles.append(title), drawn(path, rows, keys, title)))
    order = [srun("done", 0, k=1), srun("new", 1, k=2), srun("fail1", 0, k=3), srun("lost", 1, k=4)]
    sweep = Sweep("s", "a test", Path("s.toml"), "run", (Path("wt.toml"),), ("k",), tuple(order), {})
    out = tmp_path / "out"
    complete(sweep.runs_folder(out), order[0])
    client, lines = Client(), []
    rows = S.run_sweep(sweep, out, client, log=lines.append)
    assert lines[0] == "sweep s: 4 runs, 1 complete already, 3 to run"
    ready = [line for line in lines if "chemistries ready" in line]
    assert len(ready) == 1 and ready[0].startswith("sweep s: 1 chemistries ready after ")
    assert 0 <= int(ready[0].split()[-2]) < 60                           # seconds since the sweep began
    assert client.mapped == [[order[1].case]]                      # the distinct chemistries of what is to run
    assert client.submitted == ["s/new", "s/fail1", "s/lost"] and len(client.cancelled) == 3
    assert [r["name"] for r in rows] == ["done", "new", "fail1", "lost"]        # in the sweep's order
    assert [r["status"] for r in rows] == ["complete", "complete", "failed", "failed"]
    assert [r["reused"] for r in rows] == [True, False, False, False]
    assert rows[3]["error"] == "RuntimeError: KilledWorker: the task's workers kept dying" and rows[3]["wall_s"] == 0.0
    assert any(line.startswith("sweep s: new complete, 7.0 µm, ") for line in lines)
    assert any(line.startswith("sweep s: fail1 failed, 5.0 µm, ") and line.endswith(" - fail1: step 3: Newton failed")
               for line in lines)
    assert any(line.startswith("sweep s: lost failed, 0 s - RuntimeError") for line in lines)
    with (out / "s" / "sweep.csv").open() as f:
        table = list(csv.DictReader(f))
    assert list(table[0]) == ["k", *S.FIELDS]
    assert [(t["k"], t["name"], t["distance_um"], t["polarity_h"]) for t in table] == [
        ("1", "done", "120.5", "1.75"), ("2", "new", "7.0", ""), ("3", "fail1", "5.0", ""), ("4", "lost", "", "")]
    with (out / "s" / "spread.csv").open() as f:
        spread = list(csv.DictReader(f))
    assert [(s["k"], s["seeds"], s["mean_um"]) for s in spread] == [("1", "1", "120.5"), ("2", "1", "7.0")]
    assert (out / "s" / "distance.png").stat().st_size > 0 and titles == ["s: a test"]
    mech = Sweep("m", "", Path("m.toml"), "mech", (Path("c.toml"),), ("k",), (srun("m1", 0, k=1),), {})
    client = Client()
    S.run_sweep(mech, out, client, log=lambda _: None)
    assert client.mapped == [] and runs.calls[-1][0] == "mech"      # the mechanics alone: no chemistry
    assert titles[-1] == "m"                                         # no description: the name alone
    done = Sweep("d", "", Path("d.toml"), "run", (Path("wt.toml"),), ("k",), (order[0],), {})
    complete(done.runs_folder(out), order[0])
    client = Client()
    rows = S.run_sweep(done, out, client, log=lambda _: None)
    assert client.mapped == [] and client.submitted == [] and rows[0]["reused"]      # nothing to prepare or run


def test_a_table_is_written_whole_with_empty_cells_for_none(tmp_path: Path) -> None:
    path = tmp_path / "new" / "sweep" / "t.csv"                       # its folders are made
    S.write_csv(path, ["a", "b"], [{"a": 1, "b": None, "c": "dropped"}, {"a": 0.5}])
    assert path.read_bytes() == b"a,b\r\n1,\r\n0.5,\r\n"
    assert sorted(p.name for p in path.parent.iterdir()) == ["t.csv"]


def test_a_stopped_commands_workers_are_given_two_seconds_to_exit(monkeypatch) -> None:
    """Their runs are abandoned, so a stop does not wait on them (issue 36: 48 s on the nannies); a
    cluster without nannies (threads) has nothing to hurry."""
    import asyncio

    import distributed

    closed = []

    async def close(self, timeout: float = 5, reason: str = "nanny-close"):
        closed.append(timeout)

    monkeypatch.setattr(distributed.Nanny, "close", close)
    nanny = S._patient_nanny()
    hurried, patient = object.__new__(nanny), object.__new__(nanny)
    S.hurry(SimpleNamespace(workers={"w0": hurried}))
    S.hurry(SimpleNamespace())
    asyncio.run(hurried.close())
    asyncio.run(patient.close())
    assert closed == [2.0, S.WORKER_EXIT_S] and S.STOPPED_EXIT_S == 2.0


@pytest.fixture
def levels():
    """The levels of dask's and the event loops' loggers, put back after the test."""
    import logging

    loggers = [logging.getLogger(name) for name in ("distributed", "tornado", "asyncio")]
    before = [logger.level for logger in loggers]
    yield loggers
    for logger, level in zip(loggers, before):
        logger.setLevel(level)


def heard(name: str) -> bool:
    """Whether the logger ``name`` passes on a record of the highest level, CRITICAL."""
    import logging

    return logging.getLogger(name).isEnabledFor(logging.CRITICAL)


def test_a_worker_process_ignores_ctrl_c_and_logs_nothing_of_dasks(monkeypatch, levels) -> None:
    """A Ctrl-C reaches the workers too: the command stops them itself, so they neither end in a
    traceback nor log a line (each run's outcome is the command's own line)."""
    import signal

    set_signals = []
    monkeypatch.setattr(S.signal, "signal", lambda sig, handler: set_signals.append((sig, handler)))
    S.dask_setup(object())
    assert set_signals == [(signal.SIGINT, signal.SIG_IGN)]
    assert not heard("distributed") and not heard("distributed.worker")


def test_a_stopped_commands_dask_loggers_are_silenced_while_it_closes_then_restored(levels) -> None:
    """Silenced even for CRITICAL, in dask and in the event loops under it; then each at its own
    level again, however the closing ended."""
    import logging

    for logger, level in zip(levels, (logging.INFO, logging.ERROR, logging.WARNING)):
        logger.setLevel(level)
    with S.silenced():
        assert not any(heard(name) for name in ("distributed", "distributed.nanny", "tornado", "asyncio"))
    assert [logger.level for logger in levels] == [logging.INFO, logging.ERROR, logging.WARNING]
    with pytest.raises(KeyboardInterrupt), S.silenced():
        raise KeyboardInterrupt
    assert [logger.level for logger in levels] == [logging.INFO, logging.ERROR, logging.WARNING]
    assert heard("asyncio") and heard("distributed.nanny")


@pytest.fixture
def dask_server():
    """The address of a dask server (distributed's own ``Server``, which answers dask's handshake and
    identity call) on an event loop of its own thread in this process; closed after the test."""
    import asyncio
    import threading

    from distributed.core import Server

    ready, there = threading.Event(), {}

    async def serve() -> None:
        try:
            server = Server({})
            await server.listen("tcp://127.0.0.1:0")
            there.update(address=server.address, stop=asyncio.Event(), loop=asyncio.get_running_loop())
        finally:
            ready.set()             # a server that failed to start fails the test below, not hangs it
        await there["stop"].wait()
        await server.close()

    thread = threading.Thread(target=asyncio.run, args=(serve(),), daemon=True)
    thread.start()
    ready.wait()
    assert "address" in there, "the dask server did not start"
    yield there["address"]
    there["loop"].call_soon_threadsafe(there["stop"].set)
    thread.join()


def test_a_scheduler_address_is_asked_what_it_is_as_dask_asks(dask_server: str, monkeypatch) -> None:
    """A dask server that is no scheduler is named for what it says it is, in one line, before any
    client is made: its answer is read in dask's handshake and identity call (asked to reply)."""
    from llpmodel.coupling.cases.case import CaseError

    monkeypatch.setenv("LLP_SCHEDULER_TIMEOUT", "10")
    assert S._answer(dask_server, 10.0)["type"] == "Server"
    with pytest.raises(CaseError) as err:
        S.scheduler_client(dask_server)
    assert str(err.value) == (f"--scheduler {dask_server}: cannot connect to a dask scheduler there: what answers "
                              "is a dask Server, not a scheduler")


def test_the_scheduler_is_asked_from_a_daemon_thread_of_its_own(monkeypatch) -> None:
    """The check runs in a daemon thread of its own: one the loop's deadline could not end (a call
    that ignores its cancellation) is abandoned at the backstop and does not hold the process open
    after the command's one line."""
    import threading

    asked = []

    async def identity(address: str, security) -> dict:
        here = threading.current_thread()
        asked.append((address, here.name, here.daemon, here is threading.main_thread()))
        return {"type": "Scheduler"}

    monkeypatch.setattr(S, "_identity", identity)
    assert S._answer("tcp://127.0.0.1:9", 10.0) == {"type": "Scheduler"}
    assert asked == [("tcp://127.0.0.1:9", "llp scheduler check", True, False)]


def test_a_check_the_deadline_cannot_end_is_abandoned_a_second_after_it(monkeypatch) -> None:
    """The backstop: the thread is waited for one second past the deadline, then given up."""
    waited = []

    class Thread:
        def __init__(self, target, name: str, daemon: bool) -> None:
            pass

        def start(self) -> None:
            pass                     # a check that never ends: nothing is ever replied

        def join(self, timeout: float) -> None:
            waited.append(timeout)

    monkeypatch.setattr(S.threading, "Thread", Thread)
    assert S._answer("tcp://127.0.0.1:9", 3.0) is None and waited == [4.0]


def test_what_a_refused_scheduler_check_says_is_cut_at_200_characters(monkeypatch) -> None:
    """An error of the check, or of the client after it, is named in the line with at most 200
    characters of its text, its whitespace runs made single spaces."""
    import distributed

    from llpmodel.coupling.cases.case import CaseError

    monkeypatch.setenv("LLP_SCHEDULER_TIMEOUT", "10")
    where = "--scheduler tcp://127.0.0.1:9: cannot connect to a dask scheduler there"
    monkeypatch.setattr(S, "_answer", lambda address, seconds: OSError("a  \n" + "x" * 300))
    with pytest.raises(CaseError) as err:
        S.scheduler_client("tcp://127.0.0.1:9")
    assert str(err.value) == f"{where} ({('OSError: a ' + 'x' * 300)[:200]})"

    def client(address: str, timeout: float):
        raise OSError("b  \n" + "y" * 300)

    monkeypatch.setattr(S, "_answer", lambda address, seconds: {"type": "Scheduler"})
    monkeypatch.setattr(distributed, "Client", client)
    with pytest.raises(CaseError) as err:
        S.scheduler_client("tcp://127.0.0.1:9")
    assert str(err.value) == f"{where} ({('b ' + 'y' * 300)[:200]})"


def test_a_table_that_meets_a_full_disk_is_one_line_and_the_old_one_stays(tmp_path: Path, monkeypatch) -> None:
    """A full disk while writing sweep.csv was a raw OSError, its half-written temporary left."""
    import errno

    from llpmodel.coupling.files import WriteError

    table = tmp_path / "sweep.csv"
    S.write_csv(table, ["a"], [{"a": 1}])
    before = table.read_bytes()

    def full(self, row):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(S.csv.DictWriter, "writerow", full)
    with pytest.raises(WriteError) as err:
        S.write_csv(table, ["a"], [{"a": 2}])
    assert str(err.value) == (f"{table}: No space left on device (ENOSPC); it was not written, and what it "
                              "would replace is as it was")
    assert table.read_bytes() == before and sorted(p.name for p in tmp_path.iterdir()) == ["sweep.csv"]
