"""The calibration's figures (docs/calibration.md): Sobol' indices, implausibility projections, emulator checks."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import TwoSlopeNorm  # noqa: E402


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


def _least(score: np.ndarray, cells: np.ndarray, n: int) -> np.ndarray:
    grid = np.full(n, np.inf)
    np.minimum.at(grid, cells, score)
    return np.where(np.isfinite(grid), grid, np.nan)


def projections_png(path: Path, sample: np.ndarray, score: np.ndarray, names: Sequence[str],
                    levels: Sequence[int], ticks: Sequence[Sequence[str]], cutoff: float, title: str,
                    bins: int = 16) -> None:
    """The minimum-implausibility projections of history matching: for each pair of inputs (below the
    diagonal) the least implausibility over all other inputs in each cell of the pair's grid, green
    below the cut-off and red above; above the diagonal the share of each cell not ruled out (the
    optical depth); on the diagonal the least implausibility along one input, with the cut-off.
    ``ticks``: the two end labels of each input's axis (its levels for a categorical one)."""
    d = len(names)
    cells = [_bins(sample[:, i], levels[i], bins) for i in range(d)]
    pairs = {(i, j): _least(score, cells[i][0] * cells[j][1] + cells[j][0], cells[i][1] * cells[j][1])
             for i in range(d) for j in range(i)}
    top = max([cutoff * 1.5] + [float(np.nanmax(g)) for g in pairs.values() if np.isfinite(g).any()])
    norm = TwoSlopeNorm(vmin=0.0, vcenter=cutoff, vmax=top)
    cmap = plt.get_cmap("RdYlGn_r")
    # squeeze=False: a calibration of one input is one panel, still indexed [i, j]
    fig, axes = plt.subplots(d, d, figsize=(1.7 * max(d, 2), 1.7 * max(d, 2)), squeeze=False)
    for i in range(d):
        bi, ki = cells[i]
        for j in range(d):
            ax = axes[i, j]
            ax.set_xticks([])
            ax.set_yticks([])
            if i == j:
                least = _least(score, bi, ki)
                ax.plot((np.arange(ki) + 0.5) / ki, least, "k.-", ms=3, lw=0.8)
                ax.axhline(cutoff, color="C3", lw=0.8, ls="--")
                ax.set_xlim(0, 1)
                ax.set_ylim(0, 1.1 * max(float(np.nanmax(least)), cutoff))
                ax.set_yticks([0, cutoff])
                ax.tick_params(labelsize=6)
                continue
            bj, kj = cells[j]
            if i > j:
                ax.imshow(pairs[i, j].reshape(ki, kj), origin="lower", cmap=cmap, norm=norm,
                          extent=(0, 1, 0, 1), aspect="auto")
            else:
                cell = bi * kj + bj
                kept = np.bincount(cell, weights=(score < cutoff).astype(float), minlength=ki * kj)
                count = np.bincount(cell, minlength=ki * kj)
                share = np.where(count > 0, kept / np.maximum(count, 1), np.nan)
                ax.imshow(share.reshape(ki, kj), origin="lower", cmap="Blues", vmin=0,
                          vmax=max(float(np.nanmax(share)) if np.isfinite(share).any() else 1.0, 1e-9),
                          extent=(0, 1, 0, 1), aspect="auto")
        axes[i, 0].set_ylabel(names[i], fontsize=8)
        axes[-1, i].set_xlabel(f"{names[i]}\n{ticks[i][0]}\n.. {ticks[i][-1]}", fontsize=6)
    fig.colorbar(plt.cm.ScalarMappable(cmap=cmap, norm=norm), ax=axes, shrink=0.5,
                 label=f"least implausibility (cut-off {cutoff:g}); above the diagonal: share not ruled out")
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
