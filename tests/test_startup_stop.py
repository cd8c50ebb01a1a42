"""A stop while the command starts: one line, no traceback (issue 36, fault 12's startup window).

Two windows were open: the second or more in which ``llp`` loads its libraries (a Ctrl-C there
ended in the traceback of whichever was being imported, for any command), and the second or more
in which a study's LocalCluster starts (a Ctrl-C at the terminal, which reaches the whole process
group, ended each worker still loading in a traceback, and left dask half started in the command).

Each window is made to last by construction, not by timing: a ``sitecustomize`` on the command's
path holds one import, in the command or in a worker, until the test has sent its signal.  The
held process writes a sign file and waits for the test to remove it.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from .test_study_faults import LONG_SWEEP

#: imported at interpreter start from the command's path: holds the import of $HOLD_MODULE in the
#: command (HOLD_IN = command) or in a worker process (HOLD_IN = worker: one that multiprocessing
#: spawned, whose command line ends in --multiprocessing-fork)
HOOK = """
import os, sys, time
from importlib.abc import MetaPathFinder

_where = "worker" if "--multiprocessing-fork" in sys.orig_argv else "command"

class _Hold(MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name == os.environ["HOLD_MODULE"] and _where == os.environ["HOLD_IN"]:
            sys.meta_path.remove(self)
            sign = os.environ["HOLD_SIGN"]
            with open(sign + ".tmp", "w") as f:
                f.write(str(os.getpid()))
            os.replace(sign + ".tmp", sign)
            while os.path.exists(sign):      # until the test has sent its signal
                time.sleep(0.01)
        return None

sys.meta_path.insert(0, _Hold())
"""

def stopped(tmp_path: Path, hold_in: str, module: str, signum: int, command: list[str],
            background: bool = False) -> tuple[int, str]:
    """``llp`` (its entry point) started with ``command``, held in ``hold_in`` at the import of
    ``module``, sent ``signum`` to its whole process group there; its exit status and stderr.
    ``background``: started with SIGINT ignored, as a shell starts a background job."""
    hook = tmp_path / "hook"
    hook.mkdir()
    (hook / "sitecustomize.py").write_text(HOOK)
    sign = tmp_path / "held"
    path = os.pathsep.join([str(hook), *filter(None, [os.environ.get("PYTHONPATH")])])
    env = dict(os.environ, PYTHONPATH=path, HOLD_IN=hold_in, HOLD_MODULE=module, HOLD_SIGN=str(sign),
               LLP_CACHE_DIR=str(tmp_path / "cache"))
    before = signal.signal(signal.SIGINT, signal.SIG_IGN if background else signal.getsignal(signal.SIGINT))
    try:                # the child inherits an ignored signal across exec, and Python keeps it ignored
        proc = subprocess.Popen([sys.executable, "-m", "llpmodel.coupling.launch", *command], env=env, cwd=tmp_path,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    finally:
        signal.signal(signal.SIGINT, before)
    try:
        deadline = time.monotonic() + 600
        while not sign.exists() and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)
        assert proc.poll() is None and sign.exists(), proc.communicate()
        os.killpg(proc.pid, signum)
        sign.unlink()
        _, err = proc.communicate(timeout=300)          # a safety net
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    return proc.returncode, err


@pytest.mark.parametrize("signum, background", [(signal.SIGINT, False), (signal.SIGTERM, False), (signal.SIGINT, True)],
                         ids=["SIGINT", "SIGTERM", "SIGINT-background"])
def test_a_stop_while_the_command_loads_is_one_line(signum: int, background: bool, tmp_path: Path) -> None:
    """Held at the import of the API, which the command loads first of its own; nothing is written.
    A background job's SIGINT (``kill -INT`` of ``llp ... &``, the suite run under nohup) stops it too."""
    code, err = stopped(tmp_path, "command", "llpmodel.coupling.api", signum,
                        ["chem", "wt", "--hours", "1", "--out", str(tmp_path / "out")], background)
    assert (code, err) == (130, f"llp: stopped by {signal.Signals(signum).name}; nothing was started\n")
    assert not (tmp_path / "out").exists()


def test_a_ctrl_c_while_the_cluster_starts_is_one_line(tmp_path: Path) -> None:
    """Held in the worker at its first import of dask (as it unpacks what the nanny sent it, before
    it loads the libraries and long before its preload), while the command waits for the cluster to
    start; a Ctrl-C at the terminal: the whole group."""
    spec = tmp_path / "study.toml"
    spec.write_text(LONG_SWEEP)
    out = tmp_path / "out"
    code, err = stopped(tmp_path, "worker", "distributed", signal.SIGINT,
                        ["sweep", str(spec), "--out", str(out), "--workers", "1"])
    assert (code, err) == (130, "llp: stopped by SIGINT; the run in progress was not written\n")
    assert not list(out.rglob(".*.partial"))
