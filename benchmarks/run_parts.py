"""Where the wall time of ``llp run`` goes: setup, chemistry, mechanics steps, trackers, output.

    python benchmarks/run_parts.py [--hours 24] [--case wt]

Runs the coupled case as the command does (live chemistry, output folder with fields,
figures and movie, checkpoints) with a timer around each part, and prints each part's
seconds and share of the run.  What no timer covers is the run loop's own bookkeeping
(c4 interpolation and reading, active strain and rates, the step views) and Python's
start.  The timers add about a microsecond a call.

Wall-clock times: run it on an otherwise idle machine.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from collections import defaultdict
from functools import wraps
from pathlib import Path

from llpmodel.coupling.run import coupledrun

from llpmodel.coupling.figures import run as figures_run
from llpmodel.coupling.run.checkpoint import Checkpointer
from llpmodel.coupling.run.chemsource import LiveChemistry
from llpmodel.coupling.cases.runcase import CASES_DIR, load_run_case
from llpmodel.coupling.run.steptrackers import MovieFrames, Progress, Series, Snapshots, StressReadings
from llpmodel.mech.quasistatic import QuasiStatic

SPENT: dict[str, float] = defaultdict(float)


def _timed(label: str, function):
    @wraps(function)
    def timed(*args, **kwargs):
        start = time.perf_counter()
        try:
            return function(*args, **kwargs)
        finally:
            SPENT[label] += time.perf_counter() - start
    return timed


def _instrument() -> None:
    for owner, name, label in [
            (coupledrun, "llp_mesh", "meshes (gmsh, or their cache)"),
            (QuasiStatic, "__init__", "mechanics setup"),
            (LiveChemistry, "__init__", "chemistry setup"),
            (LiveChemistry, "advance_to", "chemistry (FiPy)"),
            (QuasiStatic, "step", "mechanics steps"),
            (Series, "handle", "trackers: series"),
            (StressReadings, "handle", "trackers: stress readings"),
            (Snapshots, "handle", "trackers: snapshots"),
            (MovieFrames, "handle", "trackers: movie frames"),
            (Progress, "handle", "trackers: progress"),
            (Checkpointer, "handle", "checkpoints"),
            (Snapshots, "write", "output: fields.xdmf"),
            (figures_run, "bow_png", "output: figures"),
            (figures_run, "deformed_png", "output: figures"),
            (figures_run, "alignment_png", "output: figures"),
            (figures_run, "region_means_png", "output: figures"),
            (figures_run, "movie", "output: movie")]:
        setattr(owner, name, _timed(label, getattr(owner, name)))
    invariants = QuasiStatic.invariants
    QuasiStatic.invariants = property(_timed("stress invariants", invariants.fget))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--hours", type=float, default=24.0)
    parser.add_argument("--case", default="wt", help="a case of cases/run (default: wt)")
    args = parser.parse_args()
    case = load_run_case(CASES_DIR / "run" / f"{args.case}.toml").with_overrides(hours=args.hours)
    _instrument()
    with tempfile.TemporaryDirectory() as out:
        start = time.perf_counter()
        summary = coupledrun.run_coupled(case, Path(out), progress=False, use_cache=False).summary
        wall = time.perf_counter() - start
    steps = summary["steps"]
    print(f"llp run {args.case}, {args.hours:g} h ({steps} mechanics steps): {wall:.1f} s")
    print("| part | s | share | ms per step |")
    print("|---|---|---|---|")
    for label, seconds in sorted(SPENT.items(), key=lambda item: -item[1]):
        print(f"| {label} | {seconds:.1f} | {100 * seconds / wall:.1f} % | {1e3 * seconds / steps:.3f} |")
    rest = wall - sum(SPENT.values())
    print(f"| the loop's own bookkeeping and the rest | {rest:.1f} | {100 * rest / wall:.1f} % "
          f"| {1e3 * rest / steps:.3f} |")


if __name__ == "__main__":
    main()
