"""The chemistry alone: the patterns of the four embryos (the paper's Fig. 3).

Four species on the LLP's ellipse (Eqs 1-4): Wnt/β-catenin W is made in
the front (Sa, h_front) and FGF F in response to W everywhere (Pb), F
represses W in the rear (Ra, h_rear) and is degraded in the front (Rb);
cxcr4b follows 1 - F (c4' = Pc c4 (1 - c4) - Rc c4 F) and cxcr7b follows
1 - W (c7' = Pd c7 (1 - c7) - Rd c7 W).  The mutants change the gates
(docs/model.md, section 2): apc (Eqs 15-18) drops the front/rear indicator
functions, SU5402 (Eqs 19-22) drops FGF production, dkk1 (Eqs 23-26)
applies Ra everywhere with a weak Sa.

What the model gives after a day (docs/interpretation.md, "Wild-type and
mutant patterns at 24 h"; front / rear means):

- wild type: c4 0.841 / 0.299, c7 0.115 / 0.908: cxcr4b in the front,
  cxcr7b in the rear, as in the paper's Fig. 3; the only embryo that
  polarises (1.75 h under the ``contrast`` reading of Eq. 30; paper: about 2 h);
- apc: everything uniform at the fixed point of the equations (c4 0.906,
  c7 0.157): no front, no rear, as the paper has it;
- SU5402: no FGF, so c4 stays 1 everywhere and c7 falls as 1 / (1 + Pd t)
  (0.104) everywhere once W fills the LLP: uniform, as the paper has it;
- dkk1: W dies, F freezes at 0.135, c4 0.865 and c7 1.000 uniform.  The
  paper's Fig. 3 still shows cxcr4b in the leading and cxcr7b in the
  trailing cells; the printed equations cannot give that (ledger C3).

What to look at: in the figure only the wild type has two colours along x
in both rows.  After a fraction of an hour c4 and c7 have barely left 1
(their rates are 1e-4 to 2e-4 per s), but the wild type's front/rear
contrast is already the largest of the four.

    python examples/chemistry_patterns.py  # writes chemistry_patterns.png and the run folders here
"""

from __future__ import annotations

import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from matplotlib.figure import Figure
from matplotlib.tri import Triangulation

import llpmodel.coupling.api as llp

EMBRYOS = ("wt", "apc", "su5402", "dkk1")
SPECIES = ("c4", "c7")


def main(hours: float = 24.0, out: Path = Path("."), mesh_size: float | None = None,
         overrides: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Run the chemistry of the four embryos (cases/<embryo>.toml) for ``hours`` into
    ``out/chemistry_patterns/<embryo>`` (``mesh_size`` in µm: the chemistry mesh, default the
    cases' 3 µm; ``overrides``: dotted keys of the four cases, e.g. ``{"solver.tolerance": 1e-2}``,
    a looser step control for a quick look), and draw c4 and c7 at the end into
    ``out/chemistry_patterns.png``.

    Returns per embryo the front and rear area means of c4 and c7 at the end
    (``means[embryo]["c4_front"]`` ...), the contrasts Eq. 30 reads (c4 front - rear, c7 rear -
    front) and the polarity time (None: never).
    """
    runs = {e: llp.run(llp.load(e, kind="chem", overrides=overrides), hours=hours, mesh_size=mesh_size,
                       out=Path(out) / "chemistry_patterns") for e in EMBRYOS}
    means = {e: {f"{s}_{side}": res.summary["final_region_means"][f"{s}_{side}"]
                 for s in SPECIES for side in ("front", "rear")} for e, res in runs.items()}

    fig = Figure(figsize=(12, 3.4), layout="constrained")
    axes = fig.subplots(len(SPECIES), len(EMBRYOS), sharex=True, sharey=True)
    for j, (embryo, res) in enumerate(runs.items()):
        fields = llp.open_fields(res.folder)
        end = fields.step(-1)
        mesh = Triangulation(fields.points[:, 0], fields.points[:, 1], fields.triangles)
        for i, species in enumerate(SPECIES):
            ax = axes[i, j]
            image = ax.tripcolor(mesh, facecolors=end[species], vmin=0.0, vmax=1.0, cmap="viridis")
            m = means[embryo]
            ax.set_title(f"{embryo} {species}: front {m[f'{species}_front']:.3f}, rear {m[f'{species}_rear']:.3f}",
                         fontsize=8)
            ax.set_aspect("equal")
            ax.set_xticks([])
            ax.set_yticks([])
    fig.colorbar(image, ax=axes, shrink=0.8, label="level (dimensionless)")
    fig.suptitle(f"chemistry alone after {hours:g} h (migration to the right)", fontsize=9)
    Path(out).mkdir(parents=True, exist_ok=True)
    figure = Path(out) / "chemistry_patterns.png"
    fig.savefig(figure, dpi=110)
    return {"means": means, "figure": figure,
            "contrast": {e: {"c4": m["c4_front"] - m["c4_rear"], "c7": m["c7_rear"] - m["c7_front"]}
                         for e, m in means.items()},
            "polarity_h": {e: res.polarity_h for e, res in runs.items()}}


if __name__ == "__main__":
    result = main(out=Path(sys.argv[1]) if len(sys.argv) > 1 else Path("."))
    for embryo, c in result["contrast"].items():
        print(f"{embryo}: c4 front - rear {c['c4']:+.3f}, c7 rear - front {c['c7']:+.3f}, "
              f"polarity {result['polarity_h'][embryo]} h")
    print("->", result["figure"])
