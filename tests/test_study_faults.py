"""A study's page (``llp report``, ``llp robustness``) is replaced only by a page made from runs, and
only whole: a folder with no runs is refused in one line, and a failure while writing leaves the old
page and figures as they were.  A study on its LocalCluster stopped by Ctrl-C says so in one line."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from llpmodel.coupling import ROOT
from llpmodel.coupling.cli import main

PAGES = {"robustness": ("robustness.md", "robustness.png"),
         "report": ("reproduction.md", "reproduction_fig4.png", "reproduction_fig5.png")}


def committed_pages(docs, command: str) -> dict[str, bytes]:
    docs.mkdir()
    for name in PAGES[command]:
        (docs / name).write_bytes(f"the committed {name}".encode())
    return {p.name: p.read_bytes() for p in docs.iterdir()}


@pytest.mark.parametrize("command", ["robustness", "report"])
@pytest.mark.parametrize("runs", ["no_such_runs", "empty"])
def test_a_study_with_no_runs_to_read_refuses_and_leaves_its_page(command: str, runs: str, tmp_path, capsys) -> None:
    docs = tmp_path / "docs"
    before = committed_pages(docs, command)
    folder = tmp_path / runs
    if runs == "empty":
        folder.mkdir()
    assert main([command, "--no-run", "--runs", str(folder), "--docs", str(docs)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"llp: error: --runs {folder}: ") and err.count("\n") == 1, err
    assert {p.name: p.read_bytes() for p in docs.iterdir()} == before
    assert folder.exists() == (runs == "empty") and not any(tmp_path.glob("**/*.partial*"))


def test_a_page_that_fails_half_way_leaves_the_old_page_and_figure(tmp_path, monkeypatch) -> None:
    """The figure is drawn, then the text fails: neither replaces its committed file."""
    from llpmodel.coupling.studies import robustness, robustness_doc

    from .test_robustness import test_the_map_is_written_from_runs

    test_the_map_is_written_from_runs(tmp_path)       # made-up runs under tmp_path, a first page
    docs = tmp_path / "docs"
    for page in docs.iterdir():          # the same runs would draw the same bytes: mark the old ones
        page.write_bytes(b"the committed " + page.name.encode())
    before = {p.name: p.read_bytes() for p in docs.iterdir()}

    def broken(*args, **kwargs):
        raise RuntimeError("the text fails")

    monkeypatch.setattr(robustness_doc, "markdown", broken)
    with pytest.raises(RuntimeError, match="the text fails"):
        robustness.main(tmp_path, docs, client=None, full=False)
    assert {p.name: p.read_bytes() for p in docs.iterdir()} == before


#: a run of each study that lasts far longer than the test (a mechanics run of 100,000 cycles; a
#: coupled day at screening fidelity), so a Ctrl-C sent once it is under way finds it running
LONG_SWEEP = f"""[sweep]
base = "{ROOT / "cases" / "mech" / "coordinated.toml"}"
kind = "mech"
cycles = 100000
[grid]
"geometry.mesh_size" = ["3 um"]
"""
ONE_INPUT = """[calibration]
seed = 3
points = [4]
[fidelity]
"mech.geometry.mesh_size" = "3 um"
"mech.solver.threads" = 1
"run.snapshots" = 1
[experiments.wt]
case = "wt"
hours = 24
[inputs.alpha_c]
keys = ["mech.activation.alpha_c"]
range = [1, 5]
unit = "um"
[targets.wt_distance]
experiment = "wt"
output = "distance"
value = 1800
observation = "5 %"
discrepancy = "5 %"
"""
STUDIES = {"sweep": ["sweep", "SPEC", "--out", "OUT"],
           "calibrate": ["calibrate", "SPEC", "--out", "OUT", "--docs", "DOCS"],
           "robustness": ["robustness", "--runs", "OUT", "--docs", "DOCS", "--no-full", "--report-runs", "NONE"]}


@pytest.mark.parametrize("command, group", [("sweep", False), ("sweep", True), ("calibrate", True),
                                            ("robustness", False)],
                         ids=["sweep-pid", "sweep-group", "calibrate-group", "robustness-pid"])
def test_a_study_stopped_by_ctrl_c_says_so_in_one_line(command: str, group: bool, tmp_path: Path) -> None:
    """Issue 36: a Ctrl-C during llp calibrate exited 130 and resumed well, but its stderr carried dask's
    lines (a task "ended with CancelledError", a worker "still alive ... killing", up to 48 lines and
    three tracebacks).  ``group``: the signal goes to the command's whole process group, workers and
    all, as a Ctrl-C at a terminal does; else to the command alone, as ``kill -INT`` does."""
    spec = tmp_path / "study.toml"
    spec.write_text(LONG_SWEEP if command == "sweep" else ONE_INPUT)
    out = tmp_path / "out"
    names = {"SPEC": str(spec), "OUT": str(out), "DOCS": str(tmp_path / "docs"), "NONE": str(tmp_path / "none")}
    env = dict(os.environ, PYTHONPATH=str(ROOT), LLP_CACHE_DIR=str(tmp_path / "cache"))
    proc = subprocess.Popen([sys.executable, "-m", "llpmodel.coupling.cli", *[names.get(a, a) for a in STUDIES[command]],
                             "--workers", "1"], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    try:
        deadline = time.monotonic() + 600
        # the study's first run under way in its worker: its temporary folder
        while not list(out.rglob(".*.partial")) and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.1)
        assert proc.poll() is None and list(out.rglob(".*.partial")), proc.communicate()
        if group:
            os.killpg(proc.pid, signal.SIGINT)
        else:
            proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=120)          # a safety net
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 130, err
    assert err == "llp: stopped by SIGINT; the run in progress was not written\n", err
