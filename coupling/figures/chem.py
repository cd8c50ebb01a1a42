"""PNG figures of chemistry runs (matplotlib, no screen needed)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.tri import Triangulation  # noqa: E402

from llpmodel.chem.model import SPECIES  # noqa: E402

LABELS = {"W": "W (Wnt/β-catenin)", "F": "F (FGF)", "c4": "c4 (cxcr4b)", "c7": "c7 (cxcr7b)"}


def _species_row(axes, tri: Triangulation, state: dict[str, np.ndarray], px0: float,
                 with_titles: bool = True):
    image = None
    for ax, s in zip(axes, SPECIES):
        u = np.asarray(state[s])
        # Shared 0-1 scale: a near-uniform field must look uniform, not polarised.
        image = ax.tripcolor(tri, facecolors=u, vmin=0.0, vmax=1.0, cmap="jet", shading="flat")
        ax.axvline(px0, color="w", lw=0.8, ls="--")
        ax.set_aspect("equal")
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_title((LABELS[s] + "\n" if with_titles else "") + f"min {u.min():.3f}  max {u.max():.3f}",
                     fontsize=8)
    return image


def species_png(path: Path, points: np.ndarray, triangles: np.ndarray,
                state: dict[str, np.ndarray], px0: float, title: str) -> None:
    """The four species on one shared 0-1 colour scale, actual range on each panel."""
    tri = Triangulation(points[:, 0], points[:, 1], triangles)
    fig, axes = plt.subplots(2, 2, figsize=(9, 4.2), constrained_layout=True)
    image = _species_row(axes.ravel(), tri, state, px0)
    fig.colorbar(image, ax=axes, shrink=0.8, label="normalised concentration")
    fig.suptitle(title, fontsize=10)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def region_means_png(path: Path, series: dict[str, list[float]], polarity_h: float | None,
                     reading: str, title: str) -> None:
    """Front (solid) and rear (dashed) means of each species against time."""
    t = np.asarray(series["t_h"])
    fig, ax = plt.subplots(figsize=(7, 4), constrained_layout=True)
    for s, colour in zip(SPECIES, ("tab:red", "tab:blue", "tab:green", "tab:purple")):
        ax.plot(t, series[f"{s}_front"], color=colour, label=f"{s} front")
        ax.plot(t, series[f"{s}_rear"], color=colour, ls="--", label=f"{s} rear")
    if polarity_h is not None:
        ax.axvline(polarity_h, color="k", lw=0.8)
        ax.text(polarity_h, 1.02, f" polarity ({reading}) {polarity_h:.2f} h", fontsize=8, va="bottom")
    ax.set_xlabel("time since 20 hpf (h)")
    ax.set_ylabel("region mean")
    ax.set_ylim(-0.02, 1.08)
    ax.set_xlim(0, t.max() if t.size else 1)
    ax.legend(ncol=4, fontsize=7, loc="lower right")
    ax.set_title(title, fontsize=10)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def comparison_png(path: Path, points: np.ndarray, triangles: np.ndarray,
                   runs: Sequence[tuple[str, dict[str, np.ndarray], float | None]], px0: float,
                   hours: float) -> None:
    """Embryos (rows) by species (columns) at the end, as the paper's Fig. 4 columns 2-5."""
    tri = Triangulation(points[:, 0], points[:, 1], triangles)
    fig, axes = plt.subplots(len(runs), 4, figsize=(12, 1.35 * len(runs) + 0.8),
                             constrained_layout=True, squeeze=False)
    image = None
    for k, (name, state, polarity_h) in enumerate(runs):
        image = _species_row(axes[k], tri, state, px0, with_titles=(k == 0))
        when = "never" if polarity_h is None else f"{polarity_h:.2f} h"
        axes[k, 0].set_ylabel(f"{name}\npolarity {when}", fontsize=8)
    fig.colorbar(image, ax=axes, shrink=0.8, label="normalised concentration")
    fig.suptitle(f"Species at t = {hours:g} h (shared 0-1 scale)", fontsize=10)
    fig.savefig(path, dpi=110)
    plt.close(fig)
