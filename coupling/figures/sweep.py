"""Figures of a sweep: the day's distance against each swept key, with the spread over seeds."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np


def spread(rows: list[dict[str, Any]], keys: tuple[str, ...]) -> list[dict[str, Any]]:
    """Per combination of the swept values: the seeds' distances as mean, standard deviation and range."""
    groups: dict[tuple, list[float]] = {}
    for r in rows:
        if r["status"] == "complete" and r["distance_um"] is not None:
            groups.setdefault(tuple(r.get(k) for k in keys), []).append(float(r["distance_um"]))
    out = []
    for values, d in groups.items():
        a = np.asarray(d)
        out.append({**dict(zip(keys, values)), "seeds": a.size, "mean_um": float(a.mean()),
                    "std_um": float(a.std(ddof=1)) if a.size > 1 else 0.0,
                    "min_um": float(a.min()), "max_um": float(a.max())})
    return out


def distance_png(path: Path, rows: list[dict[str, Any]], keys: tuple[str, ...], title: str) -> None:
    """One panel per swept key: distance (mean ± sd over seeds, range as a thin bar) at each of its values,
    one line per combination of the other keys.  A sweep of runs that each change some keys (a key a run
    leaves alone is None: the base case's value) is drawn one key at a time: a key's panel shows the base
    run and the runs that change that key alone, its base value labelled "base"."""
    grid = all(r.get(k) is not None for r in rows for k in keys)
    several = 0 if grid else sum(sum(r.get(k) is not None for k in keys) > 1 for r in rows)
    # at most four panels a row; one axis of distance for all where each panel changes one key from one base
    ncols = min(max(len(keys), 1), 4)
    nrows = -(-max(len(keys), 1) // ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(max(6.0, 4.2 * ncols), 3.6 * nrows), squeeze=False,
                             sharey=not grid)
    for ax in axes.flat[len(keys or ("run",)):]:
        ax.set_visible(False)
    for ax, key in zip(axes.flat, keys or ("run",)):
        others = [k for k in keys if k != key]
        panel = rows if grid else [r for r in rows if all(r.get(k) is None for k in others)]
        stats = spread(panel, keys)
        values = list(dict.fromkeys(r.get(key) for r in panel)) if keys else [None]
        if not grid:
            others = []
            values.sort(key=lambda v: v is not None)        # the base first
        x = {v: i for i, v in enumerate(values)}
        # a line between values only where they are magnitudes, not names (a case.chemistry), and in
        # their order: not from the base, whose value the rows do not carry
        style = "-" if grid and all(_magnitude(v) for v in values) else "none"
        lines: dict[tuple, list[dict[str, Any]]] = {}
        for s in stats:
            lines.setdefault(tuple(s[k] for k in others), []).append(s)
        for label, group in lines.items():
            group.sort(key=lambda s: x[s.get(key)])        # no swept key: the one value None
            xs = [x[s.get(key)] for s in group]
            ax.errorbar(xs, [s["mean_um"] for s in group], yerr=[s["std_um"] for s in group], marker="o", ls=style,
                        capsize=3, label=", ".join(f"{k} = {v}" for k, v in zip(others, label)) or None)
            ax.vlines(xs, [s["min_um"] for s in group], [s["max_um"] for s in group], lw=0.8, alpha=0.6)
        stopped = [r for r in panel if r["status"] != "complete" and r.get("distance_um") is not None]
        if stopped:       # where a failed run had got to when it stopped
            ax.scatter([x[r.get(key)] for r in stopped], [float(r["distance_um"]) for r in stopped],
                       marker="x", color="grey", label="failed: distance when it stopped", zorder=3)
        ax.set_xticks(range(len(values)), ["base" if v is None and keys else str(v) for v in values], rotation=20)
        ax.set_xlabel(key)
        ax.set_ylabel("bow displacement (µm)")
        if any(label for label in lines) or stopped:
            ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
    failed = sum(r["status"] != "complete" for r in rows)
    notes = [f"{failed} runs failed"] * bool(failed) + [f"{several} runs changing several keys not drawn"] * bool(several)
    fig.suptitle(title + (f" ({'; '.join(notes)})" if notes else ""), fontsize=10, wrap=True)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _magnitude(value: Any) -> bool:
    """Whether a swept value is a number or a quantity such as "1e3 Pa"."""
    try:
        float(str(value).split()[0])
    except (ValueError, IndexError):
        return False
    return True
