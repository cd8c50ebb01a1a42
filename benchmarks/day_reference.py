"""The coupled wild-type day at the reference resolution, against the cases' configuration.

    python benchmarks/day_reference.py [--hours T] [--steps N ...]

Issue 10 asks the coupled day's distance and mean stress to stay within 2 % of the
converged answer.  The reference here is the wild type's coupled day (live chemistry,
24 h) with the mechanics at h = 0.75 µm and 80 steps per cycle, the resolution of
benchmarks/day_cost.py's per-cycle reference; its solver options are the cases'
(predictor, refactorisation ratio, single-precision factor, two threads), which change
the answer only within Newton's tolerance (docs/benchmarks.md) and make the run
affordable: about 45 min on these 2 cores.  The cases' own configuration
runs after it, and the differences are printed; ``--steps`` runs it at other step counts
per cycle as well.  ``--recorded`` skips the reference and compares with the reference day
recorded in docs/benchmarks.md (:data:`RECORDED`).
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace

import numpy as np

from llpmodel.coupling.run.coupledrun import run_coupled
from llpmodel.coupling.cases.runcase import CASES_DIR, RunCase, load_run_case


#: the reference day as recorded in docs/benchmarks.md (2026-12-17, this script): bow (µm) and
#: mean stress (Pa), at h = 0.75 µm, 80 steps per cycle, the ECM rate's BDF2 and the wave predictor
#: (the cases' options then; BDF4 at 80 steps moves the per-cycle bow by 0.04 %, docs/benchmarks.md)
RECORDED = (1092.64, 352.29)


def at(case: RunCase, steps_per_cycle: int, mesh_size: float | None = None) -> RunCase:
    """``case`` with its mechanics at ``steps_per_cycle`` (and ``mesh_size``, µm, if given)."""
    mech = case.mech if mesh_size is None else case.mech.with_overrides(mesh_size=mesh_size)
    return replace(case, mech=replace(mech, run=replace(mech.run, steps_per_cycle=steps_per_cycle)))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hours", type=float, default=24.0, help="simulated hours (default: the day)")
    ap.add_argument("--steps", type=int, nargs="+", help="steps per cycle of the cases' configuration "
                    "(default: the cases' own)")
    ap.add_argument("--recorded", action="store_true", help="compare with the recorded reference day "
                    "instead of running it (45 min)")
    args = ap.parse_args()
    if args.recorded and args.hours != 24.0:
        ap.error("--recorded holds for the whole day only")
    wt = load_run_case(CASES_DIR / "run" / "wt.toml").with_overrides(hours=args.hours)
    runs = ([] if args.recorded else [("reference", at(wt, 80, mesh_size=0.75))]) + [
        (f"cases, {n} steps", at(wt, n)) for n in (args.steps or [wt.mech.run.steps_per_cycle])]
    print(f"llp run wt, {args.hours:g} h, live chemistry")
    print("| configuration | h (µm) | steps per cycle | wall (s) | iterations per step | bow (µm) | mean stress (Pa) |")
    print("|---|---|---|---|---|---|---|")
    rows = {}
    for label, case in runs:
        start = time.perf_counter()
        s = run_coupled(case, None, progress=False, use_cache=False).summary
        wall = time.perf_counter() - start
        stress = float(np.mean(s["mean_stress_pa"][1:]))     # S1: the run mean of the area-mean von Mises
        rows[label] = (s["bow_displacement_um"], stress)
        print(f"| {label} | {case.mech.geometry.mesh_size:g} | {case.mech.run.steps_per_cycle} | {wall:.1f} "
              f"| {s['newton']['iterations_mean']:.2f} | {s['bow_displacement_um']:.2f} | {stress:.2f} |", flush=True)
    d0, s0 = RECORDED if args.recorded else rows.pop("reference")
    for label, (d1, s1) in rows.items():
        print(f"{label} vs reference: distance {100 * (d1 / d0 - 1):+.2f} %, mean stress {100 * (s1 / s0 - 1):+.2f} %")


if __name__ == "__main__":
    main()
