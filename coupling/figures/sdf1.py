"""Figures of the SDF-1 gradient (docs/sdf1.md and each SDF-1 run's ``sdf1.png``): kymographs, profiles, distances."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def _kymographs(ax_S, ax_s, t_h: np.ndarray, x_axis: np.ndarray, S_axis: np.ndarray, row_x: np.ndarray,
                s_rows: np.ndarray, half_length: float, title: str) -> tuple:
    """S along the LLP's axis and the rows' mean signal s against time; the LLP's ends as dashed lines.
    Both on [0, 1], so one colour bar per quantity serves every case: the two images are returned for it."""
    m_S = ax_S.pcolormesh(x_axis, t_h, S_axis, vmin=0.0, vmax=1.0, cmap="viridis", shading="nearest")
    for x in (-half_length, half_length):
        ax_S.axvline(x, color="w", ls="--", lw=0.7)
    ax_S.set_title(f"{title}: S on the axis", fontsize=8)
    ax_S.set_xlabel("x (µm; bow at right)")
    ax_S.set_ylabel("time (h)")
    m_s = ax_s.pcolormesh(row_x, t_h, s_rows, vmin=0.0, vmax=1.0, cmap="magma", shading="nearest")
    ax_s.set_title("s = c4 S, row means", fontsize=8)
    ax_s.set_xlabel("row centre x (µm)")
    return m_S, m_s


def run_png(path: Path, t_s: np.ndarray, x_axis: np.ndarray, S_axis: np.ndarray, row_x: np.ndarray,
            s_rows: np.ndarray, half_length: float, title: str) -> None:
    """One run's kymographs."""
    fig, (a, b) = plt.subplots(1, 2, figsize=(9, 4), constrained_layout=True)
    for m, ax, label in zip(_kymographs(a, b, np.asarray(t_s) / 3600.0, x_axis, S_axis, row_x, s_rows, half_length,
                                        title), (a, b), ("S", "s")):
        fig.colorbar(m, ax=ax, fraction=0.05, label=label)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def kymographs_png(path: Path, runs: Mapping[str, dict[str, np.ndarray]], row_x: np.ndarray,
                   half_length: float) -> None:
    """Every case's kymographs, one row each (``runs``: name -> t_s, x_axis, S_axis, s_rows)."""
    fig, axes = plt.subplots(len(runs), 2, figsize=(9, 2.6 * len(runs)), constrained_layout=True, squeeze=False)
    for (a, b), (name, r) in zip(axes, runs.items()):
        images = _kymographs(a, b, np.asarray(r["t_s"]) / 3600.0, r["x_axis"], r["S_axis"], row_x, r["s_rows"],
                             half_length, name)
    for column, m, label in zip(axes.T, images, ("S", "s = c4 S")):
        fig.colorbar(m, ax=list(column), fraction=0.03, label=label)
    fig.savefig(path, dpi=100)
    plt.close(fig)


def profiles_png(path: Path, runs: Mapping[str, dict[str, np.ndarray]], row_x: np.ndarray) -> None:
    """The rows' mean S and s at the end of each run against the rows' x, with the straight line through S."""
    fig, (a, b) = plt.subplots(1, 2, figsize=(9, 3.6), constrained_layout=True)
    for name, r in runs.items():
        S = r["S_rows"][-1]
        line, = a.plot(row_x, S, "o-", ms=3, lw=1, label=name)
        a.plot(row_x, np.polyval(np.polyfit(row_x, S, 1), row_x), ":", color=line.get_color(), lw=0.8)
        b.plot(row_x, r["s_rows"][-1], "o-", ms=3, lw=1, color=line.get_color())
    a.set_xlabel("row centre x (µm; bow at right)")
    a.set_ylabel("S at the end (row means; dotted: straight line)")
    b.set_xlabel("row centre x (µm)")
    b.set_ylabel("s = c4 S at the end")
    a.legend(fontsize=7)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def distances_png(path: Path, with_sdf1: Mapping[str, float | None], without: Mapping[str, float | None]) -> None:
    """The day's bow distance of each case with SDF-1 beside the same case without it."""
    names = list(with_sdf1)
    x = np.arange(len(names))
    fig, ax = plt.subplots(figsize=(8, 3.6), constrained_layout=True)
    ax.bar(x - 0.2, [without.get(n) or 0.0 for n in names], 0.4, label="without SDF-1", color="0.6")
    ax.bar(x + 0.2, [with_sdf1[n] or 0.0 for n in names], 0.4, label="with SDF-1", color="tab:green")
    ax.set_xticks(x, names, rotation=20, fontsize=8)
    ax.set_ylabel("bow displacement in the day (µm)")
    ax.legend(fontsize=8)
    fig.savefig(path, dpi=110)
    plt.close(fig)
