"""docs/robustness.md's figure: every experiment's distance under every reading."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np


SHORT = {"wt": "wt", "apc": "apc", "su5402": "SU5402", "dkk1": "dkk1", "leaders_r18": "r18",
         "leaders_r17_r18": "r17-18", "leaders_r16_r18": "r16-18", "leaders_front": "r14-18",
         "reversed_r1": "rev r1", "reversed_r1_r2": "rev r1-2", "reversed_r1_r3": "rev r1-3",
         "reversed_r1_r5": "rev r1-5"}

#: (reading, estimates by experiment, verdicts by conclusion): a row of the map
Row = tuple[Any, dict[str, Any], dict[str, Any]]


def reading_name(reading) -> str:
    """A reading's row label: its ledger entry and label."""
    return f"{reading.ledger}: {reading.label}" if reading.ledger else reading.label


def distance_png(path: Path, table: list[Row], experiments: tuple[str, ...]) -> None:
    """Every experiment's day distance under every reading: a grid coloured by the ratio to the default,
    each cell labelled with its distance (µm); a failed run is a grey cell marked with a cross."""
    names = [reading_name(r) for r, _, _ in table]
    d = np.array([[e[x].distance if e[x].distance is not None else np.nan for x in experiments]
                  for _, e, _ in table])
    ratio = np.log2(d / d[0])
    fig, ax = plt.subplots(figsize=(1.0 * len(experiments) + 3.5, 0.42 * len(names) + 1.8))
    cmap = plt.get_cmap("RdBu").with_extremes(bad="0.8")
    image = ax.imshow(np.ma.masked_invalid(ratio), cmap=cmap, vmin=-2, vmax=2, aspect="auto")
    for i in range(len(names)):
        for j in range(len(experiments)):
            text = "x" if np.isnan(d[i, j]) else f"{d[i, j]:.0f}"
            ax.text(j, i, text, ha="center", va="center", fontsize=7,
                    color="k" if np.isnan(ratio[i, j]) or abs(ratio[i, j]) < 1.2 else "w")
    ax.set_xticks(range(len(experiments)), [SHORT.get(x, x) for x in experiments], rotation=35, ha="right")
    ax.set_yticks(range(len(names)), names, fontsize=8)
    bar = fig.colorbar(image, ax=ax, shrink=0.8)
    bar.set_label("log2(distance / default's)")
    ax.set_title("Bow displacement over the day (µm) under each reading (x: the run failed)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
