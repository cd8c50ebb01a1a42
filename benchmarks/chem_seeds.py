"""Polarity time per reading against the initial Wnt seed (ledger C1).

    python benchmarks/chem_seeds.py

wt, apc and SU5402 with W_front(0) = 0.01, 0.1, 1.0 (12 h each, default mesh).
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from llpmodel.coupling.cases.case import load_case
from llpmodel.coupling.run.chemrun import simulate
from llpmodel.coupling.llp.mesh import llp_mesh

CASES = Path(__file__).resolve().parent.parent / "cases"


def main() -> None:
    for embryo in ("wt", "apc", "su5402"):
        for seed in (0.01, 0.1, 1.0):
            case = load_case(CASES / f"{embryo}.toml").with_overrides(hours=12)
            case = replace(case, initial=replace(case.initial, front={**case.initial.front, "W": seed}))
            _, _, _, polarity = simulate(case, llp_mesh(case.geometry.layout(), case.geometry.mesh_size))
            times = {k: (None if v is None else round(v, 2)) for k, v in polarity.by_reading().items()}
            print(embryo, seed, times, flush=True)


if __name__ == "__main__":
    main()
