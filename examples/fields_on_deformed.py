"""A run's fields read back with meshio, and c4 drawn on the deformed LLP.

A run folder keeps its fields in ``fields.xdmf`` + ``fields.h5`` (XDMF, the
format ParaView and meshio read): on the mechanics mesh, the displacement
per node (µm) and per triangle the Cauchy stress, its von Mises value and
principal direction, the cell each triangle belongs to (-1: the ECM), the
four species carried over from the chemistry mesh (W, F, c4, c7) and
``c4_active``, the c4 that scaled each cell's active strain (Eq. 31).
``llp.open_fields`` reads the mesh once and each snapshot when asked; its
``deformed(k)`` is the reference mesh moved by snapshot k's displacement
(the mechanics is Lagrangian, Eq. 5: each triangle carries its material, so
a triangle's values draw on the deformed points as on the reference ones).

What to look at: at t = 0 c4 is 1 everywhere; by 3 h it has fallen to
about 0.46 in the rear, where FGF builds up (c4 -> 1 - F, Eq. 3), and
stays near 0.86 in the front, with the step between them at the front
rows.  The displacement is mostly the LLP's migration: the whole ellipse
has moved about 99 µm to the right (the panels share their x axis), while
each cell's own active strain (alpha_c = 2 µm over a 10-µm cell, Eq. 31)
changes its shape by at most a couple of µm.

    python examples/fields_on_deformed.py   # writes fields_on_deformed.png and the run folder here
"""

from __future__ import annotations

import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from matplotlib.tri import Triangulation

import llpmodel.coupling.api as llp


def main(hours: float = 3.0, out: Path = Path("."), mesh_size: float | None = None,
         overrides: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Run the coupled wild type for ``hours`` into the run folder ``out/fields_on_deformed/wt``,
    read its fields back and draw c4 on the deformed LLP at its first and last snapshots into
    ``out/fields_on_deformed.png``; ``mesh_size`` and ``overrides`` as in wild_type.py.

    Returns the snapshot times, the reference points, and at the last snapshot the deformed
    points, the displacement and c4 per triangle, with the run's folder and bow displacement.
    """
    res = llp.run(llp.load("wt", overrides=overrides), hours=hours, mesh_size=mesh_size,
                  out=Path(out) / "fields_on_deformed")
    fields = llp.open_fields(res.folder)
    shown = sorted({0, len(fields.times) - 1})

    fig = Figure(figsize=(8, 2.4 * len(shown) + 0.6), layout="constrained")
    axes = fig.subplots(len(shown), 1, sharex=True, squeeze=False)[:, 0]
    for ax, k in zip(axes, shown):
        x = fields.deformed(k)
        image = ax.tripcolor(Triangulation(x[:, 0], x[:, 1], fields.triangles), facecolors=fields.step(k)["c4"],
                             vmin=0.0, vmax=1.0, cmap="viridis")
        ax.set_aspect("equal")
        ax.set_title(f"t = {fields.times[k] / 3600:.2f} h: c4 on the deformed LLP", fontsize=9)
    axes[-1].set_xlabel("x (µm), migration to the right")
    fig.colorbar(image, ax=list(axes), label="c4 (cxcr4b)", shrink=0.8)
    Path(out).mkdir(parents=True, exist_ok=True)
    figure = Path(out) / "fields_on_deformed.png"
    fig.savefig(figure, dpi=110)

    last = fields.step(-1)
    return {"times_s": fields.times, "names": fields.names, "points": fields.points,
            "deformed": fields.deformed(-1), "displacement_um": last["displacement_um"][:, :2],
            "c4": last["c4"], "folder": res.folder, "bow_displacement_um": res.summary["bow_displacement_um"],
            "figure": figure}


if __name__ == "__main__":
    result = main(out=Path(sys.argv[1]) if len(sys.argv) > 1 else Path("."))
    u = np.linalg.norm(result["displacement_um"], axis=1)
    print(f"{len(result['times_s'])} snapshots; at the last, displacement up to {u.max():.1f} µm and c4 in "
          f"[{result['c4'].min():.3f}, {result['c4'].max():.3f}] -> {result['figure']}")
