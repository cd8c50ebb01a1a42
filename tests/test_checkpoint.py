"""Checkpoint and resume (coupling/run/checkpoint.py): a run stopped after a checkpoint and resumed
ends bit-identical to the run never stopped; a checkpoint of another run is refused in one line."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import meshio
import numpy as np
import pytest

from llpmodel.coupling.run.checkpoint import CheckpointError, Checkpointing, checkpoint_path, describe, load
from llpmodel.coupling.cli import main
from llpmodel.coupling.run.coupledrun import run_coupled
from llpmodel.coupling.cases.mechcase import load_mech_case
from llpmodel.coupling.run.mechrun import run_mech
from llpmodel.coupling.run.output import run_folder
from llpmodel.coupling.cases.runcase import load_run_case

from .conftest import CASES


class Killed(Exception):
    pass


class KillAt:
    """A tracker that stops the run after step ``k`` (as a kill would, but inside the process)."""

    def __init__(self, k: int) -> None:
        self.k = k

    def handle(self, view) -> None:
        if view.k == self.k:
            raise Killed(f"stopped after step {self.k}")

    def finalize(self) -> None:
        pass


def comparable(folder: Path) -> tuple[dict, list]:
    """The summary without its wall time, and every array of the XDMF time series."""
    summary = json.loads((folder / "summary.json").read_text())
    summary.pop("wall_s")
    arrays = []
    with meshio.xdmf.TimeSeriesReader(str(folder / "fields.xdmf")) as reader:
        reader.read_points_cells()
        for k in range(reader.num_steps):
            t, point_data, cell_data = reader.read_data(k)
            arrays.append((t, {n: v for n, v in point_data.items()}, {n: v[0] for n, v in cell_data.items()}))
    return summary, arrays


def assert_same(a: Path, b: Path) -> None:
    (sa, fa), (sb, fb) = comparable(a), comparable(b)
    assert sa == sb
    assert len(fa) == len(fb) > 0
    for (ta, pa, ca), (tb, pb, cb) in zip(fa, fb):
        assert ta == tb and pa.keys() == pb.keys() and ca.keys() == cb.keys()
        assert all(np.array_equal(pa[n], pb[n]) for n in pa)
        assert all(np.array_equal(ca[n], cb[n], equal_nan=True) for n in ca)


@pytest.fixture(scope="module")
def coupled_case(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Six cycles of the coupled wild type meeting every cycle, h = 2 µm, polarised at 90 s
    (a counterfactual time, so that the wave starts before the checkpoint it resumes from)."""
    folder = tmp_path_factory.mktemp("case")
    case = folder / "wt.toml"
    case.write_text((CASES / "run" / "wt.toml").read_text()
                    .replace('chemistry = "wt"', f'chemistry = "{CASES / "wt.toml"}"')
                    .replace('mechanics = "coordinated"', f'mechanics = "{CASES / "mech" / "coordinated.toml"}"')
                    .replace('sync_interval = "600 s"', 'sync_interval = "60 s"\npolarity_time = "90 s"'))
    return case


def test_a_coupled_run_stopped_after_a_checkpoint_resumes_bit_identical(coupled_case: Path,
                                                                        tmp_path: Path) -> None:
    case = load_run_case(coupled_case).with_overrides(hours=0.1, mesh_size=2.0)
    stopped, saved, payload = run_whole_and_stopped(case, tmp_path)
    assert not (stopped / "wt").exists() and [p.name for p in stopped.iterdir()] == [saved.name]
    assert payload["step"] == 4 * case.mech.run.steps_per_cycle and payload["parts"]["chemistry"]["kind"] == "live"
    run_coupled(case, stopped, progress=False, use_cache=False, checkpoint_every=2, resume=True)
    assert not saved.exists()                    # removed once the run folder is in place
    assert_same(tmp_path / "whole" / "wt", stopped / "wt")


def run_whole_and_stopped(case, tmp_path: Path) -> tuple[Path, Path, dict]:
    """``case`` (named wt) run through into tmp_path/whole, and into tmp_path/stopped killed in its
    cycle 5 with checkpoints after cycles 2 and 4: the stopped parent, its checkpoint and the payload."""
    run_coupled(case, tmp_path / "whole", progress=False, use_cache=False)
    stopped = tmp_path / "stopped"
    with pytest.raises(Killed):
        run_coupled(case, stopped, progress=False, use_cache=False, checkpoint_every=2,
                    trackers=[KillAt(5 * case.mech.run.steps_per_cycle)])
    saved = checkpoint_path(stopped, "wt")
    return stopped, saved, load(saved, describe(saved)["key"])


def test_a_mechanics_run_resumes_bit_identical(tmp_path: Path) -> None:
    case = load_mech_case(CASES / "mech" / "uncoordinated.toml").with_overrides(cycles=4, mesh_size=2.0)
    run_mech(case, tmp_path / "whole", progress=False)
    with pytest.raises(Killed):
        # in the third cycle: the checkpoint of cycle 2 holds a whole cycle of states (the predictor's)
        run_mech(case, tmp_path / "stopped", progress=False, checkpoint_every=1,
                 trackers=[KillAt(2 * case.run.steps_per_cycle + 5)])
    run_mech(case, tmp_path / "stopped", progress=False, checkpoint_every=1, resume=True)
    assert_same(tmp_path / "whole" / case.name, tmp_path / "stopped" / case.name)


def test_resume_without_a_checkpoint_starts_from_the_beginning(tmp_path: Path) -> None:
    case = load_mech_case(CASES / "mech" / "coordinated.toml").with_overrides(cycles=1, mesh_size=3.0)
    run_mech(case, tmp_path / "plain", progress=False)
    run_mech(case, tmp_path / "resumed", progress=False, resume=True)
    assert_same(tmp_path / "plain" / case.name, tmp_path / "resumed" / case.name)


def test_a_checkpoint_of_another_run_is_refused_in_one_line(tmp_path: Path, capsys) -> None:
    args = ["mech", "coordinated", "--cycles", "3", "--mesh-size", "3", "--no-progress", "--out", str(tmp_path),
            "--checkpoint-every", "1"]
    case = load_mech_case(CASES / "mech" / "coordinated.toml").with_overrides(cycles=3, mesh_size=3.0)
    with pytest.raises(Killed):
        run_mech(case, tmp_path, progress=False, checkpoint_every=1, trackers=[KillAt(2 * case.run.steps_per_cycle + 5)])
    saved = checkpoint_path(tmp_path, "coordinated")
    assert saved.exists()
    # another configuration (2 cycles, not 3) must not continue this checkpoint
    before = saved.read_bytes()
    assert main([*args[:3], "2", *args[4:], "--resume"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "another configuration or code version" in err and str(saved) in err
    assert "remove it to start anew" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == [saved.name]        # no run folder, nothing else
    assert saved.read_bytes() == before
    saved.write_bytes(b"not a checkpoint")
    assert main([*args, "--resume"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "not a readable checkpoint" in err


def test_a_killed_process_resumes_bit_identical(tmp_path: Path) -> None:
    """The real thing: ``llp mech`` killed with SIGKILL after its second checkpoint, then --resume."""
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[1]))
    args = [sys.executable, "-m", "llpmodel.coupling.cli", "mech", "coordinated", "--cycles", "12", "--mesh-size", "3",
            "--no-progress", "--checkpoint-every", "1"]
    assert subprocess.run([*args, "--out", str(tmp_path / "whole")], env=env, capture_output=True).returncode == 0
    saved = checkpoint_path(tmp_path / "killed", "coordinated")
    proc = subprocess.Popen([*args, "--out", str(tmp_path / "killed")], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    step = 0
    while step < 40 and proc.poll() is None:
        time.sleep(0.05)
        if saved.exists():
            try:
                step = describe(saved)["step"]            # the header, checked against the whole payload
            except CheckpointError:
                pytest.fail("a checkpoint was readable only in part")
    assert proc.poll() is None, "the run ended before it could be killed"
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert not (tmp_path / "killed" / "coordinated").exists()
    orphans = list((tmp_path / "killed").glob(".coordinated.*.partial"))
    assert len(orphans) == 1           # what SIGKILL leaves: the next run of this target removes it
    assert subprocess.run([*args, "--out", str(tmp_path / "killed"), "--resume"], env=env,
                          capture_output=True).returncode == 0
    assert_same(tmp_path / "whole" / "coordinated", tmp_path / "killed" / "coordinated")
    assert sorted(p.name for p in (tmp_path / "killed").iterdir()) == ["coordinated"]


def test_a_run_removes_the_temporaries_that_killed_runs_of_its_target_left(tmp_path: Path) -> None:
    """SIGKILL in the middle of a checkpoint's write or of a run leaves a temporary named after the
    host and process; the next run of the same target removes those of dead processes only."""
    gone = subprocess.Popen([sys.executable, "-c", "pass"])
    gone.wait()
    host = socket.gethostname()
    saved = checkpoint_path(tmp_path, "coordinated")
    dead_file = tmp_path / f".{saved.name}.{host}-{gone.pid}.x1.tmp"
    live_file = tmp_path / f".{saved.name}.{host}-{os.getpid()}.x2.tmp"
    other_host = tmp_path / f".{saved.name}.elsewhere-{gone.pid}.x3.tmp"
    dead_folder = tmp_path / f".coordinated.{host}-{gone.pid}.x4.partial"
    for f in (dead_file, live_file, other_host):
        f.write_bytes(b"torn")
    dead_folder.mkdir()
    Checkpointing(saved).tracker("key", {}, 16, 32, 0)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([live_file.name, other_host.name, dead_folder.name])
    with run_folder(tmp_path / "coordinated") as folder:
        assert folder.name.startswith(f".coordinated.{host}-{os.getpid()}.")
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([live_file.name, other_host.name, "coordinated"])
