"""Figures and the movie of a coupled run (matplotlib, imageio)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import PolyCollection  # noqa: E402
from matplotlib.tri import Triangulation  # noqa: E402

from llpmodel.coupling.figures import chem as figures  # noqa: E402
from llpmodel.coupling.llp.mesh import LLPMesh  # noqa: E402


def _polarity_line(ax, polarity_h: float | None, unit: float = 1.0) -> None:
    if polarity_h is not None:
        ax.axvline(polarity_h * unit, color="k", ls="--", lw=0.8)
        ax.text(polarity_h * unit, ax.get_ylim()[1], f" polarity {polarity_h:.2f} h", va="top", fontsize=7)


def bow_png(path: Path, summary: dict[str, Any], title: str) -> None:
    """Bow displacement and mean von Mises stress against time, the polarity time marked."""
    t = np.asarray(summary["t_s"]) / 3600.0
    bow = np.asarray(summary["bow_x_um"])
    pc = summary["per_cycle"]
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7, 5), sharex=True, constrained_layout=True)
    a1.plot(t, bow - bow[0], lw=0.8)
    a1.set_ylabel("bow displacement (µm)")
    a1.set_title(f"{title}\n{summary['bow_displacement_um']:.0f} µm in {t[-1]:.1f} h", fontsize=9)
    _polarity_line(a1, summary["polarity"]["time_h"])
    a2.plot(np.asarray(pc["t_s"]) / 3600.0, pc["von_mises_llp"], lw=0.8, color="tab:red")
    a2.set_ylabel("mean von Mises (Pa)\n(cycle mean)")
    a2.set_xlabel("time (h)")
    fig.savefig(path, dpi=110)
    plt.close(fig)


def deformed_png(path: Path, mesh: LLPMesh, frames: list[dict[str, Any]], kind: str, title: str,
                 panels: int = 4) -> None:
    """The deformed LLP at up to four snapshots, coloured by the active c4 or by von Mises stress.

    White ticks: the direction of the largest principal stress, one per cell.
    """
    if not frames:
        return
    pick = [frames[i] for i in np.unique(np.linspace(0, len(frames) - 1, min(panels, len(frames))).round().astype(int))]
    if kind == "c4":
        shapes = CellOutlines.of(mesh)
        label = "c4 scaling each cell (ECM: grey)"
    else:
        values = [1e3 * f["von_mises"] for f in pick]
        vmax = max(float(np.percentile(v, 99)) for v in values)
        label = "von Mises stress (Pa)"
    fig, axes = plt.subplots(len(pick), 1, figsize=(8, 2.1 * len(pick) + 0.6), constrained_layout=True,
                             squeeze=False)
    image = None
    cells = mesh.cell_id >= 0
    for k, (ax, f) in enumerate(zip(axes[:, 0], pick)):
        x = f["x"]
        if kind == "c4":
            image = shapes.add_to(ax, x, f["c4_cell"])[1]
            ax.autoscale_view()
        else:
            image = ax.tripcolor(Triangulation(x[:, 0], x[:, 1], mesh.triangles), facecolors=values[k],
                                 vmin=0.0, vmax=vmax, cmap="viridis")
        centre = x[mesh.triangles].mean(axis=1)
        per_cell = np.bincount(mesh.cell_id[cells], minlength=mesh.cell_id.max() + 1)
        cx = np.bincount(mesh.cell_id[cells], weights=centre[cells, 0]) / per_cell
        cy = np.bincount(mesh.cell_id[cells], weights=centre[cells, 1]) / per_cell
        ang = np.arctan2(np.bincount(mesh.cell_id[cells], weights=np.sin(2 * f["angle"][cells])),
                         np.bincount(mesh.cell_id[cells], weights=np.cos(2 * f["angle"][cells]))) / 2
        ax.quiver(cx, cy, np.cos(ang), np.sin(ang), color="w", pivot="mid", headwidth=0, headlength=0,
                  headaxislength=0, scale=40, width=0.003)
        ax.set_aspect("equal")
        pol = f["polarity_time"]
        state = "coordinated wave" if pol is not None and f["t_s"] >= pol else "uncoordinated"
        ax.set_title(f"t = {f['t_s'] / 3600:.2f} h ({state}); x from {x[:, 0].min():.0f} to "
                     f"{x[:, 0].max():.0f} µm", fontsize=8)
        ax.set_xlabel("x (µm)", fontsize=8)
    fig.colorbar(image, ax=axes[:, 0], shrink=0.8, label=label)
    fig.suptitle(title, fontsize=10)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def alignment_png(path: Path, summary: dict[str, Any], title: str) -> None:
    """How well the principal stresses align with the migration axis, per cycle."""
    pc = summary["per_cycle"]
    t = np.asarray(pc["t_s"]) / 3600.0
    fig, ax = plt.subplots(figsize=(7, 3.2), constrained_layout=True)
    ax.plot(t, pc["alignment_axis"], lw=0.8, label="principal axes along x, y (1) vs at 45° (0)")
    ax.plot(t, pc["alignment_x"], lw=0.8, label="largest principal stress along x (+1) or y (-1)")
    ax.plot(t, pc["coordinated_fraction"], lw=0.8, color="k", alpha=0.5, label="fraction of cells coordinated")
    ax.set_ylim(-1.05, 1.05)
    ax.set_xlabel("time (h)")
    ax.legend(fontsize=7, loc="lower right")
    ax.set_title(title, fontsize=9)
    _polarity_line(ax, summary["polarity"]["time_h"])
    fig.savefig(path, dpi=110)
    plt.close(fig)


def region_means_png(path: Path, series: dict[str, list[float]], polarity_h: float | None, title: str) -> None:
    figures.region_means_png(path, series, polarity_h, "", title)


def outline(triangles: np.ndarray) -> np.ndarray:
    """The nodes, in order, of the one closed boundary of a simply connected set of triangles."""
    edges = np.sort(np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]]), axis=1)
    unique, count = np.unique(edges, axis=0, return_counts=True)
    boundary = unique[count == 1]
    neighbours: dict[int, list[int]] = {}
    for a, b in boundary.tolist():
        neighbours.setdefault(a, []).append(b)
        neighbours.setdefault(b, []).append(a)
    loop, previous = [int(boundary[0, 0])], -1
    while len(loop) <= len(boundary):
        here = neighbours[loop[-1]]
        if len(here) != 2:
            break
        loop.append(here[1] if here[0] == previous else here[0])
        previous = loop[-2]
        if loop[-1] == loop[0]:
            break
    if loop[-1] != loop[0] or len(loop) != len(boundary) + 1:
        raise ValueError("the triangles are not bounded by one simple loop")
    return np.asarray(loop[:-1])


@dataclass(frozen=True)
class CellOutlines:
    """The LLP's outline and every cell's, as node loops: how the c4 pictures draw the LLP.

    Every cell has one c4, so each is drawn as its filled outline over the LLP's outline in
    grey: the picture its triangles make, from one polygon a cell instead of every triangle
    (a day's 96 movie frames: 5.2 s, docs/benchmarks.md)."""

    whole: np.ndarray
    cells: list[np.ndarray]

    @classmethod
    def of(cls, mesh: LLPMesh) -> CellOutlines:
        return cls(outline(mesh.triangles),
                   [outline(mesh.triangles[mesh.cell_id == k]) for k in range(int(mesh.cell_id.max()) + 1)])

    def add_to(self, ax, x: np.ndarray, c4: np.ndarray) -> tuple[PolyCollection, PolyCollection]:
        """The grey LLP and its cells coloured by ``c4`` (0 to 1, magma) at positions ``x``, added to ``ax``."""
        llp = PolyCollection([x[self.whole]], facecolors=[plt.get_cmap("Greys")(0.25)], edgecolors="none")
        cells = PolyCollection([x[loop] for loop in self.cells], array=np.asarray(c4, float), cmap="magma",
                               edgecolors="none")
        cells.set_clim(0, 1)
        ax.add_collection(llp)
        ax.add_collection(cells)
        return llp, cells

    def move(self, llp: PolyCollection, cells: PolyCollection, x: np.ndarray, c4: np.ndarray) -> None:
        """Put the layers of :meth:`add_to` at positions ``x`` with ``c4``."""
        llp.set_verts([x[self.whole]])
        cells.set_verts([x[loop] for loop in self.cells])
        cells.set_array(np.asarray(c4, float))


def movie(path: Path, mesh: LLPMesh, frames: list[tuple[float, np.ndarray, np.ndarray, float | None]],
          title: str) -> str | None:
    """The deformed LLP coloured by the active c4, the view following it; MP4, or GIF without ffmpeg."""
    import imageio.v2 as imageio

    if not frames:
        return None
    shapes = CellOutlines.of(mesh)
    images = []
    fig, ax = plt.subplots(figsize=(6.4, 2.4), dpi=100)
    ax.set_aspect("equal")
    ax.set_ylim(-40, 40)
    llp, cells = shapes.add_to(ax, frames[0][1], frames[0][2])
    for t, x, c4, pol in frames:
        shapes.move(llp, cells, x, c4)
        mid = float(x[:, 0].mean())
        ax.set_xlim(mid - 110, mid + 110)
        state = "coordinated" if pol is not None and t >= pol else "uncoordinated"
        ax.set_title(f"{title[:60]}   t = {t / 3600:5.2f} h   centre x = {mid:6.0f} µm   ({state})", fontsize=7)
        fig.canvas.draw()
        images.append(np.asarray(fig.canvas.buffer_rgba())[..., :3].copy())
    plt.close(fig)
    try:
        # ffmpeg's own lines would reach the user's terminal beside llp's one line (a full disk
        # printed two); a failure still raises here
        imageio.mimwrite(path, images, fps=12, macro_block_size=1, ffmpeg_log_level="quiet")
        return path.name
    except OSError:
        raise              # the disk, not the backend: no GIF to try
    except Exception:      # no ffmpeg backend on this machine: a GIF instead
        gif = path.with_suffix(".gif")
        imageio.mimwrite(gif, images, duration=1 / 12)
        return gif.name
