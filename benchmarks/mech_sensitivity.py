"""Sensitivity of the per-cycle bow displacement to plane stress and to the ECM (ledger M2, M3).

    python benchmarks/mech_sensitivity.py [H]

Whole LLP, strain amplitude 0.1, all rows coordinated (lag 2π/18), 24 cycles,
mean of the last four; mesh size H (default: the case's, 1 µm).  Plane stress is emulated
in the plane-strain code by the equivalent constants (same μ,
λ* = 2λμ/(λ + 2μ)), exact at small strain.
"""

from __future__ import annotations

import sys
from dataclasses import replace

from mech_llp import CASE, per_cycle

from llpmodel.coupling.cases.mechcase import load_mech_case, plane_stress
from llpmodel.mech.material import Elastic


def main() -> None:
    case = load_mech_case(CASE)
    h = float(sys.argv[1]) if len(sys.argv) > 1 else case.geometry.mesh_size
    p = case.params
    base = per_cycle(case, h, 24, strain_c=0.1)[0]
    print(f"plane strain, E_ECM 1 kPa, mu_ECM 3e5 Pa s: {base:.4f} µm per cycle")
    variants = {
        "plane stress (equivalent constants)": replace(p, solid=plane_stress(p.solid),
                                                       fluid=plane_stress(p.fluid), ecm=plane_stress(p.ecm)),
        "E_ECM 10 kPa": replace(p, ecm=Elastic(10.0, p.ecm.nu)),
        "E_ECM 0.1 kPa": replace(p, ecm=Elastic(0.1, p.ecm.nu)),
        "mu_ECM 3e3 Pa s": replace(p, mu_ecm=3.0),
    }
    for label, params in variants.items():
        d = per_cycle(replace(case, params=params), h, 24, strain_c=0.1)[0]
        print(f"{label}: {d:.4f} ({100 * (d / base - 1):+.2f} %)", flush=True)


if __name__ == "__main__":
    main()
