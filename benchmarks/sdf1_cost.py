"""What SDF-1 costs: the coupled wild type with the fifth species beside the same day without it.

    python benchmarks/sdf1_cost.py [--hours 24] [--repeats 1]

Runs, one after the other in this process, with no output folder and the
four species' chemistry replayed from its cache in both (so the difference
is S alone: its steps on the stripe, the maps between the grid and the cells,
the readings):
1. ``cases/run/wt.toml`` (the paper's four species);
2. ``cases/sdf1/wt.toml`` (the same case with ``[sdf1]`` at its defaults);
and prints their wall times, S's steps and their mean cost, and the ratio
(issue 26 asks for at most 1.15).  The two days differ in their mechanics
too (SDF-1 changes who pulls and how hard), so the table gives the Newton
iterations of each and the cost per iteration beside the ratio per day, and
the time spent in S itself (``SDF1Source.advance_to`` less the four species'
replay inside it: S's steps, the maps between the grid and the cells), which
is what the fifth species adds to any day whatever its mechanics does.

Wall-clock times: run it on an otherwise idle machine.
"""

from __future__ import annotations

import argparse
import time

from llpmodel.coupling.cases.runcase import CASES_DIR, load_run_case


def _timed_sdf1(spent: dict[str, float]) -> None:
    """Accumulate the wall time of every ``SDF1Source.advance_to`` and of the inner replay within it."""
    from llpmodel.coupling.run.sdf1source import SDF1Source

    step = SDF1Source.advance_to

    def advance_to(self, t: float):
        if not isinstance(self.inner, _Wrapped):
            replay = self.inner.advance_to

            def inner_advance_to(t_inner: float):
                start = time.perf_counter()
                out = replay(t_inner)
                spent["replay"] += time.perf_counter() - start
                return out
            self.inner = _Wrapped(self.inner, inner_advance_to)
        start = time.perf_counter()
        out = step(self, t)
        spent["sdf1"] += time.perf_counter() - start
        return out
    SDF1Source.advance_to = advance_to


class _Wrapped:
    """``inner`` with its ``advance_to`` timed; every other attribute is the inner source's."""

    def __init__(self, inner, advance_to) -> None:
        self._inner, self.advance_to = inner, advance_to

    def __getattr__(self, name: str):
        return getattr(self._inner, name)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--hours", type=float, default=24.0)
    parser.add_argument("--repeats", type=int, default=1)
    args = parser.parse_args()
    from llpmodel.coupling.run.coupledrun import prepare_chemistry, run_coupled

    cases = {"without SDF-1 (cases/run/wt.toml)": load_run_case(CASES_DIR / "run" / "wt.toml"),
             "with SDF-1 (cases/sdf1/wt.toml)": load_run_case(CASES_DIR / "sdf1" / "wt.toml")}
    cases = {k: c.with_overrides(hours=args.hours) for k, c in cases.items()}
    for case in cases.values():
        prepare_chemistry(case)
    spent = {"sdf1": 0.0, "replay": 0.0}
    _timed_sdf1(spent)
    walls, summaries = {}, {}
    for name, case in cases.items():
        best = float("inf")
        for _ in range(args.repeats):
            start = time.perf_counter()
            summaries[name] = run_coupled(case, None, progress=False).summary
            best = min(best, time.perf_counter() - start)
        walls[name] = best
    print(f"{args.hours:g} h simulated, best of {args.repeats}; mechanics h = "
          f"{next(iter(cases.values())).mech.geometry.mesh_size:g} µm")
    print("| run | wall (s) | per simulated day (min) | Newton iterations per step | ms per Newton iteration "
          "| bow (µm) |")
    print("|---|---|---|---|---|---|")
    steps = next(iter(cases.values())).cycles * next(iter(cases.values())).mech.run.steps_per_cycle
    per_iteration = {}
    for name, wall in walls.items():
        s = summaries[name]
        its = s["newton"]["iterations_mean"]
        per_iteration[name] = 1e3 * wall / steps / its
        print(f"| {name} | {wall:.1f} | {wall * 24.0 / args.hours / 60:.2f} | {its:.2f} | {per_iteration[name]:.2f} "
              f"| {s['bow_displacement_um']:.0f} |")
    (a, b) = walls.values()
    (pa, pb) = per_iteration.values()
    sdf1 = summaries["with SDF-1 (cases/sdf1/wt.toml)"]["sdf1"]["steps"]
    print(f"with / without SDF-1: {b / a:.3f} per day, {pb / pa:.3f} per Newton iteration")
    print(f"S: {sdf1['accepted']} accepted and {sdf1['rejected']} rejected steps")
    own = (spent["sdf1"] - spent["replay"]) / args.repeats
    print(f"S itself (its steps and maps, less the replay): {own:.1f} s a run, {own / a:.3f} of the day without SDF-1")


if __name__ == "__main__":
    main()
