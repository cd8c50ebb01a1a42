"""The coupled wild type for 3 hours, and its bow against time.

The lateral line primordium (LLP) is an ellipse of 106 cells in an
extracellular matrix (ECM).  Its chemistry (Wnt/β-catenin W, FGF F, cxcr4b
c4 and cxcr7b c7; Eqs 1-4 of Allena & Maini 2014) starts uniform apart from
a little Wnt in the front.  Within minutes W fills the front and F the rear;
c4 follows 1 - F and c7 follows 1 - W, slowly (rates of 1e-4 to 2e-4 per s).
Until the cxcr4b-cxcr7b contrast between front and rear passes its
threshold (Eq. 30, read as ``contrast``: docs/interpretation.md, P2), every
cell contracts on its own, at a random amplitude and period (the
uncoordinated law of Eq. 31), and the adhesion caps at each cell's front and
rear (Eqs 27-29) already turn these contractions into a slow drift.  Once
polarised, at about 1.8 h, a wave of contraction runs from the bow to the
rear, one row a cycle, each cell's strain scaled by its own c4 (Eq. 31),
and the LLP crawls.

What to look at: the bow (the front tip of the LLP on the migration axis)
drifts forward by 24 µm before the polarity line (13 µm an hour), then
rises with the wave, one swing a 60-s cycle, at 62 µm an hour: 98.6 µm by
3 h (docs/reproduction.md has 99 µm in its c4-reading table).  The full
day, 1082 µm against the paper's 2480, is ``llp run``.

    python examples/wild_type.py          # writes wild_type.png here
"""

from __future__ import annotations

import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

import llpmodel.coupling.api as llp


def main(hours: float = 3.0, out: Path = Path("."), mesh_size: float | None = None,
         overrides: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Run the coupled wild type (cases/run/wt.toml) for ``hours`` and draw its bow into
    ``out/wild_type.png``.

    ``mesh_size`` (µm) coarsens the mechanics mesh and ``overrides`` changes any key of the case
    (dotted, as in sweep files), for a quick look: ``{"coupling.sync_interval": "60 s"}`` lets a run
    last a few minutes, since a coupled run is a whole number of meetings of its two solvers.
    Returns the series drawn and the summary's own displacement and polarity time.
    """
    case = llp.load("wt", overrides=overrides)
    res = llp.run(case, hours=hours, mesh_size=mesh_size)
    bow = res.bow_um - res.bow_um[0]          # displacement from the start, µm

    fig = Figure(figsize=(7, 3.5), layout="constrained")
    ax = fig.subplots()
    ax.plot(res.t_h, bow, lw=0.8)
    if res.polarity_h is not None:
        ax.axvline(res.polarity_h, color="k", ls="--", lw=0.8, label=f"polarity {res.polarity_h:.2f} h (Eq. 30)")
        ax.legend(loc="upper left", fontsize=8)
    ax.set_xlabel("time (h)")
    ax.set_ylabel("bow displacement (µm)")
    ax.set_title(f"coupled wild type: {res.summary['bow_displacement_um']:.1f} µm in {res.t_h[-1]:g} h", fontsize=9)
    Path(out).mkdir(parents=True, exist_ok=True)
    figure = Path(out) / "wild_type.png"
    fig.savefig(figure, dpi=110)
    return {"t_h": res.t_h, "bow_um": bow, "bow_displacement_um": res.summary["bow_displacement_um"],
            "per_cycle_bow_um": np.asarray(res.summary["per_cycle_bow_um"]), "polarity_h": res.polarity_h,
            "figure": figure}


if __name__ == "__main__":
    result = main(out=Path(sys.argv[1]) if len(sys.argv) > 1 else Path("."))
    print(f"bow {result['bow_displacement_um']:.1f} µm; polarity {result['polarity_h']} h -> {result['figure']}")
