"""The tangent factorised in double against single precision (``solver.factor``, issue 10).

    python benchmarks/factor_precision.py [--hours H]

1. One tangent of the LLP mesh (h = 1 µm, 28.5k DOFs): PARDISO's numeric factorisation and
   back-solve in both precisions, and the relative residual of the solve.
2. Per-cycle bow displacement (mean of cycles 5-12 from rest) and wall time per cycle of the
   coordinated wave, the uncoordinated case and the leader case r18, in both precisions.
3. The coupled wild type (``llp run wt``, live chemistry, ``--hours``, default 24) in both
   precisions: wall time, Newton's counts, distance and mean stress.

Wall-clock times: run it on an otherwise idle machine (about 25 min at 24 h).
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace

import numpy as np

from llpmodel.coupling.run.coupledrun import run_coupled
from llpmodel.coupling.cases.mechcase import MechCase, load_mech_case
from llpmodel.coupling.llp.mesh import llp_mesh
from llpmodel.coupling.cases.runcase import CASES_DIR, load_run_case
from llpmodel.mech.linear import SymmetricSolver
from llpmodel.mech.quasistatic import QuasiStatic

from day_cost import CASES, per_cycle

PRECISIONS = ("double", "single")


def timed(f, n: int) -> float:
    f()
    start = time.perf_counter()
    for _ in range(n):
        f()
    return (time.perf_counter() - start) / n * 1e3


def linear_solves(case: MechCase) -> None:
    mesh = llp_mesh(case.geometry.layout(), case.geometry.mesh_size)
    qs = QuasiStatic(mesh.points, mesh.triangles, mesh.cell_id, mesh.cap, case.params, **case.newton())
    ne = qs.body.triangles.shape[0]
    qs._factorise(qs.stresses(qs.u, np.zeros(ne), case.activation.period / case.run.steps_per_cycle)[1])
    K = qs._K
    b = np.random.default_rng(0).standard_normal(K.shape[0])
    print(f"| precision | factorisation (ms) | back-solve (ms) | relative residual |  ({K.shape[0]} DOFs)")
    print("|---|---|---|---|")
    for precision in PRECISIONS:
        s = SymmetricSolver(K, single=precision == "single")
        fact = timed(lambda: s.factorise(K), 10)
        solve = timed(lambda: s.solve(b), 50)
        residual = np.abs(K @ s.solve(b) - b).max() / np.abs(b).max()
        print(f"| {precision} | {fact:.2f} | {solve:.2f} | {residual:.1e} |", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hours", type=float, default=24.0, help="simulated hours of the coupled run")
    args = ap.parse_args()
    linear_solves(load_mech_case(CASES_DIR / "mech" / "coordinated.toml"))

    print("\n| case | double (µm/cycle) | single | difference | s per cycle double | single | ratio |")
    print("|---|---|---|---|---|---|---|")
    for label, name in CASES.items():
        case = load_mech_case(CASES_DIR / "mech" / f"{name}.toml")
        (d, td), (s, ts) = (per_cycle(replace(case, factor=p), cycles=12) for p in PRECISIONS)
        print(f"| {label} | {d:.5f} | {s:.5f} | {100 * (s / d - 1):+.3f} % | {td:.3f} | {ts:.3f} "
              f"| {ts / td:.2f} |", flush=True)

    wt = load_run_case(CASES_DIR / "run" / "wt.toml").with_overrides(hours=args.hours)
    print(f"\n| llp run wt, {args.hours:g} h | wall (s) | per day (min) | iterations per step "
          "| factorisations per step | bow (µm) | mean stress (Pa) |")
    print("|---|---|---|---|---|---|---|")
    out = {}
    for precision in PRECISIONS:
        start = time.perf_counter()
        s = run_coupled(replace(wt, mech=replace(wt.mech, factor=precision)), None, progress=False,
                        use_cache=False).summary
        wall = time.perf_counter() - start
        stress = float(np.mean(s["mean_stress_pa"][1:]))
        out[precision] = (wall, s["bow_displacement_um"], stress)
        n = s["newton"]
        steps = wt.cycles * wt.mech.run.steps_per_cycle
        print(f"| {precision} | {wall:.1f} | {wall * 24 / args.hours / 60:.2f} | {n['iterations_mean']:.2f} "
              f"| {n['factorisations'] / steps:.3f} | {s['bow_displacement_um']:.1f} "
              f"| {stress:.1f} |", flush=True)
    (w0, d0, s0), (w1, d1, s1) = out["double"], out["single"]
    print(f"single vs double: wall {w1 / w0:.2f}, distance {100 * (d1 / d0 - 1):+.3f} %, "
          f"mean stress {100 * (s1 / s0 - 1):+.3f} %")


if __name__ == "__main__":
    main()
