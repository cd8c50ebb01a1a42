"""Beyond the paper: the gradient of SDF-1 the wild type makes for itself, and who leads in it.

The paper's polarity says front from rear but not which cells lead; it names
SDF-1 (Cxcl12a) as the missing signal (Sec. 3.3, 4).  cases/sdf1/wt.toml puts
the wild type on a stripe of SDF-1 (docs/model.md Sec. 8, ledger D1-D6): the
stripe slides backwards past the LLP at the LLP's own velocity, the rear's
Cxcr7b (c7) and the front's Cxcr4b (c4) take the chemokine up, and each cell
reads s = c4 S, which scales its active strain (Eq. 31) and, at s >= 0.5,
makes it one of the cells the wave coordinates.

What to look at: S on the LLP's axis against time, falling from the bow to
the stern as the rear takes it up and the LLP moves onto fresh stripe; and
the rows whose signal passes the threshold, fewer as the rear's c4 falls.
The bow's distance beside the same case without SDF-1 says what the
mechanism costs or gains the wild type in these hours.

    python examples/sdf1_gradient.py      # writes sdf1_gradient.png here
"""

from __future__ import annotations

import sys
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

import llpmodel.coupling.api as llp
from llpmodel.coupling import ROOT
from llpmodel.coupling.run.sdf1gradient import Series, row_means

CASE = ROOT / "cases" / "sdf1" / "wt.toml"


def main(hours: float = 6.0, out: Path = Path("."), mesh_size: float | None = None,
         overrides: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Run the wild type with SDF-1 (cases/sdf1/wt.toml) and without (cases/run/wt.toml) for ``hours``;
    draw S on the axis against time and the two bows into ``out/sdf1_gradient.png``.  ``mesh_size``
    and ``overrides`` (dotted keys, applied to both) as in wild_type.py.  Returns the series drawn
    and the gradient's numbers (``summary["sdf1"]``)."""
    with tempfile.TemporaryDirectory() as folder:
        with_s = llp.run(llp.load(CASE, overrides=overrides), hours=hours, mesh_size=mesh_size, out=folder)
        series = Series.load(with_s.folder / "sdf1.npz")
    without = llp.run(llp.load("wt", overrides=overrides), hours=hours, mesh_size=mesh_size)
    layout = with_s.case.mech.geometry.layout()
    s_rows = row_means(series.s_cells, layout, np.ones(layout.n_cells))

    fig = Figure(figsize=(10, 3.6), layout="constrained")
    a, b, c = fig.subplots(1, 3)
    m = a.pcolormesh(series.x_axis, series.t_s / 3600.0, series.S_axis, vmin=0, vmax=1, shading="nearest")
    for x in (-layout.L, layout.L):
        a.axvline(x, color="w", ls="--", lw=0.7)
    a.set_xlabel("x on the axis (µm; bow at right)")
    a.set_ylabel("time (h)")
    a.set_title("S", fontsize=9)
    fig.colorbar(m, ax=a)
    m = b.pcolormesh(layout.row_x, series.t_s / 3600.0, s_rows, vmin=0, vmax=1, cmap="magma", shading="nearest")
    b.set_xlabel("row centre x (µm)")
    b.set_title("s = c4 S, row means (lead at s >= 0.5)", fontsize=9)
    fig.colorbar(m, ax=b)
    for label, res in (("with SDF-1", with_s), ("without", without)):
        c.plot(res.t_h, res.bow_um - res.bow_um[0], lw=0.8,
               label=f"{label}: {res.summary['bow_displacement_um']:.1f} µm")
    c.set_xlabel("time (h)")
    c.set_ylabel("bow displacement (µm)")
    c.legend(fontsize=8)
    Path(out).mkdir(parents=True, exist_ok=True)
    figure = Path(out) / "sdf1_gradient.png"
    fig.savefig(figure, dpi=110)
    return {"t_s": series.t_s, "x_axis": series.x_axis, "S_axis": series.S_axis, "s_rows": s_rows,
            "gradient": with_s.summary["sdf1"], "figure": figure,
            "bow_displacement_um": {"with": with_s.summary["bow_displacement_um"],
                                    "without": without.summary["bow_displacement_um"]}}


if __name__ == "__main__":
    r = main(out=Path(sys.argv[1]) if len(sys.argv) > 1 else Path("."))
    g = r["gradient"]
    print(f"S front/rear {g['front_rear_S']:.2f}, rows at the threshold {g['rows_at_threshold']}; bow "
          f"{r['bow_displacement_um']['with']:.1f} µm with SDF-1, {r['bow_displacement_um']['without']:.1f} "
          f"without -> {r['figure']}")
