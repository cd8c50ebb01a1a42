"""The wild type's distance against the ECM's stiffness: a 3-run sweep on a LocalCluster.

The paper gives the stiffness of the cells' solid and fluid phases (Table 1)
but not of the extracellular matrix they crawl on: E_ECM is a free parameter
(docs/interpretation.md, M3; the cases take 1 kPa).  The cells push on the
ECM through their adhesion caps (Eqs 27-29) and the ECM answers with its
Kelvin-Voigt stress (Eq. 7), so its stiffness could set how far each
contraction carries the LLP.

A sweep file names a base case, the keys it varies (dotted paths into the
case, as in ``llp.load``'s overrides) and the keys it fixes for every run.
This script writes one for three values of E_ECM into a temporary folder
and gives it to ``llp.sweep``, which runs it on a dask LocalCluster (one
single-threaded worker process per core), each run an ordinary run folder
under ``out/ecm_sweep/runs``, with the sweep's table ``sweep.csv`` and its
own figure beside them.  Rerunning the script reuses the complete runs.
cases/sweeps/wt_ecm_alpha.toml is the shipped 3 x 3 sweep with alpha_c, at
the same screening fidelity (h = 1.5 µm).

What to look at: the distance hardly depends on E_ECM (mind the axis).
At 3 h: 97.9, 97.8 and 96.2 µm at 100 Pa, 1 kPa and 10 kPa; over a day
(docs/sweeps.md) a tenfold stiffer ECM costs 2 % (1035.8 against 1056.2
µm), and at 100 Pa the run moves as fast as at 1 kPa until Newton fails,
after about 260 µm (5-8 h): such a run is drawn with a cross, its distance
the one reached when it stopped.

    python examples/ecm_sweep.py          # writes ecm_sweep.png and ecm_sweep/ here
"""

from __future__ import annotations

import json
import sys
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

import llpmodel.coupling.api as llp

KEY = "mech.mechanics.E_ecm"
#: E_ECM of each run, Pa: a decade either side of the cases' 1 kPa
E_ECM_PA = (100.0, 1e3, 1e4)


def sweep_file(folder: Path, hours: float, fixed: Mapping[str, Any]) -> Path:
    """The sweep file: the wild type at each E_ECM, ``hours`` long, with ``fixed`` set in every run.
    (Its values are written by json.dumps: a JSON string or number is a TOML one.)"""
    values = ", ".join(json.dumps(f"{e:g} Pa") for e in E_ECM_PA)
    lines = ["[sweep]", 'description = "wild type: distance against E_ECM"', 'base = "wt"', 'kind = "run"',
             f"hours = {json.dumps(hours)}", "seeds = 1",
             "[grid]", f"{json.dumps(KEY)} = [{values}]",
             "[set]", *(f"{json.dumps(key)} = {json.dumps(value)}" for key, value in fixed.items())]
    path = folder / "ecm_sweep.toml"
    path.write_text("\n".join(lines) + "\n")
    return path


def main(hours: float = 3.0, out: Path = Path("."), mesh_size: float = 1.5,
         overrides: Mapping[str, Any] | None = None, workers: int = 2) -> dict[str, Any]:
    """Sweep E_ECM over :data:`E_ECM_PA` on a LocalCluster of ``workers``, ``hours`` per run, the
    mechanics on a mesh of ``mesh_size`` µm; ``overrides`` (dotted keys) are fixed in every run.
    Draws distance against E_ECM into ``out/ecm_sweep.png``.

    Returns E_ECM (Pa) and the distance of each run (µm, its bow displacement; NaN for a run that
    failed before writing a summary), the sweep's table (one dict per run, with its ``status``) and
    the folder holding the run folders.
    """
    fixed = {"mech.geometry.mesh_size": f"{mesh_size:g} um",
             "mech.solver.threads": 1,            # two workers share the two cores
             **(overrides or {})}
    with tempfile.TemporaryDirectory() as tmp:
        table = llp.sweep(sweep_file(Path(tmp), hours, fixed), out=Path(out), workers=workers)
    # the table's rows keep the sweep's order: the grid's values as written
    e_pa = np.array(E_ECM_PA)
    distance = np.array([np.nan if row["distance_um"] is None else row["distance_um"] for row in table])
    complete = np.array([row["status"] == "complete" for row in table])

    fig = Figure(figsize=(5, 3.5), layout="constrained")
    ax = fig.subplots()
    ax.semilogx(e_pa, distance, "-", color="tab:blue", lw=0.8)
    ax.plot(e_pa[complete], distance[complete], "o", color="tab:blue", label="complete")
    if not complete.all():
        ax.plot(e_pa[~complete], distance[~complete], "x", color="tab:red", label="failed (where it stopped)")
        ax.legend(fontsize=8)
    ax.axvline(1e3, color="grey", ls=":", lw=0.8)
    ax.text(1e3, ax.get_ylim()[1], " the cases' E_ECM", va="top", fontsize=7)
    ax.set_xlabel("E_ECM (Pa)")
    ax.set_ylabel(f"bow displacement in {hours:g} h (µm)")
    ax.set_title("wild type: distance against the ECM's stiffness (ledger M3)", fontsize=9)
    Path(out).mkdir(parents=True, exist_ok=True)
    figure = Path(out) / "ecm_sweep.png"
    fig.savefig(figure, dpi=110)
    return {"E_ecm_pa": e_pa, "distance_um": distance, "table": table,
            "runs": Path(out) / "ecm_sweep" / "runs", "figure": figure}


if __name__ == "__main__":
    result = main(out=Path(sys.argv[1]) if len(sys.argv) > 1 else Path("."))
    print(", ".join(f"{e:g} Pa: {d:.1f} µm" for e, d in zip(result["E_ecm_pa"], result["distance_um"])),
          "->", result["figure"])
