"""The four readings of c4 in Eq. 31, side by side on the coupled wild type.

Eq. 31 scales each cell's active strain by c4, the cxcr4b level, but does not
say which c4: the field is continuous, the cells are not, and the paper
gives no average (docs/interpretation.md, A5).  The model offers four
readings (``coupling.c4_reading``, coupling/llp/c4reading.py):

- ``per_cell``: each cell its own area mean of c4 (Eq. 31 as printed, the
  default);
- ``llp_mean``: every cell the mean of c4 over all cells;
- ``front_mean``: every cell the mean over the front cells (rows r14-r18,
  where c4 stays high because F is low there);
- ``none``: c4 = 1 everywhere, the mechanics alone.

The chemistry is the same in all four runs; only the push each cell makes
changes.  c4 falls from 1 as FGF builds up in the rear (c4 -> 1 - F), so
``none`` pushes hardest and ``front_mean`` next; ``per_cell`` weakens the
rear cells and ``llp_mean`` every cell alike by the LLP's mean.

What to look at: before the polarity time the four bows drift together
(c4 has hardly left 1; 24 to 30 µm by 1.8 h); with the wave they fan out.
At 3 h: per_cell 98.6, llp_mean 98.9, front_mean 138.3 and none 156.2 µm
(docs/reproduction.md's table has them rounded).  Over a wave that sweeps
all rows in turn, the cells' own c4 and their mean give nearly one
distance; reading c4 where it is high (the front) or not at all gives 40 %
and 58 % more.

    python examples/c4_readings.py        # writes c4_readings.png here
"""

from __future__ import annotations

import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

import llpmodel.coupling.api as llp

READINGS = ("per_cell", "llp_mean", "front_mean", "none")


def main(hours: float = 3.0, out: Path = Path("."), mesh_size: float | None = None,
         overrides: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Run the coupled wild type once per c4 reading for ``hours`` and draw the four bows into
    ``out/c4_readings.png``; ``mesh_size`` and ``overrides`` as in wild_type.py.

    Returns, by reading, the bow (µm from the start, per step), its displacement and the mean c4
    the mechanics used in each cycle.
    """
    runs = {reading: llp.run(llp.load("wt", overrides={**(overrides or {}), "coupling.c4_reading": reading}),
                             hours=hours, mesh_size=mesh_size)
            for reading in READINGS}

    fig = Figure(figsize=(7, 3.5), layout="constrained")
    ax = fig.subplots()
    for reading, res in runs.items():
        ax.plot(res.t_h, res.bow_um - res.bow_um[0], lw=0.8,
                label=f"{reading}: {res.summary['bow_displacement_um']:.1f} µm")
    polarity = runs["per_cell"].polarity_h       # one chemistry: one polarity time for all four
    if polarity is not None:
        ax.axvline(polarity, color="k", ls="--", lw=0.8)
    ax.legend(title="c4 reading (Eq. 31)", loc="upper left", fontsize=8, title_fontsize=8)
    ax.set_xlabel("time (h)")
    ax.set_ylabel("bow displacement (µm)")
    ax.set_title("coupled wild type under each reading of c4 in Eq. 31", fontsize=9)
    Path(out).mkdir(parents=True, exist_ok=True)
    figure = Path(out) / "c4_readings.png"
    fig.savefig(figure, dpi=110)
    return {"t_h": runs["per_cell"].t_h, "polarity_h": polarity, "figure": figure,
            "bow_um": {r: res.bow_um - res.bow_um[0] for r, res in runs.items()},
            "bow_displacement_um": {r: res.summary["bow_displacement_um"] for r, res in runs.items()},
            "c4_per_cycle": {r: np.asarray(res.c4_per_cycle) for r, res in runs.items()}}


if __name__ == "__main__":
    result = main(out=Path(sys.argv[1]) if len(sys.argv) > 1 else Path("."))
    print(", ".join(f"{r} {d:.1f} µm" for r, d in result["bow_displacement_um"].items()), "->", result["figure"])
