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
    one line per combination of the other keys."""
    stats = spread(rows, keys)
    fig, axes = plt.subplots(1, max(len(keys), 1), figsize=(max(6.0, 4.2 * len(keys)), 3.6), squeeze=False)
    for ax, key in zip(axes[0], keys or ("run",)):
        values = list(dict.fromkeys(r.get(key) for r in rows)) if keys else [None]
        x = {v: i for i, v in enumerate(values)}
        # a line between values only where they are magnitudes, not names (a case.chemistry)
        style = "-" if all(_magnitude(v) for v in values) else "none"
        others = [k for k in keys if k != key]
        lines: dict[tuple, list[dict[str, Any]]] = {}
        for s in stats:
            lines.setdefault(tuple(s[k] for k in others), []).append(s)
        for label, group in lines.items():
            group.sort(key=lambda s: x[s.get(key)])        # no swept key: the one value None
            xs = [x[s.get(key)] for s in group]
            ax.errorbar(xs, [s["mean_um"] for s in group], yerr=[s["std_um"] for s in group], marker="o", ls=style,
                        capsize=3, label=", ".join(f"{k} = {v}" for k, v in zip(others, label)) or None)
            ax.vlines(xs, [s["min_um"] for s in group], [s["max_um"] for s in group], lw=0.8, alpha=0.6)
        stopped = [r for r in rows if r["status"] != "complete" and r.get("distance_um") is not None]
        if stopped:       # where a failed run had got to when it stopped
            ax.scatter([x[r.get(key)] for r in stopped], [float(r["distance_um"]) for r in stopped],
                       marker="x", color="grey", label="failed: distance when it stopped", zorder=3)
        ax.set_xticks(range(len(values)), [str(v) for v in values], rotation=20)
        ax.set_xlabel(key)
        ax.set_ylabel("bow displacement (µm)")
        if any(label for label in lines) or stopped:
            ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
    failed = sum(r["status"] != "complete" for r in rows)
    fig.suptitle(f"{title}{f' ({failed} runs failed)' if failed else ''}", fontsize=10, wrap=True)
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
