"""Today's mechanics configuration against the new one, side by side, and both against the reference.

    python benchmarks/day_cost.py [--quick]

Configurations (issue 10):

- reference: h = 0.75 µm, 80 steps per cycle, otherwise as before (the converged answer);
- before: h = 1 µm, 20 steps per cycle, quadratic predictor, the ECM rate by BDF2,
  refactorisation at a contraction of 0.3, double-precision factor on one thread (the cases'
  configuration before issue 10);
- now: the cases' configuration today (mesh, steps per cycle, predictor, ECM rate,
  refactorisation ratio, factor, threads).

1. Per-cycle bow displacement (µm, the mean of cycles 5-24 from rest; deterministic) of three
   mechanics cases: the all-rows coordinated wave, the uncoordinated case and the
   leader case r18 (the leader rows move least and are the most sensitive), with each
   configuration's difference from the reference.
2. Wall time of one simulated day of ``llp mech coordinated`` and of the coupled wild type
   (``llp run wt``, live chemistry), before and now, as the commands run them (output folder,
   fields, figures and checkpoints written), with the coupled day's distance and mean
   stress and their differences.  ``--quick`` runs 2 h of each instead and projects the day.

Wall-clock times: run it on an otherwise idle machine (about 45 min; --quick about 12).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from multiprocessing import get_context
from pathlib import Path

import numpy as np

from llpmodel.coupling.llp.activation import ActiveStrain
from llpmodel.coupling.run.coupledrun import run_coupled
from llpmodel.coupling.cases.mechcase import MechCase, load_mech_case
from llpmodel.coupling.run.mechrun import run_mech
from llpmodel.coupling.llp.mesh import llp_mesh
from llpmodel.coupling.cases.runcase import CASES_DIR, load_run_case
from llpmodel.mech.quasistatic import QuasiStatic

CASES = {"coordinated (all rows)": "coordinated", "uncoordinated": "uncoordinated", "leader r18": "leaders_1"}


def before(case: MechCase) -> MechCase:
    return replace(case, geometry=case.geometry.with_mesh_size(1.0), predictor="quadratic", refresh_ratio=0.3,
                   factor="double", threads=1, ecm_rate="bdf2", run=replace(case.run, steps_per_cycle=20))


def reference(case: MechCase) -> MechCase:
    return replace(before(case), geometry=case.geometry.with_mesh_size(0.75), run=replace(case.run, steps_per_cycle=80))


def per_cycle(case: MechCase, cycles: int = 24, skip: int = 4) -> tuple[float, float]:
    """Mean bow displacement per cycle over cycles skip+1..cycles (µm) and wall time per cycle (s)."""
    layout = case.geometry.layout()
    mesh = llp_mesh(layout, case.geometry.mesh_size)
    qs = QuasiStatic(mesh.points, mesh.triangles, mesh.cell_id, mesh.cap, case.params, **case.newton())
    activation = case.activation
    if case.mode == "coordinated":        # every coordinated row at once, as benchmarks/mech_llp.py
        activation = replace(activation, rows_per_period=1e9)
    act = ActiveStrain(layout, activation)
    t0 = 0.0 if case.mode == "coordinated" else None
    c4 = np.full(layout.n_cells, case.c4)
    n = case.run.steps_per_cycle
    dt = activation.period / n
    bow = qs.body.axis_tips()[1]
    xs = []
    start = time.perf_counter()
    for k in range(cycles * n):
        t = k * dt
        if k == skip * n:
            xs.append(qs.x[bow, 0])
        qs.step(dt, act.strain(t + dt, c4, t0), np.stack([act.rate(t, c4, t0), act.rate(t + dt, c4, t0)]))
    xs.append(qs.x[bow, 0])
    return (xs[1] - xs[0]) / (cycles - skip), (time.perf_counter() - start) / cycles


def day(run_name: str, label: str, hours: float) -> tuple[float, dict]:
    """One day run (wall s, summary) as the command runs it: output folder, figures, checkpoints."""
    pick = before if label == "before" else (lambda c: c)
    wt = load_run_case(CASES_DIR / "run" / "wt.toml").with_overrides(hours=hours)
    with tempfile.TemporaryDirectory() as out:
        start = time.perf_counter()
        if run_name == "mech":
            mech = load_mech_case(CASES_DIR / "mech" / "coordinated.toml").with_overrides(cycles=wt.cycles)
            s = run_mech(pick(mech), Path(out), progress=False).summary
        else:
            s = run_coupled(replace(wt, mech=pick(wt.mech)), Path(out), progress=False, use_cache=False).summary
        return time.perf_counter() - start, s


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="2 simulated hours per day run, projected to a day")
    ap.add_argument("--runs", nargs="+", choices=("mech", "wt"), default=["mech", "wt"],
                    help="which day runs (default both)")
    ap.add_argument("--days-only", action="store_true", help="skip the per-cycle table")
    args = ap.parse_args()
    now_cfg = load_mech_case(CASES_DIR / "mech" / "coordinated.toml")
    print(f"now: h = {now_cfg.geometry.mesh_size:g} µm, {now_cfg.run.steps_per_cycle} steps per cycle, "
          f"predictor {now_cfg.predictor}, ECM rate {now_cfg.ecm_rate}, refactorisation ratio {now_cfg.refresh_ratio:g}, "
          f"{now_cfg.factor}-precision factor on {now_cfg.threads} thread(s)")
    print("\n| case | reference (µm/cycle) | before | vs reference | now | vs reference | s per cycle before | now |")
    print("|---|---|---|---|---|---|---|---|")
    for label, name in CASES.items() if not args.days_only else ():
        case = load_mech_case(CASES_DIR / "mech" / f"{name}.toml")
        ref, _ = per_cycle(reference(case))
        old, t_old = per_cycle(before(case))
        new, t_new = per_cycle(case)
        print(f"| {label} | {ref:.4f} | {old:.4f} | {100 * (old / ref - 1):+.2f} % | {new:.4f} "
              f"| {100 * (new / ref - 1):+.2f} % | {t_old:.3f} | {t_new:.3f} |", flush=True)

    hours = 2.0 if args.quick else 24.0
    print(f"\n{hours:g} simulated h each, per day projected x{24 / hours:g}")
    print("| run | configuration | wall (s) | per simulated day (min) | Newton iterations per step "
          "| bow (µm) | mean stress (Pa) |")
    print("|---|---|---|---|---|---|---|")
    results = {}
    for run_name in args.runs:
        for label in ("before", "now"):
            # each day in a fresh process, as a user's command runs it: in one long process
            # that had run the other configurations, the same day took 1.25-1.45x as long
            with ProcessPoolExecutor(1, mp_context=get_context("spawn")) as pool:
                wall, s = pool.submit(day, run_name, label, hours).result()
            stress = float(np.mean(s["mean_stress_pa"][1:]))     # S1: day mean of the area-mean von Mises
            results[run_name, label] = (s["bow_displacement_um"], stress)
            print(f"| {'llp mech coordinated' if run_name == 'mech' else 'llp run wt'} | {label} | {wall:.1f} "
                  f"| {wall * 24 / hours / 60:.2f} | {s['newton']['iterations_mean']:.2f} "
                  f"| {s['bow_displacement_um']:.1f} | {stress:.1f} |", flush=True)
    for run_name in args.runs:
        (d0, s0), (d1, s1) = results[run_name, "before"], results[run_name, "now"]
        print(f"{run_name}: now vs before: distance {100 * (d1 / d0 - 1):+.2f} %, mean stress {100 * (s1 / s0 - 1):+.2f} %")


if __name__ == "__main__":
    main()
