"""Cost and mesh convergence of the whole-LLP mechanics under the coordinated wave.

    python benchmarks/mech_llp.py [--day runs/day/coordinated/summary.json]

1. Mesh convergence of the per-cycle bow displacement, h = 2, 1.5, 1, 0.75 µm:
   all rows coordinated at once (rows_per_period huge) so the periodic state is
   reached in a few cycles; the mean of cycles 7-8 is reported.
2. At the case's mesh: wall time per step and per 60-s cycle, and the
   projected time of one simulated day (1440 cycles).
3. The first steps of the case from rest, with ours and with the
   straightforward reference (mech/reference.py: scikit-fem forms holding the
   law, full Newton, scipy spsolve): time per step and the speed ratio.
4. With --day, the measured wall time of a 1-day run (llp mech --cycles 1440).

Wall-clock times: run it on an otherwise idle machine.
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from coupling.activation import ActiveStrain
from coupling.chemrun import layout_of
from coupling.mechcase import load_mech_case
from coupling.mesh import llp_mesh
from mech.quasistatic import QuasiStatic
from mech.reference import Reference

CASE = Path(__file__).resolve().parent.parent / "cases" / "mech" / "coordinated.toml"


def per_cycle(case, h: float, cycles: int, **activation) -> tuple[float, int, float]:
    """Bow displacement per cycle (mean of the last two), triangles, wall time per step."""
    layout = layout_of(case)
    mesh = llp_mesh(layout, h)
    qs = QuasiStatic(mesh.points, mesh.triangles, mesh.cell_id, mesh.cap, case.params, du_tol=case.du_tol)
    act = ActiveStrain(layout, replace(case.activation, rows_per_period=1e9, **activation))
    c4 = np.full(layout.n_cells, case.c4)
    n = case.run.steps_per_cycle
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
    return float(np.mean(np.diff(xs)[-2:])), mesh.n_triangles, wall / (cycles * n)


def first_steps(case, h: float, steps: int) -> tuple[float, float, int]:
    """Seconds per step of ours and of the reference on the first steps of the case from rest."""
    layout = layout_of(case)
    mesh = llp_mesh(layout, h)
    act = ActiveStrain(layout, case.activation)
    c4 = np.full(layout.n_cells, case.c4)
    dt = case.activation.period / case.run.steps_per_cycle
    qs = QuasiStatic(mesh.points, mesh.triangles, mesh.cell_id, mesh.cap, case.params, du_tol=case.du_tol)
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
    ap.add_argument("--cycles", type=int, default=8)
    ap.add_argument("--reference-steps", type=int, default=5)
    args = ap.parse_args()
    case = load_mech_case(CASE)
    rows = {h: per_cycle(case, h, args.cycles) for h in (2.0, 1.5, 1.0, 0.75)}
    finest = rows[0.75][0]
    print("| h (µm) | triangles | bow per cycle (µm) | vs h = 0.75 | ms per step |")
    print("|---|---|---|---|---|")
    for h, (d, n, s) in rows.items():
        print(f"| {h:g} | {n} | {d:.4f} | {100 * (d / finest - 1):+.2f} % | {1e3 * s:.1f} |")
    h = case.geometry.mesh_size
    print(f"\nreadings of Eq. 31 at h = {h:g} µm (all rows coordinated, c4 = 1):")
    print("| strain amplitude | phase lag per row | bow per cycle (µm) |")
    print("|---|---|---|")
    for strain, lag, label in ((0.1, 2 * np.pi / 18, "2π/18"), (0.2, 2 * np.pi / 18, "2π/18"),
                               (0.1, 0.0, "0 (in phase)"), (0.1, np.pi / 2, "π/2")):
        print(f"| {strain:g} | {label} | {per_cycle(case, h, args.cycles, strain_c=strain, phase_lag=lag)[0]:.4f} |")
    step = rows[h][2] if h in rows else per_cycle(case, h, 2)[2]
    n = case.run.steps_per_cycle
    print(f"\nmesh h = {h:g} µm: {1e3 * step:.1f} ms per step, {n * step:.2f} s per cycle, "
          f"projected 1 day (1440 cycles): {1440 * n * step / 60:.1f} min")
    ours, ref, its = first_steps(case, h, args.reference_steps)
    print(f"first {args.reference_steps} steps of the case from rest: ours {1e3 * ours:.1f} ms per step; "
          f"reference (scikit-fem forms, full Newton, spsolve; {its} Newton iterations) {ref:.2f} s per step; "
          f"speed ratio {ref / ours:.0f}x")
    if args.day:
        s = json.loads(args.day.read_text())
        print(f"measured 1-day run: {s['cycles']} cycles, {s['steps']} steps, {s['wall_s'] / 60:.1f} min, "
              f"bow {s['bow_displacement_um']:.1f} µm, {1e3 * s['wall_s'] / s['steps']:.1f} ms per step")


if __name__ == "__main__":
    main()
