"""What the coupling costs: the coupled wild type beside the mechanics alone, same mesh and step.

    python benchmarks/coupled_overhead.py [--hours 24]

Runs, one after the other in this process, with no output folder:
1. ``llp mech coordinated`` for the same number of cycles (h = 1 µm, 20 steps per cycle);
2. ``llp run wt`` (coupled: live chemistry, no cache) for ``--hours``;
and prints their wall times, the time per simulated day, and the ratio
(the coupling's overhead: chemistry steps, per-cell means, interpolation,
polarity, stress readings).  The chemistry's early hours need its smallest
steps, so a short run overstates the per-day overhead; the default is a day.

Wall-clock times: run it on an otherwise idle machine.
"""

from __future__ import annotations

import argparse
import time

from llpmodel.coupling.cases.mechcase import load_mech_case
from llpmodel.coupling.run.mechrun import run_mech
from llpmodel.coupling.cases.runcase import CASES_DIR, load_run_case


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--hours", type=float, default=24.0)
    args = parser.parse_args()
    coupled = load_run_case(CASES_DIR / "run" / "wt.toml").with_overrides(hours=args.hours)
    mech = load_mech_case(CASES_DIR / "mech" / "coordinated.toml").with_overrides(cycles=coupled.cycles)
    from llpmodel.coupling.run.coupledrun import run_coupled

    start = time.perf_counter()
    m = run_mech(mech, None, progress=False)
    t_mech = time.perf_counter() - start
    start = time.perf_counter()
    c = run_coupled(coupled, None, progress=False, use_cache=False)
    t_coupled = time.perf_counter() - start
    day = 24.0 / args.hours
    print(f"{args.hours:g} h simulated ({coupled.cycles} cycles, {coupled.cycles * mech.run.steps_per_cycle} "
          f"steps, h = {mech.geometry.mesh_size:g} µm mechanics, {coupled.chem.geometry.mesh_size:g} µm chemistry)")
    print("| run | wall (s) | per simulated day (min) | ms per mechanics step | Newton iterations per step "
          "| ms per Newton iteration |")
    print("|---|---|---|---|---|---|")
    steps = coupled.cycles * mech.run.steps_per_cycle
    per_iteration = []
    for name, wall, s in (("mechanics only (llp mech coordinated)", t_mech, m.summary),
                          ("coupled wt (llp run wt)", t_coupled, c.summary)):
        its = s["newton"]["iterations_mean"]
        per_iteration.append(1e3 * wall / steps / its)
        print(f"| {name} | {wall:.1f} | {wall * day / 60:.1f} | {1e3 * wall / steps:.1f} | {its:.2f} "
              f"| {per_iteration[-1]:.2f} |")
    print(f"coupled / mechanics-only: {t_coupled / t_mech:.3f} per day, "
          f"{per_iteration[1] / per_iteration[0]:.3f} per Newton iteration")
    print(f"chemistry: {c.summary['chemistry']['steps']['accepted']} accepted steps; "
          f"mechanics-only bow {m.summary['bow_displacement_um']:.1f} µm, coupled {c.summary['bow_displacement_um']:.1f} µm")


if __name__ == "__main__":
    main()
