"""Run folders and run reuse (coupling/run/output.py): what is written where, what replaces what, and
when a run already made is reused.  Each test builds its folders by hand in ``tmp_path``."""

from __future__ import annotations

import ast
import errno
import fcntl
import hashlib
import json
import os
import socket
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from llpmodel.coupling import files
from llpmodel.coupling.files import WriteError, owned_prefix, remove_orphans
from llpmodel.coupling.run import output
from llpmodel.coupling.run.output import (PACKAGES, NamedWrites, RunFailed, claimed, close_time_series, code_digest,
                                             complete_run, failure_line, open_run, open_time_series, raise_if_failed,
                                             replaced_together, run_folder, source_version, versions,
                                             without_sources, write_json)


def test_the_source_version_hashes_each_file_once_as_its_syntax_tree(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setattr(output, "ROOT", tmp_path)
    (tmp_path / "a.py").write_text("x = 1\n")
    (tmp_path / "b.py").write_text("y = 2\n")
    (tmp_path / "c.txt").write_text("not matched\n")
    digests = sorted(hashlib.sha256(ast.dump(ast.parse(text)).encode()).hexdigest() for text in ("x = 1", "y = 2"))
    expected = hashlib.sha256("".join(digests).encode()).hexdigest()[:16]
    assert source_version(("*.py",)) == expected
    assert source_version(("b.py", "*.py", "a.py")) == expected                 # each file once, in no order
    (tmp_path / "c.txt").write_text("changed, not matched\n")
    assert source_version(("*.py",)) == expected
    (tmp_path / "sub").mkdir()
    (tmp_path / "b.py").rename(tmp_path / "sub" / "d.py")                       # same code, another place
    assert source_version(("*.py", "sub/*.py")) == expected
    assert source_version(("*.py",)) != expected                                # a file fewer
    (tmp_path / "a.py").write_text("x = 2\n")
    assert source_version(("*.py", "sub/*.py")) != expected


def test_a_moved_module_and_its_rewritten_imports_keep_the_code_digest() -> None:
    before = ('"""Doc."""\nimport numpy.linalg as la\nfrom coupling.mesh import LLPMesh\n'
              'from . import units\n\n\nclass A:\n    """Doc."""\n    x = 1  # why\n\n\n'
              'def f(a):\n    """Doc."""\n    return LLPMesh(a)\n\n\nasync def g():\n    """Doc."""\n')
    after = ('"""Another doc."""\nimport numpy.linalg as la\nfrom llpmodel.coupling.llp.mesh import LLPMesh\n'
             'from . import units\n\nclass A:\n    x = 1\n\ndef f(a):\n    return LLPMesh(a)\n\nasync def g():\n    """Other."""\n')
    assert code_digest(before) == code_digest(after)
    assert code_digest(before) != code_digest(before.replace("return LLPMesh(a)", "return LLPMesh(-a)"))
    assert code_digest(before) != code_digest(before.replace("import LLPMesh", "import LLPMesh as M"))
    assert code_digest(before) != code_digest(before.replace("mesh import", "geometry import"))
    assert code_digest(before) != code_digest(before.replace("as la", "as lb"))
    assert code_digest(before) != code_digest(before.replace("numpy.linalg", "scipy.linalg"))  # not ours: whole
    assert code_digest(before) != code_digest(before.replace("from . import", "from .. import"))
    assert code_digest("from numpy.linalg import norm") != code_digest("from scipy.linalg import norm")
    assert code_digest("import llpmodel.chem.model as m") == code_digest("import chem.model as m")
    assert code_digest("import llpmodel.chem.model as m") != code_digest("import llpmodel.chem.solver as m")
    assert code_digest("import a.b") != code_digest("import c.b")             # binds a, not b: kept whole
    assert code_digest("x = 1\n's'\n") != code_digest("x = 1\n")        # a string after the first statement stays
    assert code_digest("def f():\n    1\n    'doc'\n") != code_digest("def f():\n    1\n")
    assert code_digest("def f():\n    'doc'\n    1\n") == code_digest("def f():\n    1\n")
    assert code_digest("def f():\n    2\n    1\n") != code_digest("def f():\n    1\n")   # only a string is a docstring


def test_versions_name_every_package_and_the_commit_or_none(monkeypatch, tmp_path: Path) -> None:
    v = versions()
    assert set(v) == {"python", *PACKAGES, "git_commit"}
    assert v["numpy"] == np.__version__
    assert isinstance(v["git_commit"], str) and len(v["git_commit"]) == 40
    real = output.metadata.version

    def version(name: str) -> str:
        if name == "gmsh":
            raise output.metadata.PackageNotFoundError(name)
        return real(name)

    monkeypatch.setattr(output.metadata, "version", version)
    monkeypatch.setattr(output, "__file__", str(tmp_path / "coupling" / "output.py"))      # not a git checkout
    (tmp_path / "coupling").mkdir()
    v = versions()
    assert v["gmsh"] is None and v["numpy"] == np.__version__ and v["git_commit"] is None


def test_a_time_series_is_written_beside_its_xdmf_from_any_working_folder(tmp_path: Path, monkeypatch) -> None:
    import meshio

    (tmp_path / "elsewhere").mkdir()
    monkeypatch.chdir(tmp_path / "elsewhere")
    path = tmp_path / "run" / "fields.xdmf"
    path.parent.mkdir()
    points = np.array([[0.0, 0.0], [2.0, 0.0], [0.0, 1.0]])
    writer = open_time_series(Path("..") / "run" / "fields.xdmf", points, np.array([[0, 1, 2]]))
    writer.write_data(5.0, point_data={"u": np.ones((3, 3))})
    writer.__exit__(None, None, None)
    assert (tmp_path / "run" / "fields.h5").exists() and not list((tmp_path / "elsewhere").iterdir())
    with meshio.xdmf.TimeSeriesReader(str(path)) as reader:
        read_points, cells = reader.read_points_cells()
        t, point_data, _ = reader.read_data(0)
    assert read_points.tolist() == [[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [0.0, 1.0, 0.0]]
    assert cells[0].type == "triangle" and cells[0].data.tolist() == [[0, 1, 2]] and t == 5.0


def test_a_closed_time_series_keeps_the_information_it_is_given_and_only_that(tmp_path: Path) -> None:
    import xml.etree.ElementTree as ET

    import meshio

    points, triangles = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]), np.array([[0, 1, 2]])
    for name, information in (("failed", {"status": "failed", "error": "step 3: diverged"}), ("plain", None)):
        writer = open_time_series(tmp_path / f"{name}.xdmf", points, triangles)
        writer.write_data(0.0, point_data={"u": np.zeros((3, 3))})
        close_time_series(writer, information)
        domain = ET.parse(tmp_path / f"{name}.xdmf").getroot().find("Domain")
        written = [(i.get("Name"), i.get("Value")) for i in domain.iter("Information")]
        assert written == list((information or {}).items())
        with meshio.xdmf.TimeSeriesReader(str(tmp_path / f"{name}.xdmf")) as reader:    # readers pass over them
            reader.read_points_cells()
            assert reader.num_steps == 1 and reader.read_data(0)[0] == 0.0


def test_only_a_failed_summary_raises_naming_the_run_its_error_and_its_folder(tmp_path: Path) -> None:
    assert raise_if_failed("wt", {"status": "complete", "error": None}, tmp_path) is None
    with pytest.raises(RunFailed) as failed:
        raise_if_failed("wt", {"status": "failed", "error": "step 7: diverged"}, tmp_path)
    assert str(failed.value) == f"wt: step 7: diverged; what was computed is in {tmp_path} (status failed)"
    assert failed.value.folder == tmp_path


def test_json_is_indented_ends_in_a_newline_and_refuses_nan(tmp_path: Path) -> None:
    write_json(tmp_path / "a.json", {"a": [1, 2]})
    assert (tmp_path / "a.json").read_text() == '{\n  "a": [\n    1,\n    2\n  ]\n}\n'
    with pytest.raises(ValueError):
        write_json(tmp_path / "b.json", {"a": float("nan")})


def dead_pid() -> int:
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()
    return child.pid


def test_orphans_of_dead_processes_of_this_host_are_removed_and_no_others(tmp_path: Path) -> None:
    target = tmp_path / "wt"
    host = socket.gethostname()
    assert owned_prefix(target) == f".wt.{host}-{os.getpid()}."
    dead = dead_pid()
    orphan_dir = tmp_path / f".wt.{host}-{dead}.abc.partial"
    orphan_file = tmp_path / f".wt.{host}-{dead}.def.partial"
    orphan_dir.mkdir()
    (orphan_dir / "x").write_text("half")
    orphan_file.write_text("half")
    kept = [tmp_path / f"{owned_prefix(target)}ghi.partial",           # this live process's own
            tmp_path / f".wt.otherhost-{dead}.jkl.partial",              # another host's: its pid means nothing here
            tmp_path / f".wt.{host}-x{dead}.mno.partial",                # not a pid
            tmp_path / f".wt.{host}-{dead}.pqr.tmp",                     # another suffix
            tmp_path / f".wt2.{host}-{dead}.stu.partial"]                # another target
    for k in kept:
        k.write_text("keep")
    remove_orphans(target, ".partial")
    assert not orphan_dir.exists() and not orphan_file.exists()
    assert all(k.exists() for k in kept)


def test_a_run_folder_replaces_its_target_only_when_complete(tmp_path: Path, capsys) -> None:
    target = tmp_path / "out" / "runs" / "wt"
    with run_folder(target) as tmp:           # a new target: its parents are made
        assert tmp.parent == target.parent and tmp.name.startswith(owned_prefix(target))
        assert tmp.name.endswith(".partial") and not target.exists()
        (tmp / "summary.json").write_text("first")
    assert (target / "summary.json").read_text() == "first" and capsys.readouterr().err == ""
    with pytest.raises(RuntimeError, match="failed"):
        with run_folder(target) as tmp:
            (tmp / "summary.json").write_text("half")
            raise RuntimeError("failed")
    assert (target / "summary.json").read_text() == "first"
    assert "holds an earlier run" in capsys.readouterr().err
    with run_folder(target) as tmp:
        (tmp / "summary.json").write_text("second")
    assert (target / "summary.json").read_text() == "second"
    assert sorted(p.name for p in target.parent.iterdir()) == ["wt"]        # no temporary, no .old left


def test_a_run_folder_first_removes_the_orphans_of_killed_runs(tmp_path: Path) -> None:
    orphan = tmp_path / f".wt.{socket.gethostname()}-{dead_pid()}.x.partial"
    orphan.mkdir()
    with run_folder(tmp_path / "wt") as tmp:
        assert not orphan.exists()
        (tmp / "a").write_text("a")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["wt"]


def test_files_replaced_together_or_not_at_all(tmp_path: Path) -> None:
    page, figure = tmp_path / "docs" / "page.md", tmp_path / "docs" / "fig" / "png" / "figure.png"
    with replaced_together(page, figure) as (tmp_page, tmp_figure):
        assert tmp_page == tmp_path / "docs" / ".page.partial.md"
        assert tmp_figure == tmp_path / "docs" / "fig" / "png" / ".figure.partial.png"
        assert figure.parent.is_dir()
        tmp_page.write_text("new page")
        tmp_figure.write_text("new figure")
        assert not page.exists()
    assert page.read_text() == "new page" and figure.read_text() == "new figure"
    with pytest.raises(RuntimeError):
        with replaced_together(page, figure) as (tmp_page, tmp_figure):
            tmp_page.write_text("newer page")
            raise RuntimeError("the figure failed")
    assert page.read_text() == "new page" and figure.read_text() == "new figure"
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["docs", "fig", "figure.png", "page.md", "png"]


def test_a_run_opens_with_its_case_configuration_and_versions(tmp_path: Path) -> None:
    case_file = tmp_path / "my case.toml"
    case_file.write_text("name = 'x'\n")
    with open_run(tmp_path / "out" / "x", case_file, {"a": 1}, {"mesh": "abc"}) as folder:
        assert (folder / "case.toml").read_text() == "name = 'x'\n"
        assert json.loads((folder / "config.json").read_text()) == {"a": 1}
        v = json.loads((folder / "versions.json").read_text())
        assert v["physics_code"] == source_version() and v["mesh"] == "abc" and "numpy" in v
    with open_run(tmp_path / "out" / "y", case_file, {}) as folder:
        assert "mesh" not in json.loads((folder / "versions.json").read_text())


def test_a_failure_names_its_folder_and_its_simulated_time(tmp_path: Path) -> None:
    failed = RunFailed("Newton failed", tmp_path)
    assert str(failed) == "Newton failed" and failed.folder == tmp_path
    error = type("E", (Exception,), {"t": 5400.0})("step 90: Newton failed")
    assert failure_line(error) == "step 90: Newton failed (t = 5400 s = 1.50 h)"
    late = type("E", (Exception,), {"t": 360000.0})("step 6000: Newton failed")
    assert failure_line(late) == "step 6000: Newton failed (t = 360000 s = 100.00 h)"


def make_run(parent: Path, config: dict, status: str | None = "complete", code: str | None = None) -> None:
    folder = parent / "wt"
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "config.json").write_text(json.dumps(config))
    (folder / "versions.json").write_text(json.dumps({"physics_code": code or source_version()}))
    (folder / "summary.json").write_text(json.dumps({} if status is None else {"status": status}))


def test_a_run_is_reused_only_complete_with_the_same_configuration_and_physics_code(tmp_path: Path) -> None:
    config = {"name": "wt", "source": "/a/cases/wt.toml", "duration_s": 60.0,
              "parts": [{"source": "/a/x.toml", "h": 1.0}]}
    case = SimpleNamespace(name="wt", resolved=lambda: config)
    assert not complete_run(case, tmp_path)                               # nothing there
    moved = {**config, "source": "/b/cases/wt.toml", "parts": [{"source": "/b/x.toml", "h": 1.0}]}
    make_run(tmp_path, moved)
    assert complete_run(case, tmp_path)                                    # only the sources differ
    make_run(tmp_path, moved, status=None)
    assert complete_run(case, tmp_path)                                    # runs older than the status field
    make_run(tmp_path, moved, status="failed")
    assert not complete_run(case, tmp_path)
    make_run(tmp_path, {**moved, "parts": [{"source": "/b/x.toml", "h": 2.0}]})
    assert not complete_run(case, tmp_path)                                # a nested value differs
    make_run(tmp_path, moved, code="0" * 16)
    assert not complete_run(case, tmp_path)                                # other physics code
    make_run(tmp_path, moved)
    (tmp_path / "wt" / "summary.json").write_text("{torn")
    assert not complete_run(case, tmp_path)
    make_run(tmp_path, moved)
    (tmp_path / "wt" / "versions.json").unlink()
    assert not complete_run(case, tmp_path)
    # the case's configuration is compared as JSON would read it back (tuples as lists)
    tupled = SimpleNamespace(name="wt", resolved=lambda: {**config, "rows": (1, 2)})
    make_run(tmp_path, {**moved, "rows": [1, 2]})
    assert complete_run(tupled, tmp_path)


def test_by_default_a_run_under_another_name_or_output_has_the_same_numbers(tmp_path: Path) -> None:
    config = {"name": "wt", "description": "a", "snapshots": 8, "checkpoint_every": None, "duration_s": 60.0}
    case = SimpleNamespace(name="wt", resolved=lambda: config)
    make_run(tmp_path, {**config, "name": "other", "description": "b", "snapshots": 1, "checkpoint_every": 600.0})
    assert output.same_numbers(case, tmp_path / "wt")
    assert not complete_run(case, tmp_path)                 # reuse in place wants the very configuration
    make_run(tmp_path, {**config, "name": "other", "duration_s": 120.0})
    assert not output.same_numbers(case, tmp_path / "wt")


def test_an_earlier_run_that_cannot_be_removed_does_not_fail_the_new_one(tmp_path: Path, monkeypatch) -> None:
    target = tmp_path / "wt"
    with run_folder(target) as tmp:
        (tmp / "a").write_text("first")
    rmtree = output.shutil.rmtree

    def stubborn(path, ignore_errors=False, **kw):
        if Path(path).name == ".wt.old" and Path(path).exists():
            if not ignore_errors:
                raise PermissionError(f"cannot remove {path}")
            return None
        return rmtree(path, ignore_errors=ignore_errors, **kw)

    monkeypatch.setattr(output.shutil, "rmtree", stubborn)
    with run_folder(target) as tmp:
        (tmp / "a").write_text("second")
    assert (target / "a").read_text() == "second"


def test_sources_are_dropped_at_every_level_and_nothing_else() -> None:
    config = {"source": "a", "x": [{"source": "b", "y": 1}, [{"source": "c"}], "source"], "z": {"w": None}}
    assert without_sources(config) == {"x": [{"y": 1}, [{}], "source"], "z": {"w": None}}
    assert without_sources(3) == 3


@pytest.fixture
def umask_027():
    old = os.umask(0o027)
    try:
        yield
    finally:
        os.umask(old)


def test_the_umask_is_read_from_proc_or_else_set_and_restored(umask_027, monkeypatch) -> None:
    assert files.umask() == 0o027

    class NoProc:
        def __init__(self, *args) -> None:
            pass

        def read_text(self):
            raise OSError("no /proc")

    monkeypatch.setattr(files, "Path", NoProc)
    assert files.umask() == 0o027
    assert os.umask(0o027) == 0o027                 # left as it was


def test_run_files_and_folders_get_the_umasks_permissions(umask_027, tmp_path: Path) -> None:
    f, d = tmp_path / "f", tmp_path / "d"
    f.write_text("")
    d.mkdir()
    os.chmod(f, 0o600)
    os.chmod(d, 0o700)
    files.shared(f)
    files.shared(d, folder=True)
    assert (f.stat().st_mode & 0o777, d.stat().st_mode & 0o777) == (0o640, 0o750)
    g = tmp_path / "g"
    fd = os.open(g, os.O_CREAT | os.O_WRONLY, 0o600)
    try:
        files.shared(fd)
    finally:
        os.close(fd)
    assert g.stat().st_mode & 0o777 == 0o640
    with run_folder(tmp_path / "wt") as tmp:
        pass
    assert (tmp_path / "wt").stat().st_mode & 0o777 == 0o750         # not mkdtemp's 0700


def test_files_get_read_permission_for_all_under_a_permissive_umask(tmp_path: Path) -> None:
    old = os.umask(0o002)
    try:
        f = tmp_path / "f"
        f.write_text("")
        os.chmod(f, 0o600)
        files.shared(f)
    finally:
        os.umask(old)
    assert f.stat().st_mode & 0o777 == 0o664              # 0666 less the umask: never executable


def test_orphans_removed_by_another_run_first_are_no_error(tmp_path: Path, monkeypatch) -> None:
    """Two runs of one target clean its orphans at once: each orphan may vanish between being
    found and being removed."""
    host, dead = socket.gethostname(), dead_pid()
    (tmp_path / f".wt.{host}-{dead}.a.partial").mkdir()
    (tmp_path / f".wt.{host}-{dead}.b.partial").write_text("half")
    real_rmtree, real_unlink = output.shutil.rmtree, Path.unlink

    def rmtree(path, ignore_errors=False):
        real_rmtree(path)                                       # the other run was first
        real_rmtree(path, ignore_errors=ignore_errors)

    def unlink(self, missing_ok=False):
        os.unlink(self)
        real_unlink(self, missing_ok=missing_ok)

    monkeypatch.setattr(output.shutil, "rmtree", rmtree)
    monkeypatch.setattr(Path, "unlink", unlink)
    remove_orphans(tmp_path / "wt", ".partial")
    assert list(tmp_path.iterdir()) == []


def test_a_failed_run_whose_temporary_is_gone_still_raises_its_own_error(tmp_path: Path) -> None:
    import shutil

    with pytest.raises(RuntimeError, match="the run's own error"):
        with run_folder(tmp_path / "wt") as tmp:
            shutil.rmtree(tmp)
            raise RuntimeError("the run's own error")
    assert list(tmp_path.iterdir()) == []


def test_an_old_run_that_cannot_be_removed_does_not_fail_the_new_one(tmp_path: Path, monkeypatch) -> None:
    target = tmp_path / "wt"
    with run_folder(target) as tmp:
        (tmp / "a").write_text("old")
    real_rmtree = output.shutil.rmtree

    def rmtree(path, ignore_errors=False):                  # the old folder holds a busy file
        if Path(path).name == ".wt.old" and Path(path).exists():
            if not ignore_errors:
                raise OSError("busy")
            return
        real_rmtree(path, ignore_errors=ignore_errors)

    monkeypatch.setattr(output.shutil, "rmtree", rmtree)
    with run_folder(target) as tmp:
        (tmp / "a").write_text("new")
    assert (target / "a").read_text() == "new"


#: the modules a run imports that decide none of its numbers: figures, folders and limits, where a run's
#: files go and what it records of itself, and the checkpoint (a resumed run is bit-identical:
#: tests/test_checkpoint.py)
NOT_PHYSICS = ("coupling/__init__.py", "coupling/figures/*.py", "coupling/files.py", "coupling/limits.py",
               "coupling/stops.py",       # how the command takes Ctrl-C and SIGTERM: no number of a run
               "coupling/run/checkpoint.py", "coupling/run/output.py", "*/__init__.py")


def test_every_module_a_run_imports_is_in_the_physics_hash_or_named_as_not_deciding_its_numbers() -> None:
    """A new module that a coupled or chemistry run imports must enter PHYSICS (so that a change to it
    makes earlier run folders stale) or be named here with its reason."""
    import fnmatch

    from llpmodel.coupling import ROOT

    code = ("import sys, llpmodel.coupling.run.coupledrun, llpmodel.coupling.run.chemrun, "
            "llpmodel.coupling.run.mechrun\n"
            "print('\\n'.join(m.__file__ for n, m in sys.modules.items() if n.startswith('llpmodel') and m.__file__))")
    files = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    paths = [Path(f).resolve() for f in files]
    # the top package itself may lie where the install put it (an editable install's shim)
    assert len([p for p in paths if not p.is_relative_to(ROOT)]) <= 1
    imported = {str(p.relative_to(ROOT)) for p in paths if p.is_relative_to(ROOT)}
    physics = {str(p.relative_to(ROOT)) for pattern in output.PHYSICS for p in ROOT.glob(pattern)}
    undecided = {f for f in imported - physics if not any(fnmatch.fnmatch(f, pat) for pat in NOT_PHYSICS)}
    assert not undecided, f"imported by a run, neither in PHYSICS nor in NOT_PHYSICS: {sorted(undecided)}"
    assert "coupling/run/coupled.py" in imported and "chem/model.py" in imported


def test_a_run_folder_that_cannot_be_made_is_one_line_naming_it_and_its_checkpoint_if_kept(tmp_path: Path) -> None:
    """claimed() turns a failure of the disk (here: the output folder is a file) into one line naming
    the run folder, and says the checkpoint is kept only when there is one on disk."""
    (tmp_path / "out").write_text("")
    target, checkpoint = tmp_path / "out" / "wt", tmp_path / "wt.checkpoint"
    said = []
    for kept, on_disk in ((None, False), (checkpoint, False), (checkpoint, True)):
        if on_disk:
            checkpoint.write_text("steps")
        with pytest.raises(WriteError) as failed:
            with claimed(target, kept):
                pass
        assert failed.value.errno == errno.EEXIST
        said.append(str(failed.value))
    line = f"{target}: {os.strerror(errno.EEXIST)} (EEXIST at {tmp_path / 'out'}); the run was not written"
    assert said == [line, line, f"{line}; {checkpoint} keeps its last checkpoint"]


def test_a_run_folder_another_run_holds_is_refused_in_the_claims_own_line(tmp_path: Path) -> None:
    """The claim's refusal is already the one line: claimed() passes it on as it is."""
    fd = os.open(tmp_path / ".wt.lock", os.O_RDWR | os.O_CREAT, 0o666)
    try:
        os.write(fd, b"pid 1 on elsewhere\n")
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        with pytest.raises(WriteError) as refused:
            with claimed(tmp_path / "wt", tmp_path / "wt.checkpoint"):
                pass
    finally:
        os.close(fd)
    assert str(refused.value) == (f"{tmp_path / 'wt'} is being written by another run (pid 1 on elsewhere); "
                                  "wait for it to end, or write this run elsewhere")


def test_a_checkpoint_write_that_fails_names_the_checkpoint(tmp_path: Path) -> None:
    """A write to an open checkpoint fails with no file named: NamedWrites names it, and says it keeps
    its last checkpoint when one is on disk; a line already made, or an OSError of no errno (not a
    failure of the disk), passes as it is."""
    checkpoint = tmp_path / "wt.checkpoint"
    checkpoint.write_text("steps")
    made, plain = WriteError(errno.EIO, "already one line"), OSError("not of the disk")

    def handle(view: OSError) -> None:              # the tracker's write fails as it is told
        raise view

    writes = NamedWrites(SimpleNamespace(handle=handle), checkpoint)
    with pytest.raises(WriteError) as failed:
        writes.handle(OSError(errno.ENOSPC, "ignored"))
    assert str(failed.value) == (f"{checkpoint}: {os.strerror(errno.ENOSPC)} (ENOSPC); the run was not written; "
                                 f"{checkpoint} keeps its last checkpoint")
    for error in (made, plain):
        with pytest.raises(OSError) as passed:
            writes.handle(error)
        assert passed.value is error


def test_files_replaced_together_that_fail_on_the_disk_are_one_line_naming_the_first(tmp_path: Path) -> None:
    """A figure that cannot be written (a full disk) leaves the page and the figure as they were, no
    temporary, and one line naming the page; a line already made passes as it is."""
    page, figure = tmp_path / "page.md", tmp_path / "figure.png"
    page.write_text("old page")
    figure.write_text("old figure")
    with pytest.raises(WriteError) as failed:
        with replaced_together(page, figure) as (tmp_page, tmp_figure):
            tmp_page.write_text("new page")
            raise OSError(errno.ENOSPC, "ignored", str(tmp_figure))
    assert str(failed.value) == (f"{page}: {os.strerror(errno.ENOSPC)} (ENOSPC at {tmp_path / '.figure.partial.png'}); "
                                 "it was not written, and what it would replace is as it was")
    made = WriteError(errno.EIO, "already one line")
    with pytest.raises(WriteError) as passed:
        with replaced_together(page, figure):
            raise made
    assert passed.value is made
    assert sorted(p.name for p in tmp_path.iterdir()) == ["figure.png", "page.md"]
    assert (page.read_text(), figure.read_text()) == ("old page", "old figure")
