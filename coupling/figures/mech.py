"""PNG figures of mechanics runs: the deformed LLP coloured by stress, bow against time."""

from __future__ import annotations

import gc
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.tri import Triangulation  # noqa: E402

from llpmodel.coupling.llp.mesh import LLPMesh  # noqa: E402


def deformed_png(path: Path, mesh: LLPMesh, frames: list[dict[str, Any]], title: str,
                 panels: int = 4) -> None:
    """Up to ``panels`` snapshots, deformed, coloured by von Mises stress (Pa), cell outlines."""
    pick = [frames[i] for i in np.unique(np.linspace(0, len(frames) - 1, min(panels, len(frames))).round().astype(int))]
    vmax = max(1e3 * np.percentile(f["von_mises"], 99) for f in pick)
    fig, axes = plt.subplots(len(pick), 1, figsize=(8, 2.1 * len(pick) + 0.6), constrained_layout=True,
                             squeeze=False)
    image = None
    for ax, f in zip(axes[:, 0], pick):
        x = f["x"]
        tri = Triangulation(x[:, 0], x[:, 1], mesh.triangles)
        image = ax.tripcolor(tri, facecolors=1e3 * f["von_mises"], vmin=0, vmax=vmax, cmap="viridis")
        ecm = mesh.cell_id < 0
        ax.triplot(Triangulation(x[:, 0], x[:, 1], mesh.triangles[ecm]), color="w", lw=0.1, alpha=0.4)
        ax.set_aspect("equal")
        ax.set_title(f"t = {f['t_s']:.0f} s   (x from {x[:, 0].min():.1f} to {x[:, 0].max():.1f} µm)", fontsize=8)
        ax.set_xlabel("x (µm)", fontsize=8)
    fig.colorbar(image, ax=axes[:, 0], shrink=0.8, label="von Mises stress (Pa)")
    fig.suptitle(title, fontsize=10)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    # tripcolor leaves one Path a triangle a panel in reference cycles (2.1 million objects at
    # h = 0.2 µm): collected here, in the run, not for seconds after its last line at exit
    gc.collect()


def bow_png(path: Path, summary: dict[str, Any], title: str) -> None:
    t = np.asarray(summary["t_s"])
    bow = np.asarray(summary["bow_x_um"])
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7, 5), sharex=True, constrained_layout=True)
    a1.plot(t, bow - bow[0], lw=0.8)
    a1.set_ylabel("bow displacement (µm)")
    a1.set_title(f"{title}: {summary['bow_displacement_um']:.2f} µm in {summary['cycles']} cycles", fontsize=10)
    a2.plot(t, summary["mean_stress_pa"], lw=0.8, color="tab:red")
    a2.set_ylabel("mean von Mises (Pa)")
    a2.set_xlabel("time (s)")
    fig.savefig(path, dpi=110)
    plt.close(fig)
