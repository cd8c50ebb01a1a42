"""Run folders: written under a temporary name, moved into place when complete."""

from __future__ import annotations

import ast
import hashlib
import io
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from typing import Any

import meshio
import numpy as np

from llpmodel.coupling import ROOT
from llpmodel.coupling.files import WriteError, claim, owned_prefix, remove_orphans, shared, write_error

PACKAGES = ("llpmodel", "fipy", "numpy", "scipy", "gmsh", "meshio", "h5py", "matplotlib", "scikit-fem")
#: the modules whose source decides a run's numbers (figures and reports do not; every module a run
#: imports is here or named in tests/test_output_pins.py NOT_PHYSICS)
PHYSICS = ("chem/*.py", "mech/*.py",
           *(f"coupling/llp/{m}.py" for m in ("activation", "c4reading", "geometry", "mesh", "polarity", "sdf1reading",
                                               "stripe", "transfer", "units")),
           *(f"coupling/cases/{m}.py" for m in ("case", "mechcase", "runcase", "sdf1case")),
           *(f"coupling/run/{m}.py" for m in ("chemrun", "chemsource", "coupled", "coupledrun", "mechrun",
                                              "sdf1gradient", "sdf1source", "steptrackers", "trackers")))


def source_version(patterns: tuple[str, ...] = PHYSICS) -> str:
    """A hash of the code in the files matching ``patterns`` (relative to :data:`ROOT`).

    Each file enters as its syntax tree (:func:`code_digest`): statements, not text, and not where
    the file lies.  Comments, docstrings, blank lines, the file's path and the package path of what
    it imports leave the hash alone, so moving a module and rewriting the imports that name it
    keep run folders and checkpoints reusable; any change to a statement, or to which names a
    module imports, changes the hash.  The files enter as a set: each once, in no order.
    """
    paths = {p for pattern in patterns for p in ROOT.glob(pattern)}
    digests = sorted(_file_digest(path.read_bytes()) for path in paths)
    return hashlib.sha256("".join(digests).encode()).hexdigest()[:16]


def _file_digest(source: bytes) -> str:
    """:func:`code_digest` of ``source``, parsed once for each text: a run asks for the hash twice
    and a suite hundreds of times; parsing the physics modules takes 0.25-0.8 s, hashing their
    bytes 2 ms."""
    key = hashlib.sha256(source).digest()
    if key not in _DIGESTS:
        _DIGESTS[key] = code_digest(source.decode())
    return _DIGESTS[key]


#: :func:`_file_digest`'s parsed sources, by the sha256 of their bytes
_DIGESTS: dict[bytes, str] = {}


def code_digest(source: str) -> str:
    """The sha256 of ``source``'s syntax tree without docstrings, each import of this package's own
    modules reduced to the module's last name (``from llpmodel.coupling.llp.mesh import LLPMesh`` and
    ``from coupling.mesh import LLPMesh`` are one statement; ``numpy.linalg`` stays itself)."""
    tree = ast.parse(source)
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if (isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)) and body
                and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant)
                and isinstance(body[0].value.value, str)):
            node.body = body[1:]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and _own(node.module):
            node.module = node.module.rpartition(".")[2]
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if alias.asname and _own(alias.name):
                    alias.name = alias.name.rpartition(".")[2]
    return hashlib.sha256(ast.dump(tree).encode()).hexdigest()


def _own(module: str | None) -> bool:
    """Whether ``module`` is this package's, under its name now or before issue 24's move."""
    return (module or "").partition(".")[0] in ("llpmodel", "coupling", "chem", "mech")


def versions() -> dict[str, str | None]:
    """Python, the packages this run used, and the git commit of the source tree."""
    out: dict[str, str | None] = {"python": platform.python_version()}
    for name in PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    try:
        out["git_commit"] = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=Path(__file__).resolve().parent,
            capture_output=True, text=True, timeout=5, check=True).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        out["git_commit"] = None
    return out


class _TimeSeries(meshio.xdmf.TimeSeriesWriter):
    """meshio's XDMF time-series writer, its .h5 built in memory and written beside the .xdmf by one
    Python write as it closes.  meshio's own writes the .h5 through HDF5 as it goes: on a disk that
    filled meanwhile, HDF5's failed writes were only printed (dozens of "Exception ignored" lines,
    the run computing on), and the file, half-closed, crashed the process with a segfault as it was
    released, after the command's one full-disk line (issue 36).  Here a full disk fails the one
    write at the end with its errno, as every other file of the run does."""

    def __enter__(self) -> _TimeSeries:
        import h5py

        self.h5_filename = self.filename.stem + ".h5"          # the name the .xdmf refers to
        self._image = io.BytesIO()
        self.h5_file = h5py.File(self._image, "w")
        return self

    def __exit__(self, *_: object) -> None:
        self.h5_file.close()
        (self.filename.parent / self.h5_filename).write_bytes(self._image.getvalue())
        super().__exit__()          # the .xdmf (its .h5 is closed already: closing it again does nothing)


def open_time_series(path: Path, points: np.ndarray, triangles: np.ndarray) -> meshio.xdmf.TimeSeriesWriter:
    """An entered XDMF time-series writer (:class:`_TimeSeries`) with the mesh written; close with
    :func:`close_time_series`."""
    writer = _TimeSeries(str(Path(path).resolve())).__enter__()
    writer.write_points_cells(np.column_stack([points, np.zeros(len(points))]),
                              [("triangle", triangles)])
    return writer


def close_time_series(writer: meshio.xdmf.TimeSeriesWriter, information: Mapping[str, str] | None = None) -> None:
    """Write out and close a writer of :func:`open_time_series`; ``information``: name-value pairs
    kept in the file as XDMF ``Information`` elements of its domain (readers of the time series,
    meshio's and ParaView's, pass over them)."""
    for name, value in (information or {}).items():
        ET.SubElement(writer.domain, "Information", Name=name, Value=value)
    writer.__exit__(None, None, None)


def write_json(path: Path, data: Any) -> None:
    path.write_text(json.dumps(data, indent=2, allow_nan=False) + "\n")


@contextmanager
def run_folder(target: Path) -> Iterator[Path]:
    """Yield a temporary folder beside ``target``; on success it replaces ``target``.

    On any failure the temporary folder is removed, so no half-written run is
    ever left where a finished one is expected; one left by a killed process
    (which cannot clean up) is removed by the next run of the same target.
    """
    target.parent.mkdir(parents=True, exist_ok=True)
    remove_orphans(target, ".partial")
    if target.exists():
        sys.stderr.write(f"llp: {target} holds an earlier run: it is replaced when this one is complete\n")
    tmp = Path(tempfile.mkdtemp(prefix=owned_prefix(target), suffix=".partial", dir=target.parent))
    try:
        shared(tmp, folder=True)
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    if target.exists():
        old = target.with_name(f".{target.name}.old")
        shutil.rmtree(old, ignore_errors=True)
        target.rename(old)
        tmp.rename(target)
        shutil.rmtree(old, ignore_errors=True)
    else:
        tmp.rename(target)


@contextmanager
def claimed(target: Path, checkpoint: Path | None = None) -> Iterator[None]:
    """A run of the folder ``target``, from before its checkpoint is read to after its folder is in place
    and the checkpoint removed: claimed for this run alone (:func:`llpmodel.coupling.files.claim`), so
    that a second run of it meanwhile is refused in one line before it reads or writes anything.  What
    fails of the disk meanwhile (a full disk, a read-only folder, an I/O error: an OSError with an
    errno) is one line too, a :class:`~llpmodel.coupling.files.WriteError` naming the path, once
    :func:`run_folder` has removed the run's temporaries; the ``checkpoint``, if one was written, is kept."""
    try:
        with claim(target):
            yield
    except OSError as err:
        if err.errno is None or isinstance(err, WriteError):
            raise
        raise write_error(err, target, f"the run was not written{_kept(checkpoint)}") from None


def _kept(checkpoint: Path | None) -> str:
    return f"; {checkpoint} keeps its last checkpoint" if checkpoint is not None and checkpoint.exists() else ""


@dataclass
class NamedWrites:
    """A step tracker whose failed writes name ``path``: a checkpoint's writer, whose writes to its open
    file fail with no file named (as :func:`claimed` names a run folder's)."""

    tracker: Any
    path: Path

    def handle(self, view: Any) -> None:
        try:
            self.tracker.handle(view)
        except OSError as err:
            if err.errno is None or isinstance(err, WriteError):
                raise
            raise write_error(err, self.path, f"the run was not written{_kept(self.path)}") from None

    def finalize(self) -> None:
        self.tracker.finalize()


@contextmanager
def replaced_together(*targets: Path) -> Iterator[list[Path]]:
    """Temporaries for ``targets`` (beside each, with its suffix, so writers that go by the suffix
    still work), which replace the targets only once all have been written: a study's page and its
    figures are never left half old, half new, and a failure leaves the old ones untouched (one of the
    disk: one line, :class:`~llpmodel.coupling.files.WriteError`, naming the first target)."""
    tmps = [t.with_name(f".{t.stem}.partial{t.suffix}") for t in targets]
    try:
        for t in targets:
            t.parent.mkdir(parents=True, exist_ok=True)
        yield tmps
        for tmp, target in zip(tmps, targets):
            tmp.replace(target)
    except OSError as err:
        if err.errno is None or isinstance(err, WriteError):
            raise
        raise write_error(err, targets[0], "it was not written, and what it would replace is as it was") from None
    finally:
        for tmp in tmps:
            tmp.unlink(missing_ok=True)


@contextmanager
def open_run(target: Path, case_file: str | Path, resolved: dict[str, Any],
             extra_versions: dict[str, Any] | None = None) -> Iterator[Path]:
    """A run folder (see :func:`run_folder`) that already holds the run's preamble.

    ``case.toml`` (the case file as given), ``config.json`` (the resolved
    configuration) and ``versions.json`` (packages, git commit, the physics
    source hash and ``extra_versions``): every run type writes the same three.
    """
    with run_folder(target) as folder:
        shutil.copyfile(case_file, folder / "case.toml")
        write_json(folder / "config.json", resolved)
        write_json(folder / "versions.json", versions() | {"physics_code": source_version()}
                   | (extra_versions or {}))
        yield folder


class RunFailed(RuntimeError):
    """A run whose solver failed part-way: its folder holds what was computed, with status "failed"."""

    def __init__(self, message: str, folder: Path) -> None:
        super().__init__(message)
        self.folder = folder


def raise_if_failed(name: str, summary: Mapping[str, Any], folder: Path) -> None:
    """Raise :class:`RunFailed` for the summary of a failed run, once its ``folder`` is in place: the
    one line names the run, the failure and where what was computed is kept."""
    if summary["status"] == "failed":
        raise RunFailed(f"{name}: {summary['error']}; what was computed is in {folder} (status failed)", folder)


def failure_line(error: Any) -> str:
    """The failed step's message with its simulated time (a :class:`llpmodel.mech.quasistatic.StepFailed`)."""
    return f"{error} (t = {error.t:.0f} s = {error.t / 3600:.2f} h)"


#: the keys of a run's resolved configuration that decide none of its numbers: its name and description,
#: which synchronisation times also write fields, how often it checkpoints (tests/test_output_only.py)
OUTPUT_ONLY = ("name", "description", "snapshots", "checkpoint_every")


def complete_run(case: Any, parent: Path) -> bool:
    """Whether ``parent/<case name>`` holds a complete run of ``case`` (same resolved
    configuration, same physics code): the run need not be made again."""
    return same_numbers(case, parent / case.name, ignore=())


def same_numbers(case: Any, folder: Path, ignore: tuple[str, ...] = OUTPUT_ONLY,
                 statuses: tuple[str, ...] = ("complete",)) -> bool:
    """Whether ``folder`` holds a run of one of ``statuses`` (a complete one unless said), with the same
    physics code, of ``case``'s resolved configuration but for its top-level keys ``ignore``: a run
    whose numbers are ``case``'s, bit for bit (with :data:`OUTPUT_ONLY`, one made under another name
    or with other output)."""
    try:
        config = json.loads((folder / "config.json").read_text())
        versions = json.loads((folder / "versions.json").read_text())
        summary = json.loads((folder / "summary.json").read_text())
    except (OSError, ValueError):
        return False
    mine = without_sources(json.loads(json.dumps(case.resolved())))
    theirs = without_sources(config)
    for key in ignore:
        mine.pop(key, None)
        theirs.pop(key, None)
    return (summary.get("status", "complete") in statuses and theirs == mine
            and versions.get("physics_code") == source_version())


def without_sources(config: Any) -> Any:
    """``config`` without its ``source`` keys, at every level: where the case files lay when the run
    was made (another checkout, a moved project) is provenance, not configuration."""
    if isinstance(config, dict):
        return {k: without_sources(v) for k, v in config.items() if k != "source"}
    if isinstance(config, list):
        return [without_sources(v) for v in config]
    return config
