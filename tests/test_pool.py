"""A stop of ``llp report`` ends its pool's workers: their runs clean up, then the workers exit."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: ``llp`` whose report chemistries never end (by construction: the state the signal must stop lasts
#: as long as the test wants); each worker writes a file as its task starts and another as it cleans up
_BLOCKED = """
import os, sys, time
from pathlib import Path
import llpmodel.coupling.studies.report as report
signs = Path(sys.argv[1])
def _blocked(case):
    (signs / f"started-{os.getpid()}").write_text("")
    try:
        while True:
            time.sleep(0.05)
    finally:
        (signs / f"cleaned-{os.getpid()}").write_text("")
report._chemistry = _blocked
from llpmodel.coupling.cli import main
raise SystemExit(main(sys.argv[2:]))
"""


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_a_stopped_report_ends_its_workers_after_their_cleanup(sig: signal.Signals, tmp_path: Path) -> None:
    """Issue 36: SIGTERM of ``llp report -j 2`` printed its line, then waited on its two workers, which
    computed on (80 s later all three were alive)."""
    signs, runs = tmp_path / "signs", tmp_path / "runs"
    signs.mkdir()
    env = dict(os.environ, PYTHONPATH=str(ROOT), LLP_CACHE_DIR=str(tmp_path / "cache"))
    proc = subprocess.Popen([sys.executable, "-c", _BLOCKED, str(signs), "report", "--runs", str(runs), "-j", "2",
                             "--docs", str(tmp_path / "docs")],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 300
    while len(list(signs.glob("started-*"))) < 2 and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    workers = sorted(int(p.name.split("-")[1]) for p in signs.glob("started-*"))
    assert len(workers) == 2 and proc.poll() is None, proc.communicate()
    proc.send_signal(sig)
    try:
        _, err = proc.communicate(timeout=120)          # a safety net: without the stop, never
    finally:
        proc.kill()
    assert proc.returncode == 130, err
    assert err.count("\n") == 1 and f"llp: stopped by {sig.name}" in err
    assert sorted(int(p.name.split("-")[1]) for p in signs.glob("cleaned-*")) == workers     # each run's cleanup
    assert [pid for pid in workers if Path(f"/proc/{pid}").exists()] == []                   # and no worker left

