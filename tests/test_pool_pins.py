"""The stoppable process pool of ``llp report`` (coupling/studies/pool.py) with its processes faked: no
pool is started here (a fork from a threaded test worker can hang), each part is driven by hand."""

from __future__ import annotations

import signal
from concurrent.futures import Future
from types import SimpleNamespace

import pytest

from llpmodel.coupling.studies import pool as P


class Exited(Exception):
    """What the faked ``os._exit`` raises: the worker would end here with ``code``."""

    def __init__(self, code: int) -> None:
        super().__init__(code)
        self.code = code


@pytest.fixture
def exits(monkeypatch):
    def _exit(code: int) -> None:
        raise Exited(code)

    monkeypatch.setattr(P.os, "_exit", _exit)


def test_a_stopped_worker_stops_its_task_or_ends_at_once(monkeypatch, exits) -> None:
    monkeypatch.setattr(P, "_busy", True)
    with pytest.raises(KeyboardInterrupt, match="^SIGTERM$"):
        P._stop_worker(signal.SIGTERM, None)
    monkeypatch.setattr(P, "_busy", False)
    with pytest.raises(Exited) as idle:
        P._stop_worker(signal.SIGINT, None)
    assert idle.value.code == 130


def test_a_worker_is_single_threaded_and_stopped_by_either_signal(monkeypatch) -> None:
    calls = []
    monkeypatch.setattr(P, "single_threaded", lambda: calls.append("single"))
    monkeypatch.setattr(P.signal, "signal", lambda sig, handler: calls.append((sig, handler)))
    P._start_worker()
    assert calls == ["single", (signal.SIGTERM, P._stop_worker), (signal.SIGINT, P._stop_worker)]


def test_the_interruption_behind_an_error_is_found_through_its_causes() -> None:
    stop = KeyboardInterrupt("SIGINT")
    assert P.interruption(stop) is stop
    try:
        try:
            raise stop
        except KeyboardInterrupt:
            raise SystemError("numba callback") from None      # context kept, cause none
    except SystemError as wrapped:
        assert P.interruption(wrapped) is stop
    caused = SystemError("x")
    caused.__cause__ = RuntimeError("y")
    caused.__cause__.__context__ = stop
    assert P.interruption(caused) is stop
    assert P.interruption(SystemError("no stop")) is None and P.interruption(ValueError()) is None


def test_a_task_returns_its_result_and_is_busy_only_while_it_runs(exits) -> None:
    seen = []
    assert P._task(lambda x: seen.append(P._busy) or x * 2, 21) == 42
    assert seen == [True] and P._busy is False
    with pytest.raises(ValueError, match="bad"):
        P._task(lambda x: (_ for _ in ()).throw(ValueError("bad")), 0)
    assert P._busy is False
    with pytest.raises(SystemError, match="plain"):
        P._task(lambda x: (_ for _ in ()).throw(SystemError("plain")), 0)     # no stop behind it


@pytest.mark.parametrize("wrapped", [False, True], ids=["KeyboardInterrupt", "SystemError"])
def test_a_stopped_task_ends_its_worker_after_its_own_cleanup(wrapped: bool, exits) -> None:
    cleaned = []

    def run(_: int) -> None:
        try:
            raise KeyboardInterrupt("SIGTERM")
        except KeyboardInterrupt as stop:
            if wrapped:
                raise SystemError("in a compiled callback") from stop
            raise
        finally:
            cleaned.append(P._busy)

    with pytest.raises(Exited) as ended:
        P._task(run, 0)
    assert ended.value.code == 130 and cleaned == [True] and P._busy is False


class Pool:
    """An executor that runs each task as it is submitted; no ``cancel`` and no ``map``."""

    def __init__(self, **kwargs) -> None:
        self.kwargs, self.submitted, self.shutdowns = kwargs, [], []

    def submit(self, fn, *args):
        self.submitted.append((fn, args))
        future = Future()
        future.set_result(fn(*args))
        return future

    def shutdown(self, wait: bool) -> None:
        self.shutdowns.append(wait)


def test_the_pools_map_submits_every_task_at_once_wrapped_and_gives_their_results_in_order() -> None:
    pool = Pool()
    results = P.StoppablePool(pool).map(str, [3, 1, 2])
    assert [fn for fn, _ in pool.submitted] == [P._task] * 3        # all submitted before any result is read
    assert [args for _, args in pool.submitted] == [(str, 3), (str, 1), (str, 2)]
    assert list(results) == ["3", "1", "2"]


class Child:
    def __init__(self, name: str, stays: bool = False) -> None:
        self.name, self.stays, self.calls = name, stays, []

    def terminate(self) -> None:
        self.calls.append("terminate")

    def join(self, timeout: float | None = None) -> None:
        self.calls.append(("join", timeout))

    def is_alive(self) -> bool:
        return self.stays

    def kill(self) -> None:
        self.calls.append("kill")


def test_a_stop_ends_only_the_pools_own_children_and_kills_those_that_stay(monkeypatch) -> None:
    theirs, quick, stuck = Child("callers"), Child("quick"), Child("stuck", stays=True)
    monkeypatch.setattr(P.multiprocessing, "active_children", lambda: [theirs, quick, stuck])
    P._stop_children({theirs})
    assert theirs.calls == []
    assert quick.calls == ["terminate", ("join", P.GRACE_S)]
    assert stuck.calls == ["terminate", ("join", P.GRACE_S), "kill", ("join", None)]
    assert P.GRACE_S == 20.0


def test_a_pool_shuts_down_and_on_any_exception_stops_its_workers_first(monkeypatch) -> None:
    theirs, worker = Child("callers"), Child("worker")
    children = [theirs]
    made = []
    monkeypatch.setattr(P.multiprocessing, "active_children", lambda: list(children))
    monkeypatch.setattr(P, "ProcessPoolExecutor", lambda **kw: made.append(Pool(**kw)) or made[-1])
    with P.process_pool(3) as pool:
        assert type(pool) is P.StoppablePool and pool._pool is made[0]
    assert made[0].kwargs == {"max_workers": 3, "initializer": P._start_worker} and made[0].shutdowns == [True]
    with pytest.raises(KeyboardInterrupt), P.process_pool(2):
        children.append(worker)                    # the pool's worker, started once it has work
        raise KeyboardInterrupt
    assert worker.calls[0] == "terminate" and theirs.calls == [] and made[1].shutdowns == [True]


def test_a_worker_stopped_before_its_first_task_ends_at_once_without_a_traceback() -> None:
    """A new worker is idle: a stop then ends it with exit status 130 and nothing on stderr."""
    import subprocess
    import sys

    probe = "import signal; from llpmodel.coupling.studies import pool; pool._stop_worker(signal.SIGTERM, None)"
    ran = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True)
    assert (ran.returncode, ran.stderr) == (130, "")
