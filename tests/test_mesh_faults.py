"""Meshing faults of issue 23: an enormous mesh refused up front in one line, and Ctrl-C or SIGTERM
stopping meshing at once, leaving no run folder, cache entry or temporary behind."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import llpmodel.coupling.llp.mesh as mesh_module
from llpmodel.coupling.cases.case import CaseError, load_case
from llpmodel.coupling.cli import main
from llpmodel.coupling.llp.geometry import LLPLayout
from llpmodel.coupling.llp.mesh import llp_mesh

from .conftest import CASES

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("command", [["mech"], ["run"], ["chem"]], ids=["mech", "run", "chem"])
def test_an_enormous_mesh_is_refused_in_one_line_before_anything_is_written(
        command: list[str], tmp_path: Path, monkeypatch, capsys) -> None:
    """h = 0.01 µm used to start meshing (issue 23: h = 0.05 ran 5 minutes, grew to 14 GB and cached 391 MB)."""
    cache = tmp_path / "cache"
    monkeypatch.setenv("LLP_CACHE_DIR", str(cache))
    for mesher in ("_upper_half", "_upper_half_in_child"):        # gmsh is never started, in or out of process
        monkeypatch.setattr(mesh_module, mesher, lambda *a, **k: pytest.fail("meshing started"))
    assert main([*command, "--mesh-size", "0.01", "--no-progress", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("llp: error: --mesh-size: mesh size 0.01 µm makes about ")
    assert "197,000,000 triangles, past the limit of 1,000,000 (set LLP_MAX_TRIANGLES higher" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == []           # no run folder, no cache


def test_the_limit_is_a_setting_and_case_files_meet_it_too(tmp_path: Path, monkeypatch) -> None:
    """A sweep or report loads its cases first: a case file past the limit is refused there."""
    case = tmp_path / "fine.toml"
    case.write_text((CASES / "wt.toml").read_text().replace('mesh_size = "3 um"', 'mesh_size = "0.05 um"'))
    with pytest.raises(CaseError, match=r"fine.toml: geometry.mesh_size = '0.05 um': mesh size 0.05 µm makes "
                                        r"about 8,010,000 triangles, past the limit of 1,000,000"):
        load_case(case)
    monkeypatch.setenv("LLP_MAX_TRIANGLES", "1e7")
    assert load_case(case).geometry.mesh_size == 0.05
    monkeypatch.setenv("LLP_MAX_TRIANGLES", "6000")                      # h = 3 (about 5,100) passes
    with pytest.raises(CaseError, match="--mesh-size: mesh size 2 µm makes about 9,280 triangles, past the "
                                        "limit of 6,000 "):
        load_case(CASES / "wt.toml").with_overrides(mesh_size=2.0)
    for bad in ("many", "0", "2.5", "inf"):
        monkeypatch.setenv("LLP_MAX_TRIANGLES", bad)
        with pytest.raises(CaseError, match=rf"\$LLP_MAX_TRIANGLES = '{bad}': must be a whole number"):
            load_case(CASES / "wt.toml")


@pytest.mark.parametrize("h, cells", [(2.0, True), (1.0, True), (1.0, False)])
def test_the_estimate_is_within_10_percent_of_gmsh(h: float, cells: bool, layout: LLPLayout, tmp_path) -> None:
    """Measured: -5.5 % at h = 2, +1.0 % at h = 1, +2.7 % at h = 1 without the cells."""
    from llpmodel.coupling.llp.mesh import estimated_triangles

    made = llp_mesh(layout, h, cache=tmp_path, resolve_cells=cells).n_triangles
    assert abs(estimated_triangles(layout, h, cells) / made - 1) < 0.10


#: ``llp`` whose mesher's child, at h = 0.25 µm, writes a file as it starts and then meshes without end:
#: the state the signal must stop lasts, by construction, however fast the machine (a fixed wait
#: used to assume meshing was still running 3 s in; a faster machine had both meshes cached by then)
_WATCHED = r"""
import sys
import llpmodel.coupling.llp.mesh as mesh
mesh._CHILD = (
    "import json, sys\n"
    "from pathlib import Path\n"
    "job = json.loads(sys.argv[1]); sys.path[:0] = job['path']\n"
    "from llpmodel.coupling.llp.mesh import _child\n"
    "if job['h'] == 0.25:\n"
    f"    Path({sys.argv[1]!r}).write_text('meshing')\n"
    "    while True:\n"
    "        _child(job)\n"
    "_child(job)\n")
from llpmodel.coupling.cli import main
raise SystemExit(main(sys.argv[2:]))
"""


@pytest.mark.parametrize("sig, command", [(signal.SIGINT, "mech"), (signal.SIGTERM, "run")], ids=["SIGINT-mech", "SIGTERM-run"])
def test_a_signal_during_meshing_stops_it_at_once_and_leaves_nothing(
        sig: signal.Signals, command: str, tmp_path: Path) -> None:
    """gmsh's C++ used to hold the signal until meshing ended; ``llp run`` opens its run folder before
    meshing: it must go too.  The mesher here never ends, so a command that waited for it would never
    exit (the timeout is only a safety net)."""
    cache, out, meshing = tmp_path / "cache", tmp_path / "out", tmp_path / "meshing"
    env = dict(os.environ, PYTHONPATH=str(ROOT), LLP_CACHE_DIR=str(cache))
    proc = subprocess.Popen([sys.executable, "-c", _WATCHED, str(meshing), command, "--mesh-size", "0.25",
                             "--no-progress", "--out", str(out)],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 300
    while not meshing.exists() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    assert meshing.exists() and proc.poll() is None, proc.communicate()
    proc.send_signal(sig)
    try:
        _, err = proc.communicate(timeout=120)
    finally:
        proc.kill()
    assert proc.returncode == 130, err
    assert err.count("\n") == 1 and f"llp: stopped by {sig.name}" in err
    assert not out.exists() or list(out.iterdir()) == []                 # no run folder, no .partial
    entries = sorted(p.name for p in cache.iterdir()) if cache.exists() else []
    # no temporary; for ``llp run`` the chemistry's h = 3 mesh, made whole before the signal
    assert [name for name in entries if not name.endswith(".npz")] == [], entries
    assert len(entries) == (1 if command == "run" else 0), entries
    assert _mentioning(str(cache)) == [], "the mesher outlived the command"


def test_a_sigterm_after_meshing_in_this_process_is_still_a_stop(tmp_path: Path) -> None:
    """gmsh.initialize resets SIGTERM to its default action in C: after a mesh made in the process,
    SIGTERM killed ``llp`` outright and left its ``.partial`` folder (a warm mesh cache hid it)."""
    cache, out = tmp_path / "cache", tmp_path / "out"
    env = dict(os.environ, PYTHONPATH=str(ROOT), LLP_CACHE_DIR=str(cache))
    proc = subprocess.Popen([sys.executable, "-m", "llpmodel.coupling.cli", "mech", "coordinated", "--cycles", "200",
                             "--mesh-size", "3", "--no-progress", "--out", str(out), "--checkpoint-every", "1"],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    saved = out / "coordinated.checkpoint"
    deadline = time.monotonic() + 120
    while not saved.exists() and time.monotonic() < deadline:     # meshed (h = 3: in this process), stepping
        time.sleep(0.1)
    assert proc.poll() is None
    proc.send_signal(signal.SIGTERM)
    try:
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == 130, err
    assert err.count("\n") == 1 and "llp: stopped by SIGTERM" in err
    assert [p.name for p in out.iterdir()] == [saved.name]      # no run folder, no .partial; the checkpoint


#: gmsh started and ended in this process (in its main thread, or in another: a dask worker's task),
#: then a write to a pipe whose reader has gone: an error, as Python makes it, or the process's death
AFTER_GMSH = """
import os, signal, sys, threading
import gmsh
from llpmodel.coupling.llp.mesh import _start_gmsh

def mesh():
    _start_gmsh(gmsh)
    gmsh.finalize()

if sys.argv[1] == "main":
    mesh()
else:
    worker = threading.Thread(target=mesh)
    worker.start()
    worker.join()
read, write = os.pipe()
os.close(read)
try:
    os.write(write, b"x")
except BrokenPipeError:
    print("an error")
"""


@pytest.mark.parametrize("thread", ["main", "other"])
def test_a_write_to_a_closed_pipe_after_meshing_is_an_error_not_a_death(thread: str) -> None:
    """gmsh.initialize set SIGPIPE to its default action in C: after a mesh made in the process, a write
    to a pipe or socket whose reader had gone killed it silently (it crashed a worker of this suite, whose
    FIFO test then wrote to a closed FIFO; ``llp run | head`` and a dask worker's socket alike)."""
    ran = subprocess.run([sys.executable, "-c", AFTER_GMSH, thread], capture_output=True, text=True)
    assert (ran.returncode, ran.stdout, ran.stderr) == (0, "an error\n", "")


def _mentioning(text: str) -> list[int]:
    """The processes whose command line holds ``text`` (the mesher's names its temporary file)."""
    found = []
    for cmdline in Path("/proc").glob("[0-9]*/cmdline"):
        try:
            if text.encode() in cmdline.read_bytes():
                found.append(int(cmdline.parent.name))
        except OSError:                                 # ended meanwhile
            pass
    return found
