"""Run folders: written under a temporary name, moved into place when complete."""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import platform
import shutil
import socket
import subprocess
import sys
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from importlib import metadata
from pathlib import Path
from typing import Any

import meshio
import numpy as np

PACKAGES = ("llp", "fipy", "numpy", "scipy", "gmsh", "meshio", "h5py", "matplotlib", "scikit-fem")
_ROOT = Path(__file__).resolve().parent.parent
#: the modules whose source decides a coupled run's numbers (figures and reports do not)
PHYSICS = ("chem/*.py", "mech/*.py", "coupling/activation.py", "coupling/c4reading.py", "coupling/case.py",
           "coupling/chemsource.py", "coupling/coupled.py", "coupling/coupledrun.py", "coupling/geometry.py",
           "coupling/mechcase.py",
           "coupling/mesh.py", "coupling/polarity.py", "coupling/runcase.py", "coupling/steptrackers.py",
           "coupling/trackers.py", "coupling/transfer.py", "coupling/units.py")


def source_version(patterns: tuple[str, ...] = PHYSICS) -> str:
    """A hash of the source files matching ``patterns`` (relative to the project root)."""
    digest = hashlib.sha256()
    for path in sorted({p for pattern in patterns for p in _ROOT.glob(pattern)}):
        digest.update(path.relative_to(_ROOT).as_posix().encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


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


def open_time_series(path: Path, points: np.ndarray, triangles: np.ndarray
                     ) -> meshio.xdmf.TimeSeriesWriter:
    """An entered meshio XDMF time-series writer with the mesh written; close with ``__exit__``.

    meshio opens the .h5 beside the *working* folder, not beside the .xdmf,
    so the writer is entered from the .xdmf's folder.
    """
    path = Path(path).resolve()
    writer = meshio.xdmf.TimeSeriesWriter(str(path))
    with contextlib.chdir(path.parent):
        writer.__enter__()
    writer.write_points_cells(np.column_stack([points, np.zeros(len(points))]),
                              [("triangle", triangles)])
    return writer


def write_json(path: Path, data: Any) -> None:
    path.write_text(json.dumps(data, indent=2, allow_nan=False) + "\n")


def umask() -> int:
    """The process's umask, read without changing it where Linux tells it (/proc), else by setting
    and restoring it."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    except OSError:
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def shared(path: Path | int, folder: bool = False) -> None:
    """Give ``path`` (or an open file descriptor) the permissions the user's umask gives a new file
    or folder. tempfile makes its files 0600 and folders 0700, so on a shared cluster no colleague
    could read a run folder, a cached mesh or a chemistry recording."""
    mode = (0o777 if folder else 0o666) & ~umask()
    if isinstance(path, int):
        os.fchmod(path, mode)
    else:
        os.chmod(path, mode)


def owned_prefix(target: Path) -> str:
    """The name prefix of a temporary beside ``target`` owned by this process (see :func:`remove_orphans`)."""
    return f".{target.name}.{socket.gethostname()}-{os.getpid()}."


def remove_orphans(target: Path, suffix: str) -> None:
    """Remove the temporaries of ``target`` (named ``owned_prefix(target) + ... + suffix``) left by
    processes of this host that were killed; a live process keeps its own."""
    mine = f".{target.name}.{socket.gethostname()}-"
    for tmp in target.parent.glob(f".{target.name}.*{suffix}"):
        pid = tmp.name[len(mine):].split(".")[0] if tmp.name.startswith(mine) else ""
        if not pid.isdigit():
            continue
        try:
            os.kill(int(pid), 0)
        except ProcessLookupError:
            if tmp.is_dir():
                shutil.rmtree(tmp, ignore_errors=True)
            else:
                tmp.unlink(missing_ok=True)
        except PermissionError:
            pass                     # alive, another user's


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
def replaced_together(*targets: Path) -> Iterator[list[Path]]:
    """Temporaries for ``targets`` (beside each, with its suffix, so writers that go by the suffix
    still work), which replace the targets only once all have been written: a study's page and its
    figures are never left half old, half new, and a failure leaves the old ones untouched."""
    tmps = [t.with_name(f".{t.stem}.partial{t.suffix}") for t in targets]
    try:
        for t in targets:
            t.parent.mkdir(parents=True, exist_ok=True)
        yield tmps
        for tmp, target in zip(tmps, targets):
            tmp.replace(target)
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


def failure_line(error: Any) -> str:
    """The failed step's message with its simulated time (a :class:`mech.quasistatic.StepFailed`)."""
    return f"{error} (t = {error.t:.0f} s = {error.t / 3600:.2f} h)"


def complete_run(case: Any, parent: Path) -> bool:
    """Whether ``parent/<case name>`` holds a complete run of ``case`` (same resolved
    configuration, same physics code): the run need not be made again."""
    folder = parent / case.name
    try:
        config = json.loads((folder / "config.json").read_text())
        versions = json.loads((folder / "versions.json").read_text())
        summary = json.loads((folder / "summary.json").read_text())
    except (OSError, ValueError):
        return False
    return (summary.get("status", "complete") == "complete"
            and without_sources(config) == without_sources(json.loads(json.dumps(case.resolved())))
            and versions.get("physics_code") == source_version())


def without_sources(config: Any) -> Any:
    """``config`` without its ``source`` keys, at every level: where the case files lay when the run
    was made (another checkout, a moved project) is provenance, not configuration."""
    if isinstance(config, dict):
        return {k: without_sources(v) for k, v in config.items() if k != "source"}
    if isinstance(config, list):
        return [without_sources(v) for v in config]
    return config
