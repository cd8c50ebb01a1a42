"""Triangular mesh of the LLP ellipse, made with gmsh's Python API and cached.

The mesh resolves every cell boundary (disc arc clipped by the ellipse), the
front/rear line px = px0 (Eq. 14) and the chords that bound each cell's frontal
and rear adhesion caps (Eq. 12), so every triangle lies wholly in one region.
It is mirror-symmetric about the x axis by construction: the upper half is
meshed and reflected.

Two guards keep a mesh from taking the machine (issue 23).  A mesh size whose
estimated triangle count (:func:`estimated_triangles`) passes the limit
``LLP_MAX_TRIANGLES`` (default 1,000,000) is refused before gmsh
starts, in one line naming the size, the estimate and the limit.  And a mesh
past :data:`IN_PROCESS_TRIANGLES` is made in a child process: gmsh's C++
meshing holds the thread that called it, so a signal handler of this process
would run only when meshing ended (h = 0.25 µm: 6 s late); the parent waits on
the child instead, so Ctrl-C and SIGTERM stop meshing at once.
"""

from __future__ import annotations

import ctypes
import hashlib
import json
import math
import os
import re
import signal
import subprocess
import sys
import tempfile
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from llpmodel.coupling.limits import LimitError, limit
from llpmodel.coupling.llp.geometry import LLPLayout

#: Bumped whenever the meshing recipe changes, so stale cache entries are never reused.
MESH_RECIPE = 1
#: The environment variable that sets the largest mesh made, in triangles (estimated; default
#: 1,000,000, :data:`llpmodel.coupling.limits.LIMITS`): h = 0.2 µm (about 530,000) passes, h = 0.14 not.
LIMIT_SETTING = "LLP_MAX_TRIANGLES"
#: Triangles per µm of resolved curve and per 1/h beyond the area's, fitted to gmsh's meshes of
#: the wild type at h = 3, 2 and 1 µm (1.38, 1.68, 1.45)
BOUNDARY_FACTOR = 1.5
#: Meshes up to this many triangles (estimated) are made in this process: a child's interpreter and
#: imports cost about 0.8 s (h = 1 µm took 2.0 s in this process, 2.8 s in a child, median of 8 on 2
#: loaded cores), more than such a mesh holds a signal back (measured at most 0.32 s at h = 1 and
#: 0.65 s at h = 0.75, 46,500 estimated).  Every shipped case and benchmark meshes in this process.
IN_PROCESS_TRIANGLES = 50_000
#: The folder holding this ``coupling`` package, first on the mesher child's path.


@dataclass(frozen=True)
class LLPMesh:
    """Triangles of the LLP with per-triangle region labels.

    ``cell_id`` is the 0-based cell of each triangle or -1 for ECM; ``cap`` is
    +1 (frontal adhesion cap), -1 (rear cap) or 0; ``front`` is True for
    triangles with px > px0.  Lengths in µm.
    """

    points: np.ndarray
    triangles: np.ndarray
    cell_id: np.ndarray
    cap: np.ndarray
    front: np.ndarray
    mesh_size: float

    @property
    def n_triangles(self) -> int:
        return int(self.triangles.shape[0])

    @property
    def centroids(self) -> np.ndarray:
        return self.points[self.triangles].mean(axis=1)

    @property
    def areas(self) -> np.ndarray:
        p = self.points[self.triangles]
        d1, d2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
        return 0.5 * (d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0])

    def min_angle_deg(self) -> float:
        p = self.points[self.triangles]
        e = [np.linalg.norm(p[:, (k + 1) % 3] - p[:, k], axis=1) for k in range(3)]
        worst = np.full(self.n_triangles, np.pi)
        for k in range(3):
            a, b, c = e[k], e[(k + 1) % 3], e[(k + 2) % 3]
            worst = np.minimum(worst, np.arccos(np.clip((b * b + c * c - a * a) / (2 * b * c), -1, 1)))
        return float(np.degrees(worst.min()))


class MeshSizeError(ValueError):
    """A mesh size refused before meshing (or an unusable limit); the message is one line for the user."""


class Lengths(Protocol):
    """The Table 1 lengths (µm) a mesh's size follows: an :class:`LLPLayout` or a case's geometry."""

    L: float
    l: float
    rc: float
    lf: float
    lr: float


def estimated_triangles(lengths: Lengths, mesh_size: float, resolve_cells: bool = True) -> int:
    """About how many triangles :func:`llp_mesh` makes, from the lengths alone (no layout, no gmsh).

    The ellipse's area in equilateral triangles of side h, plus a strip along each resolved
    curve (:data:`BOUNDARY_FACTOR` triangles per µm per 1/h): the ellipse, the mirror axis,
    the front line and, with ``resolve_cells``, each cell's circle and cap chords, the cells
    counted as the lattice discs that fit the ellipse grown by rc.  Within 6 % of gmsh's count
    for 0.3 <= h <= 3 µm on the wild type (15 % under at h = 4), and the area term, exact as
    h -> 0, dominates where the limit bites.
    """
    h = float(mesh_size)
    L, l, rc = lengths.L, lengths.l, lengths.rc
    ellipse = math.pi * (3 * (L + l) - math.sqrt((3 * L + l) * (L + 3 * l)))      # Ramanujan
    curves = ellipse + 2 * L + 2 * l
    if resolve_cells:
        cells = math.pi * (L + rc) * (l + rc) / (2 * rc) ** 2
        chords = sum(2 * math.sqrt(max(rc * rc - d * d, 0.0)) for d in (lengths.lf, lengths.lr))
        curves += cells * (2 * math.pi * rc + chords)
    return round(math.pi * L * l / (math.sqrt(3) / 4 * h * h) + BOUNDARY_FACTOR * curves / h)


def max_triangles() -> int:
    """The largest mesh made, in estimated triangles: ``$LLP_MAX_TRIANGLES`` (:func:`~llpmodel.coupling.limits.limit`)."""
    try:
        return limit(LIMIT_SETTING)
    except LimitError as e:
        raise MeshSizeError(str(e)) from None


def check_mesh_size(lengths: Lengths, mesh_size: float, resolve_cells: bool = True) -> int:
    """Refuse, before any meshing, a mesh size whose mesh would pass :func:`max_triangles`; else
    the estimate (:func:`estimated_triangles`).

    h = 0.05 µm used to mesh for 5 minutes, grow to 14 GB and cache 391 MB (issue 23).
    """
    estimate, limit = estimated_triangles(lengths, mesh_size, resolve_cells), max_triangles()
    if estimate > limit:
        about = int(float(f"{estimate:.3g}"))
        raise MeshSizeError(f"mesh size {float(mesh_size):g} µm makes about {about:,} triangles, past the limit "
                            f"of {limit:,} (set {LIMIT_SETTING} higher to mesh it)")
    return estimate


def cache_dir() -> Path:
    """Where meshes are cached: $LLP_CACHE_DIR, else ~/.cache/llp/meshes."""
    env = os.environ.get("LLP_CACHE_DIR")
    return Path(env) if env else Path.home() / ".cache" / "llp" / "meshes"


def unusable_cache() -> str | None:
    """Why the cache (:func:`cache_dir`, its meshes and the chemistry recordings in its ``chemistry``
    folder) cannot be used, in one line naming LLP_CACHE_DIR and the path (None if it can): checked
    before any work, so that a setting that cannot work is refused whatever the cache already holds."""
    from llpmodel.coupling.files import unwritable

    folder = cache_dir()
    setting = (f"LLP_CACHE_DIR = {folder}" if os.environ.get("LLP_CACHE_DIR")
               else f"the cache {folder} (LLP_CACHE_DIR unset)")
    for path in (folder, folder / "chemistry"):
        if (why := unwritable(path)) is not None:
            return f"{setting}: {path} {why}; set LLP_CACHE_DIR to a folder llp can write"
    return None


def mesh_key(layout: LLPLayout, mesh_size: float, resolve_cells: bool = True) -> str:
    import gmsh

    params = {
        "L": layout.L, "l": layout.l, "rc": layout.rc, "lf": layout.lf, "lr": layout.lr,
        "n_front_rows": layout.n_front_rows, "h": float(mesh_size),
        "recipe": MESH_RECIPE, "gmsh": gmsh.__version__, "cells": bool(resolve_cells),
    }
    return hashlib.sha256(json.dumps(params, sort_keys=True).encode()).hexdigest()[:16]


def llp_mesh(layout: LLPLayout, mesh_size: float, cache: Path | None = None,
             resolve_cells: bool = True) -> LLPMesh:
    """The mesh for ``layout`` at target element size ``mesh_size`` (µm), cached by parameters.

    With ``resolve_cells=False`` only the ellipse and the front/rear line are
    resolved (cell labels then follow the triangle centroids): a quasi-uniform
    mesh for convergence studies of the chemistry.  A mesh past the limit is
    refused (:func:`check_mesh_size`), cached or not, so a command does not
    pass or fail by what earlier runs left in the cache.
    """
    if not (np.isfinite(mesh_size) and mesh_size > 0):
        raise ValueError(f"mesh size must be a positive number of µm, got {mesh_size!r}")
    estimate = check_mesh_size(layout, mesh_size, resolve_cells)
    folder = cache_dir() if cache is None else cache
    path = folder / f"llp-{mesh_key(layout, mesh_size, resolve_cells)}.npz"
    if path.exists():
        with np.load(path) as data:
            return LLPMesh(mesh_size=float(mesh_size), **{k: data[k] for k in data.files})
    from llpmodel.coupling.files import remove_orphans, uncached, write_error

    try:
        folder.mkdir(parents=True, exist_ok=True)
        remove_orphans(path, ".part")
    except OSError as err:        # a cache that is a file or read-only: refused before a run (unusable_cache)
        raise write_error(err, folder, "no mesh was made: set LLP_CACHE_DIR to a folder llp can write") from None
    small = estimate <= IN_PROCESS_TRIANGLES
    # only the main thread can put back the SIGTERM handler gmsh resets (_start_gmsh): a sweep's
    # worker thread meshes in a child
    if small and threading.current_thread() is threading.main_thread():
        points, triangles, surface = _upper_half(layout, mesh_size, resolve_cells)
    else:
        points, triangles, surface = _upper_half_in_child(layout, mesh_size, resolve_cells, path)
    mesh = _finish(layout, points, triangles, surface, float(mesh_size))
    # Written under a temporary name and renamed, so a crash never leaves a torn cache entry; a write
    # that fails (a full disk) costs the next run the meshing, never this run
    try:
        with _temporary(path) as tmp:
            with tmp.open("wb") as fh:
                np.savez(fh, points=mesh.points, triangles=mesh.triangles,
                         cell_id=mesh.cell_id, cap=mesh.cap, front=mesh.front)
            os.replace(tmp, path)
    except OSError as err:
        if err.errno is None:
            raise
        uncached(err, path)
    return mesh


@contextmanager
def _temporary(target: Path) -> Iterator[Path]:
    """A new file beside ``target`` named as this process's (``llpmodel.coupling.run.output.owned_prefix``, suffix
    ``.part``), removed on leaving unless renamed away: none is left after an error or Ctrl-C, and
    one left by a killed process is removed by the next :func:`llp_mesh` of the same entry.  Its
    permissions are the umask's (``llpmodel.coupling.run.output.shared``), so colleagues can read the cache."""
    from llpmodel.coupling.files import owned_prefix, shared

    fd, name = tempfile.mkstemp(prefix=owned_prefix(target), suffix=".part", dir=target.parent)
    try:
        try:
            shared(fd)
        finally:
            os.close(fd)
        yield Path(name)
    finally:
        Path(name).unlink(missing_ok=True)


def _upper_half_in_child(layout: LLPLayout, mesh_size: float, resolve_cells: bool,
                         target: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`_upper_half` in a child process, which is killed on Ctrl-C or SIGTERM.

    The parent waits in the kernel (``communicate``), where a signal interrupts it and its
    Python handler runs at once; gmsh in this process would hold the thread until it ended.
    The child gets the layout's numbers, not the layout (building one takes seconds), and
    returns the arrays through a temporary file beside ``target`` (a failure to write it, in either
    process, is one line: :class:`llpmodel.coupling.files.WriteError`).
    """
    outline = {"L": layout.L, "l": layout.l, "rc": layout.rc, "lf": layout.lf, "lr": layout.lr,
               "px0": layout.px0, "centres": layout.centres.tolist()}
    from llpmodel.coupling.files import write_error

    try:
        with _temporary(target) as tmp:
            job = json.dumps({"outline": outline, "h": float(mesh_size), "cells": bool(resolve_cells),
                              "out": str(tmp), "parent": os.getpid(), "path": sys.path})
            # the parent's path first, so that the child imports the same numpy and gmsh; site runs too,
            # since an editable install finds the package through a hook that site installs
            proc = subprocess.Popen([sys.executable, "-c", _CHILD, job],
                                    stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
            try:
                _, err = proc.communicate()
            except BaseException:
                proc.kill()
                proc.wait()
                raise
            if proc.returncode != 0:
                why = (err.decode(errors="replace").strip().splitlines() or [""])[-1]
                if (failed := re.match(r"\w+Error: \[Errno (\d+)\]", why)) is not None:
                    code = int(failed.group(1))
                    raise OSError(code, os.strerror(code), str(tmp))
                if proc.returncode < 0:
                    why = f"killed by {signal.Signals(-proc.returncode).name}"
                raise RuntimeError(f"meshing the LLP at h = {float(mesh_size):g} µm failed: {why}")
            with np.load(tmp) as data:
                return data["points"], data["triangles"], data["surface"]
    except OSError as err:       # the child's arrays come through the cache folder: no room, no mesh
        if err.errno is None:
            raise
        raise write_error(err, target, "no mesh was made: the mesher's arrays pass through its cache "
                                       "folder (LLP_CACHE_DIR)") from None


#: The child's program: the parent's path, then :func:`_child`.
_CHILD = ("import json, sys; job = json.loads(sys.argv[1]); sys.path[:0] = job['path']; "
          "from llpmodel.coupling.llp.mesh import _child; _child(job)")


@dataclass(frozen=True)
class _Outline:
    """What :func:`_upper_half_geometry` reads of a layout, as the child gets it."""

    L: float
    l: float
    rc: float
    lf: float
    lr: float
    px0: float
    centres: np.ndarray


def _child(job: dict[str, Any]) -> None:
    """Mesh the upper half for the parent (:func:`_upper_half_in_child`) and write the arrays."""
    # The parent stops this process (a terminal's Ctrl-C reaches both): no traceback of its own.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if sys.platform.startswith("linux"):
        import ctypes

        ctypes.CDLL(None).prctl(1, signal.SIGKILL)          # PR_SET_PDEATHSIG: die with a killed parent
    if os.getppid() != job["parent"]:
        return                                               # the parent died before the line above
    raw = job["outline"]
    outline = _Outline(**{**raw, "centres": np.array(raw["centres"], dtype=float).reshape(-1, 2)})
    points, triangles, surface = _upper_half(outline, job["h"], job["cells"])
    with open(job["out"], "wb") as fh:
        np.savez(fh, points=points, triangles=triangles, surface=surface)


def build_mesh(layout: LLPLayout, mesh_size: float, resolve_cells: bool = True) -> LLPMesh:
    """Mesh the upper half with gmsh (OpenCASCADE kernel) in this process, label it, reflect it."""
    points, triangles, surface = _upper_half(layout, mesh_size, resolve_cells)
    return _finish(layout, points, triangles, surface, float(mesh_size))


def _upper_half(outline: LLPLayout | _Outline, mesh_size: float,
                resolve_cells: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """gmsh's triangles of the upper half: nodes, triangles and each triangle's surface tag."""
    import gmsh

    _start_gmsh(gmsh)
    try:
        gmsh.model.add("llp")
        _upper_half_geometry(outline, resolve_cells)
        gmsh.option.setNumber("Mesh.MeshSizeMax", float(mesh_size))
        gmsh.option.setNumber("Mesh.MeshSizeFromCurvature", 0)
        gmsh.option.setNumber("Mesh.RandomSeed", 1)
        gmsh.model.mesh.generate(2)
        return _collect(gmsh)
    finally:
        gmsh.finalize()


def _start_gmsh(gmsh) -> None:
    """gmsh initialised, quiet and single-threaded, with this process's signal handling kept.

    ``gmsh.initialize`` resets signals to their default action in C, where Python cannot see it:
    SIGTERM (``llp``'s handler, a stop like Ctrl-C's that removes the run folder, was gone for the rest
    of the process, and a SIGTERM after the first meshing killed it, leaving its ``.partial`` folder)
    and SIGPIPE, which Python ignores so that a write to a closed pipe or socket is an error: after a
    mesh made in the process, such a write killed it outright and silently (``llp run | head``, a
    worker's socket to a scheduler gone, a test worker of the suite writing to a FIFO).  So every
    handler Python has set is set again; outside the main thread, where Python sets none, SIGPIPE
    is ignored again through the C library.  ``interruptible=False`` leaves SIGINT to Python.
    """
    in_main = threading.current_thread() is threading.main_thread()
    settable = signal.valid_signals() - {signal.SIGKILL, signal.SIGSTOP}
    kept = {s: signal.getsignal(s) for s in settable} if in_main else {}
    pipe = signal.getsignal(signal.SIGPIPE)
    gmsh.initialize(interruptible=False)
    for s, handler in kept.items():
        if handler is not None:
            signal.signal(s, handler)
    if not in_main and pipe is signal.SIG_IGN:
        ctypes.CDLL(None).signal(signal.SIGPIPE, ctypes.c_void_p(1))          # SIG_IGN
    gmsh.option.setNumber("General.Terminal", 0)
    gmsh.option.setNumber("General.NumThreads", 1)


def _finish(layout: LLPLayout, points: np.ndarray, triangles: np.ndarray, surface: np.ndarray,
            h: float) -> LLPMesh:
    """The whole mesh from gmsh's upper half: labelled, then reflected."""
    cell_id, cap, front = _label(layout, points, triangles, surface)
    return _reflect(layout, points, triangles, cell_id, cap, front, h)


def _upper_half_geometry(layout: LLPLayout | _Outline, resolve_cells: bool) -> None:
    import gmsh

    occ = gmsh.model.occ
    ellipse = occ.addDisk(0, 0, 0, layout.L, layout.l)
    box = occ.addRectangle(-layout.L - 1, 0, 0, 2 * layout.L + 2, layout.l + 1)
    half, _ = occ.intersect([(2, ellipse)], [(2, box)])
    upper = [(cx, cy) for cx, cy in layout.centres if cy >= 0] if resolve_cells else []
    discs = [(2, occ.addDisk(cx, cy, 0, layout.rc, layout.rc)) for cx, cy in upper]

    def segment(x: float, y0: float, y1: float) -> tuple[int, int]:
        return (1, occ.addLine(occ.addPoint(x, y0, 0), occ.addPoint(x, y1, 0)))

    chords = [segment(layout.px0, 0.0, layout.l)]
    for cx, cy in upper:
        for dx in (layout.lf, -layout.lr):
            half_width = np.sqrt(layout.rc**2 - dx**2)
            chords.append(segment(cx + dx, max(cy - half_width, 0.0), cy + half_width))
    occ.fragment(half, discs + chords)
    occ.synchronize()

    def outside(dim: int, tag: int) -> bool:
        x, y, _ = occ.getCenterOfMass(dim, tag)
        return (x / layout.L) ** 2 + (y / layout.l) ** 2 > 1.0 or y < 0.0

    occ.remove([e for e in gmsh.model.getEntities(2) if outside(*e)], recursive=True)
    occ.synchronize()
    bounding = {abs(t) for e in gmsh.model.getEntities(2)
                for _, t in gmsh.model.getBoundary([e], oriented=False)}
    stray = [e for e in gmsh.model.getEntities(1) if e[1] not in bounding and outside(*e)]
    occ.remove(stray, recursive=True)
    occ.synchronize()


def _collect(gmsh) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Nodes, triangles and the gmsh surface tag of each triangle."""
    tags, xyz, _ = gmsh.model.mesh.getNodes()
    index = np.zeros(int(tags.max()) + 1, dtype=np.int64)
    index[tags.astype(np.int64)] = np.arange(tags.size)
    points = xyz.reshape(-1, 3)[:, :2].copy()
    tris, surface = [], []
    for _, tag in gmsh.model.getEntities(2):
        types, _, conn = gmsh.model.mesh.getElements(2, tag)
        for etype, c in zip(types, conn):
            if etype != 2:
                raise RuntimeError(f"gmsh produced element type {etype}, expected 3-node triangles")
            t = index[c.astype(np.int64)].reshape(-1, 3)
            tris.append(t)
            surface.append(np.full(len(t), tag))
    triangles = np.concatenate(tris)
    # Unused nodes (curve ends of removed pieces) are dropped so every node belongs to a triangle.
    used = np.unique(triangles)
    remap = np.full(points.shape[0], -1, dtype=np.int64)
    remap[used] = np.arange(used.size)
    return points[used], remap[triangles], np.concatenate(surface)


def _label(layout: LLPLayout, points: np.ndarray, triangles: np.ndarray,
           surface: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Label each gmsh surface by the majority of its triangles' centroids.

    A single centroid can fall on the wrong side of a curved boundary (the
    chord of an arc cuts the disc); a whole surface lies in one region, so the
    majority vote is exact.
    """
    centroids = points[triangles].mean(axis=1)
    raw_cell = layout.cell_of(centroids)
    raw_cap = layout.cap_of(centroids, raw_cell)
    raw_front = centroids[:, 0] > layout.px0
    cell_id = np.empty_like(raw_cell)
    cap = np.empty_like(raw_cap)
    front = np.empty_like(raw_front)
    for tag in np.unique(surface):
        sel = surface == tag
        cell_id[sel] = np.bincount(raw_cell[sel] + 1).argmax() - 1
        cap[sel] = np.bincount(raw_cap[sel] + 1).argmax() - 1
        front[sel] = raw_front[sel].mean() > 0.5
    return cell_id, cap, front


def _reflect(layout: LLPLayout, points: np.ndarray, triangles: np.ndarray,
             cell_id: np.ndarray, cap: np.ndarray, front: np.ndarray, h: float) -> LLPMesh:
    """Mirror the upper half about y = 0, sharing the nodes on the axis."""
    on_axis = np.abs(points[:, 1]) < 1e-9 * max(1.0, np.abs(points).max())
    points = points.copy()
    points[on_axis, 1] = 0.0
    n = points.shape[0]
    image = np.where(on_axis, np.arange(n), n + np.cumsum(~on_axis) - 1)
    mirrored = points[~on_axis] * np.array([1.0, -1.0])
    all_points = np.vstack([points, mirrored])
    # Reversed vertex order keeps the mirrored triangles counter-clockwise.
    upper = _counter_clockwise(points, triangles)
    lower = image[upper][:, ::-1]
    mirror = _mirror_index(layout.centres)
    lower_cells = np.where(cell_id >= 0, mirror[np.maximum(cell_id, 0)], -1)
    return LLPMesh(
        points=all_points,
        triangles=np.vstack([upper, lower]),
        cell_id=np.concatenate([cell_id, lower_cells]),
        cap=np.concatenate([cap, cap]),
        front=np.concatenate([front, front]),
        mesh_size=h,
    )


def _counter_clockwise(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    p = points[triangles]
    d1, d2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    clockwise = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0] < 0
    out = triangles.copy()
    out[clockwise] = out[clockwise][:, ::-1]
    return out


def _mirror_index(centres: np.ndarray) -> np.ndarray:
    """Index of the cell whose centre is the reflection (x, -y) of each cell's."""
    key = {(round(x, 9), round(y, 9)): k for k, (x, y) in enumerate(centres)}
    return np.array([key[(round(x, 9), round(-y, 9) + 0.0)] for x, y in centres])


def single_cell_mesh(rc: float, lf: float, lr: float, mesh_size: float) -> LLPMesh:
    """One disc cell (radius rc, centre 0) with its cap chords resolved; no ECM.

    For single-cell experiments (the inchworm of Eq. 6 in isolation).
    """
    import gmsh

    _start_gmsh(gmsh)
    try:
        gmsh.model.add("cell")
        occ = gmsh.model.occ
        disc = occ.addDisk(0, 0, 0, rc, rc)
        chords = []
        for x in (lf, -lr):
            w = np.sqrt(rc**2 - x**2)
            chords.append((1, occ.addLine(occ.addPoint(x, -w, 0), occ.addPoint(x, w, 0))))
        occ.fragment([(2, disc)], chords)
        occ.synchronize()
        gmsh.option.setNumber("Mesh.MeshSizeMax", float(mesh_size))
        gmsh.option.setNumber("Mesh.MeshSizeFromCurvature", 0)
        gmsh.model.mesh.generate(2)
        points, triangles, _ = _collect(gmsh)
    finally:
        gmsh.finalize()
    triangles = _counter_clockwise(points, triangles)
    cx = points[triangles].mean(axis=1)[:, 0]
    cap = np.where(cx > lf, 1, np.where(cx < -lr, -1, 0))
    n = triangles.shape[0]
    return LLPMesh(points=points, triangles=triangles, cell_id=np.zeros(n, dtype=np.int64),
                   cap=cap, front=np.zeros(n, dtype=bool), mesh_size=float(mesh_size))
