"""``llp sweep``: sweep files validated before anything starts, and a sweep on an in-process
LocalCluster that survives a failing run and a lost worker, and skips complete runs when rerun."""

from __future__ import annotations

import contextlib
import csv
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from llpmodel.coupling import ROOT
from llpmodel.coupling.cases.case import CaseError
from llpmodel.coupling.cli import main
from llpmodel.coupling.cases.sweepspec import load_sweep

from .conftest import CASES

distributed = pytest.importorskip("distributed")

#: one cycle at h = 3 µm of the coordinated mechanics: about a second a run
HEAD = f'''[sweep]
description = "test"
base = "{CASES / "mech" / "coordinated.toml"}"
kind = "mech"
cycles = 1
'''
#: a Newton tolerance so loose that within the first cycle a correction inverts a triangle
#: whatever the strategy, at both seeds (steps 10 and 7; tests/test_faults.py has 1.5 µm)
FAILING = "3 um"


def sweep_file(tmp_path: Path, body: str, head: str = HEAD) -> Path:
    path = tmp_path / "s.toml"
    path.write_text(head + body)
    return path


@pytest.mark.parametrize("body, says", [
    ('seeds = 2\n[grid]\n"geometry.mesh_size" = []\n', "non-empty list"),
    ("seeds = 2\n[grid]\n", "at least one key"),
    ('[grid]\n"mechanics.E_foo" = ["1 Pa"]\n', "E_foo"),
    ('[grid]\n"mechanics.E_ecm" = ["soft"]\n', "mechanics.E_ecm"),
    ('seeds = 0\n[grid]\n"mechanics.E_ecm" = ["1 kPa"]\n', "sweep.seeds"),
    ('colour = "red"\n[grid]\n"mechanics.E_ecm" = ["1 kPa"]\n', "sweep.colour"),
    ('[grid]\n"mechanics.E_ecm" = ["1 kPa"]\n[[runs]]\n"mechanics.E_ecm" = "1 kPa"\n', "not both"),
    ('[grid]\n"mechanics.E_ecm" = ["1 kPa"]\n[set]\n"mechanics.E_ecm" = "2 kPa"\n', "set.mechanics.E_ecm"),
    ('[grid]\n"mechanics.E_ecm" = ["1 kPa"]\n[set]\n"geometry.mesh_size" = "-1 um"\n', "geometry.mesh_size"),
])
def test_a_bad_sweep_file_is_one_line_and_nothing_starts(body: str, says: str, tmp_path: Path, capsys) -> None:
    spec = sweep_file(tmp_path, body)
    with pytest.raises(CaseError, match=says):
        load_sweep(spec)
    out = tmp_path / "out"
    assert main(["sweep", str(spec), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("llp: error: ") and str(spec) in err and "\n" not in err
    assert not out.exists()


#: a value of every TOML type, for the keys that expect another
ANY_TYPE = ['["mech"]', '{ a = 1 }', "true", "3", "1.5", '"x"', "1979-05-27", '[]', '[{ a = 1 }]']
SWEEP_KEYS = {"description": '"test"', "base": f'"{CASES / "mech" / "coordinated.toml"}"', "kind": '"mech"',
              "cycles": "1", "hours": None, "seeds": "1", "ledger": '"A5"', "note": '"n"'}


@pytest.mark.parametrize("where", [*(f"sweep.{k}" for k in SWEEP_KEYS), "grid", "set", "runs"])
def test_a_value_of_any_toml_type_anywhere_is_a_case_error_or_a_sweep(where: str, tmp_path: Path) -> None:
    """The class of a mistyped value (``kind = ["mech"]`` was a TypeError traceback): every key of
    [sweep], and the entries of [grid], [set] and [[runs]], given each TOML type in turn."""
    for value in ANY_TYPE:
        head = {k: v for k, v in SWEEP_KEYS.items() if v is not None}
        tables = {"grid": '"mechanics.E_ecm" = ["1 kPa"]'}
        if where.startswith("sweep."):
            head[where.split(".")[1]] = value
        elif where == "grid":
            tables = {"grid": f'"mechanics.E_ecm" = {value}'}
        elif where == "set":
            tables["set"] = f'"mechanics.E_ecm" = {value}'
        else:
            tables = {"runs": f'"mechanics.E_ecm" = {value}'}
        text = "[sweep]\n" + "".join(f"{k} = {v}\n" for k, v in head.items()) + "".join(
            f"[[{t}]]\n{b}\n" if t == "runs" else f"[{t}]\n{b}\n" for t, b in tables.items())
        spec = sweep_file(tmp_path, "", head=text)
        try:
            load_sweep(spec)
        except CaseError as err:
            assert "\n" not in str(err) and str(spec) in str(err), (where, value, err)


def test_an_unreachable_scheduler_is_one_line(tmp_path: Path, capsys) -> None:
    spec = sweep_file(tmp_path, '[grid]\n"mechanics.E_ecm" = ["1 kPa"]\n')
    assert main(["sweep", str(spec), "--out", str(tmp_path / "out"), "--scheduler", "tcp://127.0.0.1:9"]) == 2
    err = capsys.readouterr().err.strip()
    assert "--scheduler tcp://127.0.0.1:9: cannot connect" in err and "\n" not in err


@contextlib.contextmanager
def not_a_scheduler(kind: str):
    """The address of a port that is no dask scheduler: ``silent`` accepts and never says a word (dask's
    handshake waited for ever), ``http`` is an HTTP server (its reply was read as a frame of exabytes),
    ``nothing`` has nothing listening."""
    import http.server

    if kind == "http":
        server = http.server.HTTPServer(("127.0.0.1", 0), http.server.BaseHTTPRequestHandler)
        thread = threading.Thread(target=server.serve_forever, daemon=True)
        thread.start()
        try:
            yield f"tcp://127.0.0.1:{server.server_address[1]}"
        finally:
            server.shutdown()
            server.server_close()
        return
    listener = socket.socket()
    listener.bind(("127.0.0.1", 0))
    port = listener.getsockname()[1]
    if kind == "nothing":
        listener.close()
        yield f"tcp://127.0.0.1:{port}"
        return
    listener.listen()
    held: list[socket.socket] = []

    def accept() -> None:
        with contextlib.suppress(OSError):             # closed at the end of the test
            while True:
                held.append(listener.accept()[0])      # held open, never answered

    threading.Thread(target=accept, daemon=True).start()
    try:
        yield f"tcp://127.0.0.1:{port}"
    finally:
        listener.close()
        for conn in held:
            conn.close()


#: each study's command line, its folders under a test's tmp_path (SPEC: a sweep file there)
STUDIES = {"sweep": ["sweep", "SPEC", "--out", "out"],
           "robustness": ["robustness", "--runs", "out", "--docs", "docs"],
           "calibrate": ["calibrate", "sec32", "--out", "out", "--docs", "docs"]}


@pytest.mark.parametrize("command, kind", [("sweep", "silent"), ("sweep", "http"), ("sweep", "nothing"),
                                           ("robustness", "silent"), ("calibrate", "silent")])
def test_a_scheduler_address_that_is_no_scheduler_is_one_line_within_the_timeout(command: str, kind: str,
                                                                                 tmp_path: Path) -> None:
    """Issue 36: a --scheduler that answers but is no dask scheduler hung the studies silently, or
    ended in an _ArrayMemoryError traceback (3.07 EiB).  With LLP_SCHEDULER_TIMEOUT = 1 s the command
    ends in a second or so; the subprocess's timeout is only a safety net."""
    spec = sweep_file(tmp_path, '[grid]\n"mechanics.E_ecm" = ["1 kPa"]\n')
    args = [str(spec) if a == "SPEC" else str(tmp_path / a) if a in ("out", "docs") else a for a in STUDIES[command]]
    with not_a_scheduler(kind) as address:
        done = subprocess.run([sys.executable, "-m", "llpmodel.coupling.cli", *args, "--scheduler", address],
                              capture_output=True, text=True, timeout=120,
                              env=dict(os.environ, PYTHONPATH=str(ROOT), LLP_SCHEDULER_TIMEOUT="1"))
    assert done.returncode == 2, done.stderr
    assert done.stderr.startswith(f"llp: error: --scheduler {address}: cannot connect to a dask scheduler there")
    assert done.stderr.count("\n") == 1, done.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.toml"]


def test_a_bad_scheduler_timeout_setting_is_one_line(tmp_path: Path, capsys, monkeypatch) -> None:
    spec = sweep_file(tmp_path, '[grid]\n"mechanics.E_ecm" = ["1 kPa"]\n')
    monkeypatch.setenv("LLP_SCHEDULER_TIMEOUT", "soon")
    assert main(["sweep", str(spec), "--out", str(tmp_path / "out"), "--scheduler", "tcp://127.0.0.1:9"]) == 2
    assert capsys.readouterr().err == ("llp: error: $LLP_SCHEDULER_TIMEOUT = 'soon': must be a whole number >= 1, "
                                       "such as 5000000 or 5e6 (default 10)\n")


def test_a_grid_is_the_product_of_its_values_times_the_seeds(tmp_path: Path) -> None:
    spec = sweep_file(tmp_path, 'seeds = [3, 5]\n[grid]\n"mechanics.E_ecm" = ["100 Pa", "1 kPa", "10 kPa"]\n'
                                '"activation.alpha_uc_max" = ["0.5 um", "1 um"]\n')
    sweep = load_sweep(spec)
    assert len(sweep.runs) == 12 and sweep.swept == ("mechanics.E_ecm", "activation.alpha_uc_max")
    assert [r.seed for r in sweep.runs[:4]] == [3, 5, 3, 5]
    assert {r.case.params.ecm.E for r in sweep.runs} == {0.1, 1.0, 10.0}            # kPa
    assert {r.case.activation.strain_uc_max for r in sweep.runs} == {0.05, 0.1}      # alpha_uc / 2 rc
    assert {r.case.activation.seed for r in sweep.runs} == {3, 5}
    assert len({r.name for r in sweep.runs}) == 12 and all(r.case.run.cycles == 1 for r in sweep.runs)


def test_a_list_of_bases_makes_every_run_of_each(tmp_path: Path) -> None:
    head = HEAD.replace(f'base = "{CASES / "mech" / "coordinated.toml"}"',
                        'base = ["coordinated", "leaders_1"]\nledger = "A2"')
    spec = sweep_file(tmp_path, 'seeds = 2\n[[runs]]\n[[runs]]\n"activation.phase_lag" = 0.0\n', head)
    sweep = load_sweep(spec)
    assert sweep.swept == ("base", "activation.phase_lag") and sweep.ledger == "A2"
    assert [(r.base, r.seed, r.overrides) for r in sweep.runs[:4]] == [
        ("coordinated", 0, {}), ("coordinated", 1, {}),
        ("coordinated", 0, {"activation.phase_lag": 0.0}), ("coordinated", 1, {"activation.phase_lag": 0.0})]
    assert [r.name for r in sweep.runs[4:6]] == ["leaders_1-0", "leaders_1-1"]
    assert {r.case.activation.coordinated_rows for r in sweep.runs} == {(), (18,)}
    assert {r.case.activation.phase_lag for r in sweep.runs} == {0.0, 2 * 3.141592653589793 / 18}
    for bad in ('["coordinated", "coordinated"]', '["coordinated", 3]', "[]"):
        with pytest.raises(CaseError, match="sweep.base"):
            load_sweep(sweep_file(tmp_path, "[[runs]]\n", HEAD.replace(
                f'base = "{CASES / "mech" / "coordinated.toml"}"', f"base = {bad}")))


def test_set_overrides_every_run_without_sweeping_it(tmp_path: Path) -> None:
    spec = sweep_file(tmp_path, '[grid]\n"mechanics.E_ecm" = ["100 Pa", "1 kPa"]\n'
                                '[set]\n"run.steps_per_cycle" = 7\n"mechanics.nu_ecm" = 0.25\n')
    sweep = load_sweep(spec)
    assert sweep.swept == ("mechanics.E_ecm",) and sweep.fixed == {"run.steps_per_cycle": 7, "mechanics.nu_ecm": 0.25}
    assert [r.overrides for r in sweep.runs] == [{"mechanics.E_ecm": "100 Pa"}, {"mechanics.E_ecm": "1 kPa"}]
    assert all(r.case.run.steps_per_cycle == 7 and r.case.params.ecm.nu == 0.25 for r in sweep.runs)


def test_a_sweep_survives_a_failing_run_and_a_killed_worker_and_skips_complete_runs(tmp_path: Path) -> None:
    """Two worker processes (the default cluster; threads would share matplotlib and gmsh, which
    are not thread-safe); one is killed with SIGKILL while it runs a task, which the scheduler
    then gives to a worker again."""
    from llpmodel.coupling.studies.sweep import local_cluster, run_sweep

    spec = sweep_file(tmp_path, f'seeds = 2\n[grid]\n"geometry.mesh_size" = ["3 um"]\n'
                                f'"solver.du_tol" = ["1e-2 um", "{FAILING}", "5e-3 um"]\n'
                                '[set]\n"run.steps_per_cycle" = 16\n"solver.predictor" = "wave"\n'
                                '"solver.ecm_rate" = "bdf2"\n"solver.residual_tol" = 0\n')
    # the configuration FAILING was found with: the loose tolerance's states accepted on their corrections
    sweep = load_sweep(spec)
    out = tmp_path / "out"
    killed: list[str] = []
    with distributed.Client(local_cluster(2)) as client:
        def kill_a_busy_worker() -> None:
            pids = client.run(os.getpid)
            while not killed:
                busy = [w for w, tasks in client.processing().items() if tasks]
                if busy:
                    killed.append(busy[0])
                    os.kill(pids[busy[0]], signal.SIGKILL)
                time.sleep(0.05)

        killer = threading.Thread(target=kill_a_busy_worker, daemon=True)
        killer.start()
        rows = run_sweep(sweep, out, client, log=lambda _: None)
        killer.join(timeout=5)
        client.cluster.close()
    assert killed
    assert [r["status"] for r in rows] == ["complete", "complete", "failed", "failed", "complete", "complete"]
    for r in rows[2:4]:
        assert (r["error"].startswith(f"{r['name']}: step ") and "triangles inverted from the last state; also in 8 steps"
                in r["error"] and "\n" not in r["error"])
    with (out / sweep.name / "sweep.csv").open() as f:
        table = list(csv.DictReader(f))
    assert [t["name"] for t in table] == [r.name for r in sweep.runs]
    assert all(float(t["distance_um"]) != 0 for t in table if t["status"] == "complete")
    assert (out / sweep.name / "distance.png").stat().st_size > 0
    # the run whose worker was killed is complete like the others: nothing lost, no debris
    assert sorted(p.name for p in (out / sweep.name / "runs").iterdir()) == sorted(r.name for r in sweep.runs)
    # rerun by the command, with dask's port 8787 taken (as by any other cluster on this machine): the
    # four complete runs are reused, the failed ones tried again (and fail again), and on stderr only
    # llp's own lines, none of dask's (the HTTP server's port, a worker killed at the cluster's close)
    # nor the resource tracker's (a leaked semaphore)
    with socket.socket() as taken:
        with contextlib.suppress(OSError):          # taken already: the same test
            taken.bind(("127.0.0.1", 8787))
            taken.listen()
        done = subprocess.run([sys.executable, "-m", "llpmodel.coupling.cli", "sweep", str(spec), "--out", str(out),
                               "--workers", "2"], capture_output=True, text=True, timeout=600,
                              env=dict(os.environ, PYTHONPATH=str(ROOT)))
    assert done.returncode == 1 and "sweep s: 4 of 6 runs complete" in done.stdout, done.stdout + done.stderr
    assert [line for line in done.stderr.splitlines() if not line.startswith("llp: ")] == [], done.stderr
    with (out / sweep.name / "sweep.csv").open() as f:
        again = list(csv.DictReader(f))
    assert [r["reused"] for r in again] == ["True", "True", "False", "False", "True", "True"]
    assert [float(r["distance_um"]) for r in again] == [r["distance_um"] for r in rows]
    # a task run again after its worker was lost (as a cluster's shutdown does) reuses a complete run
    from llpmodel.coupling.studies.sweep import run_one

    before = (out / sweep.name / "runs" / sweep.runs[0].name / "summary.json").stat().st_mtime_ns
    assert run_one("mech", sweep.runs[0], out / sweep.name / "runs")["reused"]
    assert (out / sweep.name / "runs" / sweep.runs[0].name / "summary.json").stat().st_mtime_ns == before


@pytest.mark.parametrize("path", sorted((CASES / "sweeps").rglob("*.toml")), ids=lambda p: p.stem)
def test_every_shipped_sweep_file_loads_with_distinct_runs(path: Path) -> None:
    """Each of cases/sweeps' files builds and validates every run's case before anything starts."""
    sweep = load_sweep(path)
    assert sweep.runs
    assert len({r.name for r in sweep.runs}) == len(sweep.runs)
    assert len({(r.base, tuple(sorted(r.overrides.items())), r.seed) for r in sweep.runs}) == len(sweep.runs)
