"""Faults a new user meets, each ending in one line: a bad --out, Ctrl-C and SIGTERM, a rerun over a
complete run, a step the mechanics cannot take."""

from __future__ import annotations

import errno
import json
import os
import signal
import socket
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import meshio
import pytest

from llpmodel.coupling.cli import COMMANDS, main
from llpmodel.coupling.run.output import run_folder

from .conftest import CASES

ROOT = Path(__file__).resolve().parents[1]
#: the configuration the failure paths below were found with (the cases' then): 16 steps per cycle,
#: the wave predictor and the ECM rate's BDF2
AS_FOUND = [("steps_per_cycle = 10", "steps_per_cycle = 16"), ('predictor = "cycle"', 'predictor = "wave"'),
            ('ecm_rate = "bdf4"', 'ecm_rate = "bdf2"')]


def as_found(text: str) -> str:
    """A case file's text at :data:`AS_FOUND`."""
    for old, new in AS_FOUND:
        assert old in text, old
        text = text.replace(old, new)
    return text


FAST_MECH = ["mech", "coordinated", "--cycles", "1", "--mesh-size", "3", "--no-progress"]


@pytest.mark.parametrize("command", [FAST_MECH, ["run", "--hours", "0.2", "--no-progress"],
                                     ["chem", "--hours", "0.1", "--no-progress"]])
def test_an_out_that_is_a_file_is_refused_before_any_work(command: list[str], tmp_path: Path, capsys,
                                                          monkeypatch) -> None:
    import llpmodel.coupling.api as api
    import llpmodel.coupling.llp.mesh as mesh

    # refused before meshing or solving: neither is ever reached
    for module, name in ((api, "run"), (mesh, "_upper_half"), (mesh, "_upper_half_in_child")):
        monkeypatch.setattr(module, name, lambda *a, _n=name, **k: pytest.fail(f"{_n} was reached"))
    blocker = tmp_path / "taken"
    blocker.write_text("")
    for out, why in ((blocker, "exists and is not a folder"), (blocker / "runs", "cannot be created")):
        assert main([*command, "--out", str(out)]) == 2
        err = capsys.readouterr().err.strip()
        assert err.startswith("llp: error: --out: ") and why in err and "\n" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["taken"]


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into any folder")
def test_an_unwritable_out_is_refused(tmp_path: Path, capsys) -> None:
    locked = tmp_path / "locked"
    locked.mkdir(mode=0o500)
    assert main([*FAST_MECH, "--out", str(locked)]) == 2
    assert "is not writable" in capsys.readouterr().err


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_an_interrupted_run_says_so_in_one_line_and_leaves_nothing(sig: signal.Signals, tmp_path: Path) -> None:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.Popen([sys.executable, "-m", "llpmodel.coupling.cli", "mech", "coordinated", "--cycles", "200",
                             "--mesh-size", "3", "--no-progress", "--out", str(tmp_path), "--checkpoint-every", "1"],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    saved = tmp_path / "coordinated.checkpoint"
    deadline = time.monotonic() + 120
    while not saved.exists() and time.monotonic() < deadline:     # the first checkpoint: in the step loop
        time.sleep(0.1)
    assert proc.poll() is None
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert err.strip().count("\n") == 0 and f"stopped by {sig.name}" in err and "Traceback" not in err
    assert [p.name for p in tmp_path.iterdir()] == [saved.name]   # no folder, no partial; the checkpoint kept


def test_an_interrupt_wrapped_by_a_compiled_call_is_still_a_stop(monkeypatch, tmp_path: Path, capsys) -> None:
    """The CI's SIGTERM once landed while numba's dispatcher was calling back into Python: the
    handler's KeyboardInterrupt reached ``main`` as the cause of a SystemError."""
    def interrupted(_args) -> int:
        try:
            raise KeyboardInterrupt("SIGTERM")
        except KeyboardInterrupt as stop:
            raise SystemError("CPUDispatcher(<function _balance_parts>) returned a result with an exception set") \
                from stop

    def broken(_args) -> int:
        raise SystemError("a SystemError of its own")

    monkeypatch.setitem(COMMANDS, "mech", interrupted)
    assert main([*FAST_MECH, "--out", str(tmp_path)]) == 130
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "stopped by SIGTERM" in err
    monkeypatch.setitem(COMMANDS, "mech", broken)
    with pytest.raises(SystemError, match="of its own"):
        main([*FAST_MECH, "--out", str(tmp_path)])


def test_a_rerun_over_a_complete_run_says_it_replaces_it(tmp_path: Path) -> None:
    target = tmp_path / "wt"
    with run_folder(target) as folder:
        (folder / "summary.json").write_text("{}")
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    out = subprocess.run([sys.executable, "-c", "from pathlib import Path; from llpmodel.coupling.run.output import run_folder\n"
                          f"with run_folder(Path({str(target)!r})) as f: (f / 'new').write_text('')"],
                         env=env, capture_output=True, text=True)
    assert out.returncode == 0
    assert out.stderr.strip() == f"llp: {target} holds an earlier run: it is replaced when this one is complete"
    assert sorted(p.name for p in target.iterdir()) == ["new"]


def test_a_step_the_mechanics_cannot_take_fails_in_one_line_and_keeps_what_was_computed(
        tmp_path: Path, capsys) -> None:
    """A Newton tolerance of 1.5 µm (the loader takes any positive length), seed 1: at step 14
    the corrections invert a triangle, from the last state too and in 8 sub-steps (the
    double-precision factor, whose iterates this path was found with)."""
    case = tmp_path / "loose.toml"
    case.write_text(as_found((CASES / "mech" / "coordinated.toml").read_text())
                    .replace('du_tol = "1e-2 um"', 'du_tol = "1.5 um"').replace("seed = 0", "seed = 1", 1)
                    .replace("residual_tol = 0.01", "residual_tol = 0")          # the rule it was found under
                    .replace('factor = "single"', 'factor = "double"'))
    assert main(["mech", str(case), "--cycles", "1", "--mesh-size", "3", "--no-progress",
                 "--out", str(tmp_path / "out")]) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith("llp: error: loose: step 14: 1 triangles inverted from the last state; also in 8 steps "
                          "of 0.469 s") and "\n" not in err
    assert "(t = 52 s = 0.01 h)" in err and "status failed" in err
    summary = json.loads((tmp_path / "out" / "loose" / "summary.json").read_text())
    assert summary["status"] == "failed" and summary["error"] in err
    assert summary["t_s"] == [3.75 * k for k in range(14)]
    # its fields: t = 0 and the 8 of its 10 snapshots (steps 2, 3, 5, 6, 8, 10, 11, 13) taken before
    # step 14, and the file says it is a failed run's, as its summary does
    fields = tmp_path / "out" / "loose" / "fields.xdmf"
    with meshio.xdmf.TimeSeriesReader(str(fields)) as reader:
        reader.read_points_cells()
        times = [reader.read_data(k)[0] for k in range(reader.num_steps)]
    assert times == [3.75 * k for k in (0, 2, 3, 5, 6, 8, 10, 11, 13)]
    info = {i.get("Name"): i.get("Value") for i in ET.parse(fields).getroot().iter("Information")}
    assert info == {"status": "failed", "error": summary["error"]}


def test_a_step_newton_cannot_take_whole_is_taken_in_halves(tmp_path: Path) -> None:
    """A nearly incompressible solid (nu_se = 0.499, within the loader's bound): on P1 triangles
    neither Newton nor full Newton takes the first 3.75-s step from rest; its halves go through."""
    case = tmp_path / "stiff.toml"
    case.write_text(as_found((CASES / "mech" / "coordinated.toml").read_text()).replace("nu_se = 0.3", "nu_se = 0.499"))
    assert main(["mech", str(case), "--cycles", "1", "--mesh-size", "3", "--no-progress",
                 "--out", str(tmp_path / "out")]) == 0
    summary = json.loads((tmp_path / "out" / "stiff" / "summary.json").read_text())
    assert summary["status"] == "complete" and summary["t_s"] == [3.75 * k for k in range(17)]
    assert summary["newton"]["retries"] >= 1 and summary["newton"]["residual_max"] < 0.04     # healthy


@pytest.mark.parametrize("change, cycles", [
    # a Newton tolerance of 1 µm that happens to get through (seed 0): its steps stop on small
    # corrections far from equilibrium (the double-precision factor, whose iterates it was found with;
    # residual_tol 0, the rule before issue 37, under which a small correction alone ended Newton)
    ([('du_tol = "1e-2 um"', 'du_tol = "1 um"'), ("residual_tol = 0.01", "residual_tol = 0"),
      ('factor = "single"', 'factor = "double"')], 3),
    # a solid of no stiffness (the loader takes any positive modulus): the residual is relative to E_se
    ([('E_se = "1e4 Pa"', 'E_se = "1e-6 Pa"'), ("residual_tol = 0.01", "residual_tol = 0")], 1)])
def test_a_run_that_leaves_equilibrium_fails_there(change, cycles: int, tmp_path: Path, capsys) -> None:
    """An accepted state whose audited residual (once a cycle) passes the suspect bound is not a
    result: the run ends failed at that step (exit 1, ``status: failed``), the series before it kept."""
    from llpmodel.coupling.run.coupled import SUSPECT_RESIDUAL

    text = as_found((CASES / "mech" / "coordinated.toml").read_text())
    for old, new in change:
        assert old in text, old
        text = text.replace(old, new)
    case = tmp_path / "loose.toml"
    case.write_text(text)
    assert main(["mech", str(case), "--cycles", str(cycles), "--mesh-size", "3", "--no-progress",
                 "--out", str(tmp_path / "out")]) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith("llp: error: loose: step ") and "\n" not in err, err
    assert "the accepted state is far from equilibrium (relative residual " in err and "status failed" in err
    summary = json.loads((tmp_path / "out" / "loose" / "summary.json").read_text())
    assert summary["status"] == "failed" and summary["error"] in err
    step = int(err.split("step ")[1].split(":")[0])
    assert step % 16 == 0 and summary["t_s"] == [3.75 * k for k in range(step)]     # audited at cycle ends
    assert summary["newton"]["residual_max"] is None or summary["newton"]["residual_max"] <= SUSPECT_RESIDUAL


@pytest.mark.parametrize("argv", [["run", "--hours", "1e9"], ["chem", "--hours", "1e9"],
                                  ["mech", "--cycles", "1000000000000"]])
def test_a_run_too_long_for_its_series_is_refused_up_front(argv: list[str], tmp_path: Path, capsys) -> None:
    """``--hours 1e9`` allocated 44.7 GiB and ended in a traceback with an empty --out."""
    out = tmp_path / "out"
    assert main([*argv, "--out", str(out), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"llp: error: {argv[1]}: ") and err.count("\n") == 1, err
    assert "past the limit of 10,000,000 (LLP_MAX_STEPS" in err and not out.exists()


@pytest.mark.parametrize("kind, text, key", [
    ("chem", ("duration = \"24 h\"", "duration = \"1e9 h\""), "run.duration"),
    ("run", ("duration = \"24 h\"", "duration = \"1e9 h\""), "run.duration"),
    ("run", ("snapshots = 8", "snapshots = 100000"), "run.snapshots"),
    ("mech", ("cycles = 10\n", "cycles = 1000000000000\n"), "run.cycles"),
    ("mech", ("snapshots = 10\n", "snapshots = 100000\n"), "run.snapshots")])
def test_a_case_file_too_long_for_its_series_is_refused_on_load(kind: str, text, key: str, tmp_path: Path) -> None:
    from llpmodel.coupling.cases.case import CaseError, load_case
    from llpmodel.coupling.cases.mechcase import load_mech_case
    from llpmodel.coupling.cases.runcase import load_run_case

    source = {"chem": CASES / "wt.toml", "run": CASES / "run" / "wt.toml", "mech": CASES / "mech" / "coordinated.toml"}
    body = source[kind].read_text()
    assert text[0] in body, text[0]
    path = tmp_path / "long.toml"
    path.write_text(body.replace(text[0], text[1]))
    load = {"chem": load_case, "run": lambda p: load_run_case(p, cases_dir=CASES), "mech": load_mech_case}[kind]
    with pytest.raises(CaseError, match=f"{key} = .*past the limit of .*(LLP_MAX_STEPS|LLP_MAX_SNAPSHOTS)"):
        load(path)


def test_the_step_limit_is_a_setting(monkeypatch) -> None:
    from llpmodel.coupling.cases.case import CaseError
    from llpmodel.coupling.cases.mechcase import load_mech_case

    case = load_mech_case(CASES / "mech" / "coordinated.toml")        # 10 steps per cycle
    monkeypatch.setenv("LLP_MAX_STEPS", "100")
    assert case.with_overrides(cycles=10).run.cycles == 10
    with pytest.raises(CaseError, match=r"--cycles: 11: 110 mechanics steps, past the limit of 100 \(LLP_MAX_STEPS"):
        case.with_overrides(cycles=11)
    monkeypatch.setenv("LLP_MAX_STEPS", "1e2")                # one reader for every limit: "1e2" is 100
    assert case.with_overrides(cycles=10).run.cycles == 10
    with pytest.raises(CaseError, match=r"past the limit of 100 \(LLP_MAX_STEPS"):
        case.with_overrides(cycles=11)
    for bad in ("many", "0", "2.5", "inf", " "):
        monkeypatch.setenv("LLP_MAX_STEPS", bad)
        with pytest.raises(CaseError, match=rf"\$LLP_MAX_STEPS = '{bad}': must be a whole number >= 1"):
            case.with_overrides(cycles=1)


@pytest.mark.parametrize("argv", [["run", "--hour", "0.5"], ["mech", "--cycle", "1"], ["report", "--leader", "3"],
                                  ["sweep", "s.toml", "--work", "1"]])
def test_an_abbreviated_flag_is_refused(argv: list[str], tmp_path: Path, capsys) -> None:
    """``--hour 0.5`` was taken as ``--hours`` and started a real run into ./runs."""
    with pytest.raises(SystemExit) as stop:
        main([*argv, "--out" if argv[0] != "report" else "--runs", str(tmp_path / "out")])
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("llp: error: unrecognized arguments: ") and argv[-2] in err and err.count("\n") == 1
    assert not (tmp_path / "out").exists()


SHIPPED = {"chem": CASES / "wt.toml", "mech": CASES / "mech" / "coordinated.toml", "run": CASES / "run" / "wt.toml",
           "sweep": CASES / "sweeps" / "wt_ecm_alpha.toml"}


@pytest.mark.parametrize("owner", SHIPPED)
@pytest.mark.parametrize("command", SHIPPED)
def test_a_case_given_to_another_command_names_the_command_that_takes_it(owner: str, command: str, tmp_path: Path,
                                                                         capsys) -> None:
    """``llp run`` given a mechanics case said "unknown section"; every other pairing likewise."""
    if owner == command:
        return
    out = tmp_path / "out"
    assert main([command, str(SHIPPED[owner]), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err == (f"llp: error: {SHIPPED[owner]}: a {'sweep file' if owner == 'sweep' else 'case'} of llp {owner}, "
                   f"not of llp {command}: run it with llp {owner} {SHIPPED[owner]}\n")
    assert not out.exists()


@pytest.mark.parametrize("mask", [0o022, 0o002, 0o077])
def test_run_folders_checkpoints_and_caches_follow_the_umask(mask: int, tmp_path: Path) -> None:
    """tempfile made them 0700 and 0600 whatever the umask: no colleague on a shared cluster could read them."""
    import numpy as np

    from llpmodel.coupling.run import checkpoint
    from llpmodel.coupling.run.chemsource import Recording

    previous = os.umask(mask)
    try:
        with run_folder(tmp_path / "run") as folder:
            (folder / "summary.json").write_text("{}")
        checkpoint.write(tmp_path / "c.checkpoint", {"format": checkpoint.FORMAT, "key": "k", "case": "c",
                                                     "step": 0, "t_s": 0.0, "parts": {}})
        Recording(np.zeros(1), np.zeros((1, 1, 1)), np.zeros(1), np.zeros((1, 1, 1)), {}, {}).save(tmp_path / "r.npz")
    finally:
        os.umask(previous)
    assert (tmp_path / "run").stat().st_mode & 0o777 == 0o777 & ~mask
    assert (tmp_path / "run" / "summary.json").stat().st_mode & 0o777 == 0o666 & ~mask
    for name in ("c.checkpoint", "r.npz"):
        assert (tmp_path / name).stat().st_mode & 0o777 == 0o666 & ~mask, name


@pytest.mark.parametrize("command, first, second", [
    ("run", "wt", str(CASES / "sdf1" / "wt.toml")),          # two shipped cases of one name
    ("run", "wt", "wt"),
    ("chem", "wt", str(CASES / "wt.toml"))])
def test_two_cases_of_one_name_are_refused_naming_both_files(command: str, first: str, second: str, tmp_path: Path,
                                                             monkeypatch, capsys) -> None:
    """Both ran into ``<out>/wt``: the second replaced the first (exit 0, one "replaced" line)."""
    import llpmodel.coupling.api as llp

    def no_run(*_args, **_kwargs):
        raise AssertionError("a run started")

    monkeypatch.setattr(llp, "run", no_run)                    # refused before any run
    out = tmp_path / "out"
    assert main([command, first, second, "--hours", "0.5", "--no-progress", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    files = llp.case_paths([first], command)[0], llp.case_paths([second], command)[0]
    assert err == (f"llp: error: {files[0]} and {files[1]}: two cases named wt, whose runs would write one "
                   "folder <out>/wt: rename one, or run them into two output folders\n")
    assert not out.exists()
    with pytest.raises(llp.CaseError, match="two cases named wt"):
        llp.case_paths([first, second], command)


#: a process that holds the claim on ``<out>/<name>`` (argv 1, 2) until its stdin closes, and says when
HOLDER = ("import sys; from pathlib import Path; from llpmodel.coupling.files import claim\n"
          "with claim(Path(sys.argv[1]) / sys.argv[2]):\n    print('held', flush=True); sys.stdin.read()")


@pytest.mark.parametrize("command", [FAST_MECH, ["run", "wt", "--hours", "0.5", "--no-progress"],
                                     ["chem", "wt", "--hours", "0.1", "--no-progress"]])
def test_a_run_folder_another_process_holds_is_refused_in_one_line(command: list[str], tmp_path: Path,
                                                                    capsys) -> None:
    name = command[1]
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    holder = subprocess.Popen([sys.executable, "-c", HOLDER, str(tmp_path), name], env=env, text=True,
                              stdin=subprocess.PIPE, stdout=subprocess.PIPE)
    try:
        assert holder.stdout.readline() == "held\n"            # the claim is taken
        before = sorted(p.name for p in tmp_path.iterdir())
        assert main([*command, "--out", str(tmp_path)]) == 2
        err = capsys.readouterr().err
        assert err == (f"llp: error: {tmp_path / name} is being written by another run (pid {holder.pid} on "
                       f"{socket.gethostname()}); wait for it to end, or write this run elsewhere\n")
        assert sorted(p.name for p in tmp_path.iterdir()) == before == [f".{name}.lock"]   # nothing touched
    finally:
        holder.kill()          # SIGKILL: no exit handler runs, the kernel alone ends the claim
        holder.wait()
    from llpmodel.coupling.files import claim

    with claim(tmp_path / name):                             # a killed holder leaves no claim in the way
        pass
    assert not any(tmp_path.iterdir())


#: a mechanics run of three cycles, checkpointed every cycle, that holds after its first checkpoint
#: (its own sign) until the file ``go`` (argv 2) appears
HELD_RUN = """
import sys, time
from pathlib import Path
import llpmodel.coupling.api as llp
from llpmodel.coupling.run.mechrun import run_mech

out, go = Path(sys.argv[1]), Path(sys.argv[2])

case = llp.configure(llp.load("coordinated", kind="mech"), cycles=3, mesh_size=3)

class Hold:
    def handle(self, view):
        deadline = time.monotonic() + 600
        while view.k == case.run.steps_per_cycle and not go.exists() and time.monotonic() < deadline:
            time.sleep(0.05)

    def finalize(self):
        pass

print(run_mech(case, out, progress=False, checkpoint_every=1, trackers=[Hold()]).folder)
"""


def test_a_second_run_into_a_folder_being_written_refuses_and_the_first_completes(tmp_path: Path) -> None:
    """Two identical runs into one --out shared one checkpoint file and one folder; the second now
    refuses at once, touching nothing, and the first ends as if alone."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    go = tmp_path / "go"
    out = tmp_path / "out"
    first = subprocess.Popen([sys.executable, "-c", HELD_RUN, str(out), str(go)], env=env, text=True,
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        checkpoint = out / "coordinated.checkpoint"
        deadline = time.monotonic() + 300
        while not checkpoint.exists() and first.poll() is None and time.monotonic() < deadline:
            time.sleep(0.1)                      # the first's own sign: its first checkpoint, in the step loop
        assert checkpoint.exists(), first.stderr.read() if first.poll() is not None else "no checkpoint"
        before = {p.name: p.stat().st_mtime_ns for p in out.iterdir()}
        second = subprocess.run([sys.executable, "-m", "llpmodel.coupling.cli", "mech", "coordinated", "--cycles",
                                 "3", "--mesh-size", "3", "--no-progress", "--checkpoint-every", "1", "--resume",
                                 "--out", str(out)],
                                env=env, capture_output=True, text=True, timeout=300)
        assert second.returncode == 2 and second.stdout == ""
        assert second.stderr == (f"llp: error: {out / 'coordinated'} is being written by another run "
                                 f"(pid {first.pid} on {socket.gethostname()}); wait for it to end, "
                                 "or write this run elsewhere\n")
        assert {p.name: p.stat().st_mtime_ns for p in out.iterdir()} == before       # nothing touched
        go.touch()
        stdout, stderr = first.communicate(timeout=300)
    finally:
        first.kill()
        first.wait()
    assert first.returncode == 0, stderr
    assert stdout.strip() == str(out / "coordinated")
    assert sorted(p.name for p in out.iterdir()) == ["coordinated"]        # checkpoint and claim gone
    assert json.loads((out / "coordinated" / "summary.json").read_text())["cycles"] == 3


def no_space(*_args, **_kwargs):
    """A write to a full disk, as the system reports it on a file already open (no file named)."""
    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


def leftovers(folder: Path) -> list[str]:
    """What a run left in ``folder``: temporaries, claims, folders, files (recursively)."""
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*")) if folder.exists() else []


@pytest.mark.parametrize("site", ["figure", "fields", "checkpoint"])
def test_a_full_disk_under_a_run_is_one_line_and_leaves_nothing(site: str, monkeypatch, tmp_path: Path,
                                                                  capsys) -> None:
    """A 3 MB tmpfs as --out ended llp mech and llp run in an ``OSError: [Errno 28]`` traceback. The write
    sites of a run folder: its figures, its fields (HDF5, through h5py) and its checkpoints."""
    import llpmodel.coupling.figures.mech as figures_mech
    import llpmodel.coupling.run.steptrackers as steptrackers

    out = tmp_path / "out"
    saved = out / "coordinated.checkpoint"
    # the figures and fields are written at the end, after the checkpoint of cycle 1: kept for --resume
    where, kept = (saved, "") if site == "checkpoint" else (out / "coordinated", f"; {saved} keeps its last checkpoint")
    if site == "figure":
        monkeypatch.setattr(figures_mech, "bow_png", no_space)
    elif site == "fields":
        monkeypatch.setattr(steptrackers, "open_time_series", no_space)
    else:
        monkeypatch.setattr(os, "fsync", no_space)
    assert main([*FAST_MECH, "--checkpoint-every", "1", "--cycles", "2", "--out", str(out)]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err == f"llp: error: {where}: No space left on device (ENOSPC); the run was not written{kept}\n"
    # no .partial folder, no checkpoint temporary, no claim
    assert leftovers(out) == ([] if site == "checkpoint" else [saved.name])


#: the command in a process whose files may not pass ``limit`` bytes (RLIMIT_FSIZE): a write past it
#: fails with EFBIG, as a full disk fails with ENOSPC, and needs no root to set up
LIMITED = ("import resource, runpy, sys; limit = int(sys.argv[1]); "
           "resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit)); sys.argv = ['llp', *sys.argv[2:]]; "
           "runpy.run_module('llpmodel.coupling.launch', run_name='__main__')")


@pytest.mark.parametrize("command, limit", [(["chem", "wt", "--hours", "4"], 500_000),
                                            (["mech", "--cycles", "2"], 4_000_000)], ids=["chem", "mech"])
def test_fields_that_meet_a_full_disk_are_one_line_and_no_crash(command: list[str], limit: int,
                                                               tmp_path: Path) -> None:
    """A real write failure under HDF5 (the run's fields.h5, its largest file, passes the limit): on a
    3 MB tmpfs, llp chem printed dozens of HDF5 "Exception ignored" tracebacks as it computed on, then
    its one line, then died of a segfault in libhdf5; llp mech and run ended in an h5py traceback.
    ``chem`` writes its fields as it goes, ``mech`` (and ``run``, the same writer) at the end."""
    out = tmp_path / "out"
    ran = subprocess.run([sys.executable, "-c", LIMITED, str(limit), *command, "--out", str(out), "--no-progress"],
                         env=dict(os.environ, LLP_CACHE_DIR=str(tmp_path / "cache")), capture_output=True, text=True)
    name = "wt" if command[0] == "chem" else "coordinated"
    assert (ran.returncode, ran.stderr) == (2, f"llp: error: {out / name}: File too large (EFBIG); the run was "
                                               "not written\n")
    assert leftovers(out) == []


def test_a_full_disk_under_a_page_or_the_comparison_is_one_line(monkeypatch, tmp_path: Path, capsys) -> None:
    """A study's page (replaced_together) and llp chem's comparison figure: their temporaries removed."""
    import llpmodel.coupling.figures.chem as figures_chem
    from llpmodel.coupling.files import WriteError
    from llpmodel.coupling.run.output import replaced_together

    page = tmp_path / "docs" / "page.md"
    with pytest.raises(WriteError) as refused:
        with replaced_together(page) as (tmp,):
            tmp.write_text("half")
            no_space()
    assert str(refused.value) == (f"{page}: No space left on device (ENOSPC); it was not written, and what it "
                                  "would replace is as it was")
    assert refused.value.errno == errno.ENOSPC and leftovers(tmp_path) == ["docs"]

    def half_written(path: Path, *_args) -> None:
        path.write_text("half")
        no_space()

    monkeypatch.setattr(figures_chem, "comparison_png", half_written)
    out = tmp_path / "out"
    assert main(["chem", "wt", "apc", "--hours", "0.1", "--mesh-size", "5", "--no-progress", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err == (f"llp: error: {out / 'comparison-chem.png'}: No space left on device (ENOSPC); the comparison "
                   "was not written; the runs' folders are\n")
    assert sorted(p.name for p in out.iterdir()) == ["apc", "wt"]


def test_a_cache_that_cannot_be_written_costs_the_run_nothing(monkeypatch, tmp_path: Path, capsys) -> None:
    """A full disk under LLP_CACHE_DIR ended the run in a traceback after its meshing or its day's
    chemistry.  A cache only saves time: each entry not written is one line, and the run completes."""
    import numpy as np

    cache = tmp_path / "cache"
    monkeypatch.setenv("LLP_CACHE_DIR", str(cache))
    savez = np.savez

    def full_under_the_cache(file, *args, **kwargs):
        if str(getattr(file, "name", file)).startswith(str(cache)):
            no_space()
        return savez(file, *args, **kwargs)

    monkeypatch.setattr(np, "savez", full_under_the_cache)
    case = tmp_path / "wt.toml"       # the shipped wild type, meeting every cycle so that 3 cycles are whole
    case.write_text((CASES / "run" / "wt.toml").read_text()
                    .replace('chemistry = "wt"', f'chemistry = "{CASES / "wt.toml"}"')
                    .replace('mechanics = "coordinated"', f'mechanics = "{CASES / "mech" / "coordinated.toml"}"')
                    .replace('sync_interval = "600 s"', 'sync_interval = "60 s"'))
    out = tmp_path / "out"
    assert main(["run", str(case), "--hours", "0.05", "--mesh-size", "2", "--no-progress", "--out", str(out)]) == 0
    lines = capsys.readouterr().err.splitlines()
    entries = [line.split(": ")[1] for line in lines]
    assert lines == [f"llp: {entry}: not cached: No space left on device (ENOSPC); the run goes on without it"
                     for entry in entries]
    assert [Path(e).parent for e in entries] == [cache, cache, cache / "chemistry"]    # two meshes, the chemistry
    assert leftovers(cache) == ["chemistry"]                                           # no temporary left
    assert json.loads((out / "wt" / "summary.json").read_text())["status"] == "complete"


@pytest.mark.parametrize("command", [FAST_MECH, ["run", "--hours", "0.5", "--no-progress"],
                                     ["chem", "--hours", "0.1", "--no-progress"]])
def test_an_unusable_cache_setting_is_refused_before_any_work(command: list[str], monkeypatch, tmp_path: Path,
                                                               capsys) -> None:
    """An LLP_CACHE_DIR that is a file, lies under one, or holds a file where the chemistry's folder goes
    ended in a FileExistsError or NotADirectoryError traceback after the meshing or the day's chemistry."""
    import llpmodel.coupling.api as llp

    def no_run(*_args, **_kwargs):
        raise AssertionError("a run started")

    monkeypatch.setattr(llp, "run", no_run)
    blocker = tmp_path / "taken"
    blocker.write_text("")
    cache = tmp_path / "cache"
    cache.mkdir()
    (cache / "chemistry").write_text("")
    out = tmp_path / "out"
    for setting, why in ((blocker, f"{blocker} exists and is not a folder"),
                         (blocker / "cache", f"{blocker / 'cache'} cannot be created ({blocker} is not a writable "
                                             "folder)"),
                         (cache, f"{cache / 'chemistry'} exists and is not a folder")):
        monkeypatch.setenv("LLP_CACHE_DIR", str(setting))
        assert main([*command, "--out", str(out)]) == 2
        assert capsys.readouterr().err == (f"llp: error: LLP_CACHE_DIR = {setting}: {why}; set LLP_CACHE_DIR to a "
                                           "folder llp can write\n")
    assert not out.exists()


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into any folder")
def test_a_read_only_cache_is_refused_by_the_api_before_any_work(monkeypatch, tmp_path: Path) -> None:
    import llpmodel.coupling.api as llp

    locked = tmp_path / "locked"
    locked.mkdir(mode=0o500)
    monkeypatch.setenv("LLP_CACHE_DIR", str(locked))
    case = llp.load("coordinated", kind="mech")
    with pytest.raises(llp.CaseError, match=f"^LLP_CACHE_DIR = {locked}: {locked} is not writable; "):
        llp.run(case, cycles=1, out=tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_an_unusable_cache_is_refused_by_the_api_before_any_work(monkeypatch, tmp_path: Path) -> None:
    import llpmodel.coupling.api as llp

    blocker = tmp_path / "taken"
    blocker.write_text("")
    monkeypatch.setenv("LLP_CACHE_DIR", str(blocker))
    with pytest.raises(llp.CaseError, match=f"^LLP_CACHE_DIR = {blocker}: {blocker} exists and is not a folder; "):
        llp.run(llp.load("coordinated", kind="mech"), cycles=1)
