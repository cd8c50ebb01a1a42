"""Cost, mesh and time-step convergence of the whole-LLP mechanics under the coordinated wave.

    python benchmarks/mech_llp.py [--day runs/day/coordinated/summary.json]

1. Mesh convergence of the per-cycle bow displacement, h = 2, 1.5, 1, 0.75 µm
   (20 steps per cycle): all rows coordinated at once (rows_per_period huge),
   the mean of the last 4 of 24 cycles (the ECM's relaxation time is 300 s,
   5 cycles, so the start has died out to e^-4), with its cycle-to-cycle
   spread (the Newton tolerance).
2. Time-step convergence at the case's mesh: 10, 20, 40, 80 steps per cycle.
3. Readings of Eq. 31 at the case's mesh (amplitude, phase lag).
4. At the case's mesh: wall time per step and per 60-s cycle, and the
   projected time of one simulated day (1440 cycles).
5. The first steps of the case from rest, with ours and with the
   straightforward reference (mech/reference.py: scikit-fem forms holding the
   law, full Newton, scipy spsolve): time per step and the speed ratio.
6. With --day, the measured wall time of a 1-day run (llp mech --cycles 1440).

Wall-clock times: run it on an otherwise idle machine.
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from llpmodel.coupling.llp.activation import ActiveStrain
from llpmodel.coupling.cases.mechcase import load_mech_case
from llpmodel.coupling.llp.mesh import llp_mesh
from llpmodel.mech.quasistatic import QuasiStatic
from llpmodel.mech.reference import Reference

CASE = Path(__file__).resolve().parent.parent / "cases" / "mech" / "coordinated.toml"


def per_cycle(case, h: float, cycles: int, steps: int = 0, **activation) -> tuple[float, float, int, float]:
    """Bow displacement per cycle (mean and spread of the last 4), triangles, wall time per step."""
    layout = case.geometry.layout()
    mesh = llp_mesh(layout, h)
    qs = QuasiStatic(mesh.points, mesh.triangles, mesh.cell_id, mesh.cap, case.params, **case.newton())
    act = ActiveStrain(layout, replace(case.activation, rows_per_period=1e9, **activation))
    c4 = np.full(layout.n_cells, case.c4)
    n = steps or case.run.steps_per_cycle
    dt = case.activation.period / n
    bow = qs.body.axis_tips()[1]
    xs = [qs.x[bow, 0]]
    start = time.perf_counter()
    for k in range(cycles * n):
        t = k * dt
        qs.step(dt, act.strain(t + dt, c4, 0.0), np.stack([act.rate(t, c4, 0.0), act.rate(t + dt, c4, 0.0)]))
        if (k + 1) % n == 0:
            xs.append(qs.x[bow, 0])
    wall = time.perf_counter() - start
    last = np.diff(xs)[-4:]
    return float(last.mean()), float(np.ptp(last)), mesh.n_triangles, wall / (cycles * n)


def first_steps(case, h: float, steps: int) -> tuple[float, float, int]:
    """Seconds per step of ours and of the reference on the first steps of the case from rest."""
    layout = case.geometry.layout()
    mesh = llp_mesh(layout, h)
    act = ActiveStrain(layout, case.activation)
    c4 = np.full(layout.n_cells, case.c4)
    dt = case.activation.period / case.run.steps_per_cycle
    qs = QuasiStatic(mesh.points, mesh.triangles, mesh.cell_id, mesh.cap, case.params, **case.newton())
    start = time.perf_counter()
    for k in range(steps):
        t = k * dt
        qs.step(dt, act.strain(t + dt, c4, 0.0), act.rate(t + 0.5 * dt, c4, 0.0))
    ours = (time.perf_counter() - start) / steps
    ref = Reference(mesh.points, mesh.triangles, mesh.cell_id, mesh.cap, case.params.solid,
                    case.params.ecm, case.params.mu_front, case.params.mu_rear)
    start = time.perf_counter()
    for k in range(steps):
        t = k * dt
        ref.step(dt, act.strain(t + dt, c4, 0.0), act.rate(t + 0.5 * dt, c4, 0.0), tol=case.du_tol)
    return ours, (time.perf_counter() - start) / steps, ref.iterations


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--day", type=Path, help="summary.json of a measured 1-day run")
    ap.add_argument("--cycles", type=int, default=24)
    ap.add_argument("--reference-steps", type=int, default=10)
    args = ap.parse_args()
    case = load_mech_case(CASE)
    h = case.geometry.mesh_size
    rows = {hh: per_cycle(case, hh, args.cycles) for hh in (2.0, 1.5, 1.0, 0.75)}
    finest = rows[0.75][0]
    print("| h (µm) | triangles | bow per cycle (µm) | spread of 4 cycles | vs h = 0.75 | ms per step |")
    print("|---|---|---|---|---|---|")
    for hh, (d, spread, n, s) in rows.items():
        print(f"| {hh:g} | {n} | {d:.4f} | {spread:.4f} | {100 * (d / finest - 1):+.2f} % | {1e3 * s:.1f} |")
    print(f"\ntime steps at h = {h:g} µm:")
    print("| steps per cycle | bow per cycle (µm) | spread of 4 cycles | vs 80 steps | ms per step |")
    print("|---|---|---|---|---|")
    steps = {}
    for n in (80, 40, 20, 10):
        try:
            steps[n] = per_cycle(case, h, args.cycles, n)
        except RuntimeError as error:           # reported, not hidden: a row of the table
            print(f"| {n} | Newton failed: {error} | | | |")
    for n, (d, spread, _, s) in sorted(steps.items()):
        print(f"| {n} | {d:.4f} | {spread:.4f} | {100 * (d / steps[80][0] - 1):+.2f} % | {1e3 * s:.1f} |")
    print(f"\nreadings of Eq. 31 at h = {h:g} µm (all rows coordinated, c4 = 1):")
    print("| strain amplitude | phase lag per row | bow per cycle (µm) |")
    print("|---|---|---|")
    for strain, lag, label in ((0.1, 2 * np.pi / 18, "2π/18"), (0.2, 2 * np.pi / 18, "2π/18"),
                               (0.1, 0.0, "0 (in phase)"), (0.1, np.pi / 2, "π/2")):
        print(f"| {strain:g} | {label} | {per_cycle(case, h, args.cycles, strain_c=strain, phase_lag=lag)[0]:.4f} |")
    step = rows[h][3] if h in rows else per_cycle(case, h, 2)[3]
    n = case.run.steps_per_cycle
    print(f"\nmesh h = {h:g} µm: {1e3 * step:.1f} ms per step, {n * step:.2f} s per cycle, "
          f"projected 1 day (1440 cycles): {1440 * n * step / 60:.1f} min")
    ours, ref, its = first_steps(case, h, args.reference_steps)
    print(f"first {args.reference_steps} steps of the case from rest at h = {h:g} µm: ours {1e3 * ours:.1f} ms per step; "
          f"reference (scikit-fem forms, full Newton, spsolve; {its} Newton iterations) {ref:.2f} s per step; "
          f"speed ratio {ref / ours:.0f}x")
    if args.day:
        s = json.loads(args.day.read_text())
        print(f"measured 1-day run: {s['cycles']} cycles, {s['steps']} steps, {s['wall_s'] / 60:.1f} min, "
              f"bow {s['bow_displacement_um']:.1f} µm, {1e3 * s['wall_s'] / s['steps']:.1f} ms per step "
              f"(mesh h = {s['mesh']['mesh_size_um']:g} µm, {s['mesh']['triangles']} triangles)")


if __name__ == "__main__":
    main()
