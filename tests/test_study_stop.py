"""A stop of a study on its own LocalCluster (``llp sweep``, ``robustness``, ``calibrate``) ends its
workers within seconds and clears what their abandoned runs left."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

import llpmodel.coupling.studies.sweep as S
from llpmodel.coupling.files import remove_orphans_under

ROOT = Path(__file__).resolve().parents[1]


def test_the_temporaries_of_dead_processes_are_removed_under_a_folder(tmp_path: Path) -> None:
    host = socket.gethostname()
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    runs = tmp_path / "sweep" / "runs"
    orphan = runs / f".wt-0.{host}-{dead.pid}.abc.partial"
    deep = runs / "wave1" / f".a.b.{host}-{dead.pid}.x.partial"       # a dotted name, a level deeper
    live = runs / f".wt-1.{host}-{os.getpid()}.abc.partial"
    other = runs / f".wt-2.elsewhere-{dead.pid}.abc.partial"          # another host's: not ours to judge
    for folder in (orphan, deep, live, other):
        folder.mkdir(parents=True)
    (runs / "wt-3").mkdir()
    remove_orphans_under(tmp_path)
    assert not orphan.exists() and not deep.exists()
    assert live.exists() and other.exists() and (runs / "wt-3").exists()
    remove_orphans_under(tmp_path / "absent")                        # nothing to do, no error


SWEEP = """
[sweep]
description = "a stop in the middle of two day-long runs"
base = "{base}"
kind = "run"
seeds = 1

[grid]
"mech.mechanics.E_ecm" = ["1 kPa", "2 kPa"]
"""


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_a_stopped_sweep_ends_its_workers_and_leaves_no_temporary(sig: signal.Signals, tmp_path: Path) -> None:
    """Issue 36: a stopped sweep waited 48 s on its nannies, which then killed the workers and left their
    runs' temporary folders.  The runs are day-long: a command that waited for them would not end in
    the test's time (its timeout is only a safety net)."""
    spec = tmp_path / "stop.toml"
    spec.write_text(SWEEP.format(base=ROOT / "cases" / "run" / "wt.toml"))
    out = tmp_path / "out"
    runs = out / "stop" / "runs"
    env = dict(os.environ, PYTHONPATH=str(ROOT), LLP_CACHE_DIR=str(tmp_path / "cache"))
    proc = subprocess.Popen([sys.executable, "-m", "llpmodel.coupling.cli", "sweep", str(spec), "--out", str(out),
                             "--workers", "2"], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 600
    while (len(list(runs.glob(".*.partial")) if runs.is_dir() else []) < 2 and proc.poll() is None
           and time.monotonic() < deadline):               # both runs under way, in their workers
        time.sleep(0.1)
    workers = {int(p.name.rsplit("-", 1)[1].split(".")[0]) for p in runs.glob(".*.partial")}
    assert len(workers) == 2 and proc.poll() is None, proc.communicate()
    proc.send_signal(sig)
    try:
        _, err = proc.communicate(timeout=S.WORKER_EXIT_S - 15)     # a safety net, short of the unhurried close
    finally:
        proc.kill()
    assert proc.returncode == 130, err
    assert err.count("\n") == 1 and f"llp: stopped by {sig.name}" in err
    assert [pid for pid in workers if Path(f"/proc/{pid}").exists()] == []
    assert list(runs.glob(".*.partial")) == [] and not (out / "stop" / "sweep.csv").exists()
