"""Triangular mesh of the LLP ellipse, made with gmsh's Python API and cached.

The mesh resolves every cell boundary (disc arc clipped by the ellipse), the
front/rear line px = px0 (Eq. 14) and the chords that bound each cell's frontal
and rear adhesion caps (Eq. 12), so every triangle lies wholly in one region.
It is mirror-symmetric about the x axis by construction: the upper half is
meshed and reflected.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from coupling.geometry import LLPLayout

#: Bumped whenever the meshing recipe changes, so stale cache entries are never reused.
MESH_RECIPE = 1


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


def cache_dir() -> Path:
    """Where meshes are cached: $LLP_CACHE_DIR, else ~/.cache/llp/meshes."""
    env = os.environ.get("LLP_CACHE_DIR")
    return Path(env) if env else Path.home() / ".cache" / "llp" / "meshes"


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
    mesh for convergence studies of the chemistry.
    """
    if not (np.isfinite(mesh_size) and mesh_size > 0):
        raise ValueError(f"mesh size must be a positive number of µm, got {mesh_size!r}")
    folder = cache_dir() if cache is None else cache
    path = folder / f"llp-{mesh_key(layout, mesh_size, resolve_cells)}.npz"
    if path.exists():
        with np.load(path) as data:
            return LLPMesh(mesh_size=float(mesh_size), **{k: data[k] for k in data.files})
    mesh = build_mesh(layout, mesh_size, resolve_cells)
    folder.mkdir(parents=True, exist_ok=True)
    # Written under a temporary name and renamed, so a crash never leaves a torn cache entry.
    fd, tmp = tempfile.mkstemp(dir=folder, suffix=".npz")
    os.close(fd)
    np.savez(tmp, points=mesh.points, triangles=mesh.triangles,
             cell_id=mesh.cell_id, cap=mesh.cap, front=mesh.front)
    os.replace(tmp, path)
    return mesh


def build_mesh(layout: LLPLayout, mesh_size: float, resolve_cells: bool = True) -> LLPMesh:
    """Mesh the upper half with gmsh (OpenCASCADE kernel), label it, reflect it."""
    import gmsh

    gmsh.initialize(interruptible=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.option.setNumber("General.NumThreads", 1)
        gmsh.model.add("llp")
        _upper_half_geometry(layout, resolve_cells)
        gmsh.option.setNumber("Mesh.MeshSizeMax", float(mesh_size))
        gmsh.option.setNumber("Mesh.MeshSizeFromCurvature", 0)
        gmsh.option.setNumber("Mesh.RandomSeed", 1)
        gmsh.model.mesh.generate(2)
        points, triangles, surface = _collect(gmsh)
    finally:
        gmsh.finalize()
    cell_id, cap, front = _label(layout, points, triangles, surface)
    return _reflect(layout, points, triangles, cell_id, cap, front, float(mesh_size))


def _upper_half_geometry(layout: LLPLayout, resolve_cells: bool) -> None:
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

    gmsh.initialize(interruptible=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.option.setNumber("General.NumThreads", 1)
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
