"""The calibration's figures (docs/calibration.md): Sobol' indices, implausibility projections, emulator checks."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def sobol_png(path: Path, outputs: Sequence[str], inputs: Sequence[str], first: np.ndarray, total: np.ndarray,
              title: str) -> None:
    """Two heat maps, outputs down and inputs across: first-order and total indices, each cell
    printed (``first``, ``total``: arrays of outputs x inputs)."""
    fig, axes = plt.subplots(1, 2, figsize=(4 + 1.1 * len(inputs), 1.4 + 0.36 * len(outputs)), sharey=True)
    for ax, values, name in zip(axes, (first, total), ("first-order S1", "total ST")):
        im = ax.imshow(np.clip(values, 0, 1), cmap="viridis", vmin=0, vmax=1, aspect="auto")
        for (r, c), v in np.ndenumerate(values):
            ax.text(c, r, f"{v:.2f}", ha="center", va="center", fontsize=7,
                    color="white" if v < 0.6 else "black")
        ax.set_xticks(range(len(inputs)), inputs, rotation=45, ha="right", fontsize=8)
        ax.set_yticks(range(len(outputs)), outputs, fontsize=8)
        ax.set_title(name, fontsize=10)
    fig.colorbar(im, ax=axes, shrink=0.6, label="Sobol' index")
    fig.suptitle(title, fontsize=10)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)


def _bins(u: np.ndarray, levels: int, n: int) -> tuple[np.ndarray, int]:
    k = levels or n
    return np.minimum((u * k).astype(int), k - 1), k


def projections_png(path: Path, sample: np.ndarray, score: np.ndarray, names: Sequence[str],
                    levels: Sequence[int], ticks: Sequence[Sequence[str]], cutoff: float, title: str,
                    bins: int = 16) -> None:
    """The minimum-implausibility projections of history matching: for each pair of inputs (below the
    diagonal) the least implausibility over all other inputs in each cell of the pair's grid, and
    above the diagonal the share of each cell not ruled out (the optical depth); on the diagonal the
    least implausibility along one input.  ``ticks``: the two end labels of each input's axis (its
    levels for a categorical one)."""
    d = len(names)
    fig, axes = plt.subplots(d, d, figsize=(1.7 * d, 1.7 * d))
    cmap = plt.get_cmap("RdYlGn_r").copy()
    low = min(float(np.min(score)), cutoff)
    vmax = max(2 * cutoff, low + 1)
    for i in range(d):
        bi, ki = _bins(sample[:, i], levels[i], bins)
        for j in range(d):
            ax = axes[i, j]
            ax.set_xticks([])
            ax.set_yticks([])
            if i == j:
                least = np.full(ki, np.nan)
                for b in range(ki):
                    if np.any(bi == b):
                        least[b] = score[bi == b].min()
                ax.plot((np.arange(ki) + 0.5) / ki, least, "k.-", ms=3, lw=0.8)
                ax.axhline(cutoff, color="C3", lw=0.8, ls="--")
                ax.set_xlim(0, 1)
                ax.set_ylim(0, vmax)
                continue
            bj, kj = _bins(sample[:, j], levels[j], bins)
            cell = bi * kj + bj
            grid = np.full(ki * kj, np.nan)
            if i > j:
                np.fmin.at(grid, cell, score)
                ax.imshow(grid.reshape(ki, kj), origin="lower", cmap=cmap, vmin=0, vmax=vmax,
                          extent=(0, 1, 0, 1), aspect="auto")
            else:
                kept = np.bincount(cell, weights=(score < cutoff).astype(float), minlength=ki * kj)
                count = np.bincount(cell, minlength=ki * kj)
                grid = np.where(count > 0, kept / np.maximum(count, 1), np.nan)
                ax.imshow(grid.reshape(ki, kj), origin="lower", cmap="Blues", vmin=0,
                          vmax=max(float(np.nanmax(grid)) if np.isfinite(grid).any() else 1.0, 1e-9),
                          extent=(0, 1, 0, 1), aspect="auto")
        axes[i, 0].set_ylabel(names[i], fontsize=8)
        axes[-1, i].set_xlabel(f"{names[i]}\n{ticks[i][0]} .. {ticks[i][-1]}", fontsize=7)
    sm = plt.cm.ScalarMappable(cmap=cmap, norm=plt.Normalize(0, vmax))
    fig.colorbar(sm, ax=axes, shrink=0.5, label=f"least implausibility (cut-off {cutoff:g})")
    fig.suptitle(title, fontsize=10)
    fig.savefig(path, dpi=90, bbox_inches="tight")
    plt.close(fig)


def validation_png(path: Path, errors: Mapping[str, np.ndarray], title: str) -> None:
    """Standardised errors of the emulators on the held-out runs, one column per output, with the
    band where 95 % of them belong."""
    names = list(errors)
    fig, ax = plt.subplots(figsize=(2 + 0.45 * len(names), 3.2))
    for k, name in enumerate(names):
        e = errors[name]
        ax.plot(np.full(e.size, k), e, "o", ms=3, color="C0" if np.all(np.abs(e) <= 1.96) else "C3")
    ax.axhspan(-1.96, 1.96, color="0.9", zorder=0)
    ax.axhline(0, color="k", lw=0.6)
    ax.set_xticks(range(len(names)), names, rotation=60, ha="right", fontsize=7)
    ax.set_ylabel("(run - emulator) / sd")
    ax.set_title(title, fontsize=10)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
