"""The ``llp`` command: a thin layer over the Python API (:mod:`llpmodel.coupling.api`, docs/api.md).

Each command parses its flags, calls the API (``load``, ``configure`` and ``run`` for
``chem``, ``mech`` and ``run``; ``sweep``, ``report`` and ``robustness`` for the studies) and
prints one line per run; an API error (:class:`~llpmodel.coupling.cases.case.CaseError`) is its one line on stderr.

    llp chem [CASE ...] [--out DIR] [--mesh-size H] [--hours T] [--no-progress]
    llp mech [CASE] [--out DIR] [--cycles N] [--mesh-size H] [--no-progress] [--checkpoint-every N] [--resume]
    llp run  [CASE ...] [--out DIR] [--hours T] [--mesh-size H] [--no-progress] [--no-cache]
             [--checkpoint-every N] [--resume]
    llp report [--runs DIR] [-j N] [--hours T] [--leader-hours T] [--sdf1]
    llp sweep SPEC [--out DIR] [--scheduler ADDRESS] [--workers N]
    llp robustness [--runs DIR] [--docs DIR] [--scheduler ADDRESS] [--workers N] [--no-full] [--no-run]
                   [--report-runs DIR]
    llp calibrate SPEC [--waves N] [--out DIR] [--docs DIR] [--scheduler ADDRESS] [--workers N] [--no-run]

CASE is a case file, a folder of case files, or the name of a case in the
project's ``cases/`` folder (``wt``, ``apc``, ``su5402``, ``dkk1``; for
``llp mech`` in ``cases/mech``, for ``llp run`` in ``cases/run``); with no
CASE the wild type runs (``llp run``: coupled, one day).  Bad input ends with one line on stderr and exit
status 2, leaving no output folder behind.  Two cases of one name are refused (both would write
``<out>/<name>``), and a run folder is written by one run at a time: a second run of it meanwhile
is refused in one line.  ``llp mech`` and ``llp run`` checkpoint
beside their run folder (``<out>/<case>.checkpoint``) and remove it when done;
after a kill, the same command with ``--resume`` continues from it and ends with
the same numbers, bit for bit, as a run never stopped.  A run without ``--resume``
that finds a checkpoint there refuses in one line and leaves it (it holds another
run's hours).  A run that leaves equilibrium (audited residual past 0.1) ends
failed, exit status 1, with what was computed kept; a run too long or a mesh too
fine for memory is refused up front (``LLP_MAX_STEPS``, ``LLP_MAX_SNAPSHOTS``,
``LLP_MAX_TRIANGLES``).  Flags are never abbreviated.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import llpmodel.coupling.api as llp
from llpmodel.coupling import DOCS
from llpmodel.coupling.cases.case import CaseError
from llpmodel.coupling.files import WriteError
from llpmodel.coupling.llp.mesh import unusable_cache
from llpmodel.coupling.run.output import RunFailed
from llpmodel.coupling.stops import taken_as_interrupts
from llpmodel.coupling.studies.pool import interruption


def _fail(err: CaseError) -> int:
    sys.stderr.write(f"llp: error: {err}\n")
    return 2


def _mech(args: argparse.Namespace) -> int:
    try:
        case = llp.configure(llp.load(args.case, kind="mech"), cycles=args.cycles, mesh_size=args.mesh_size)
        result = llp.run(case, out=args.out, progress=not args.no_progress,
                         checkpoint_every=args.checkpoint_every, resume=args.resume)
    except CaseError as err:
        return _fail(err)
    s = result.summary
    print(f"{case.name}: bow {s['bow_displacement_um']:.3f} µm in {s['cycles']} cycles "
          f"(last cycle {s['per_cycle_bow_um'][-1]:.3f} µm); mean stress {s['mean_stress_last_cycle_pa']:.0f} Pa; "
          f"{s['wall_s']:.1f} s -> {result.folder}")
    return 0


def _run(args: argparse.Namespace) -> int:
    try:
        # every case loaded and checked before the first one runs
        cases = [llp.configure(llp.load(p, kind="run"), hours=args.hours, mesh_size=args.mesh_size)
                 for p in llp.case_paths(args.cases, "run")]
        for case in cases:
            if args.hours is not None and abs(case.duration - args.hours * 3600.0) > 1e-6 * case.duration:
                sys.stderr.write(f"llp: {case.name}: --hours {args.hours:g} runs {case.duration / 3600:.4g} h, rounded up "
                                 f"to whole synchronisation intervals of {case.coupling.sync_interval:g} s\n")
            result = llp.run(case, out=args.out, progress=not args.no_progress, use_cache=not args.no_cache,
                             checkpoint_every=args.checkpoint_every, resume=args.resume)
            s = result.summary
            when = result.polarity_h
            print(f"{case.name}: bow {s['bow_displacement_um']:.1f} µm in {case.duration / 3600:g} h; polarity "
                  f"{'never' if when is None else f'{when:.2f} h'} ({s['polarity']['source']}); mean stress "
                  f"{s['stress_readings']['von_mises_llp']['run_mean_pa']:.0f} Pa; {s['wall_s']:.0f} s "
                  f"-> {result.folder}")
    except CaseError as err:
        return _fail(err)
    return 0


def _positive(cast: type, noun: str):
    """An argparse type: ``cast`` of the text, finite and > 0, else a one-line error."""
    def convert(text: str):
        try:
            value = cast(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not {noun}") from None
        if not (value > 0 and value != float("inf")):
            raise argparse.ArgumentTypeError(f"{text!r} must be a positive finite number")
        return value
    return convert


_positive_float = _positive(float, "a number")
_positive_int = _positive(int, "a whole number")


class _Parser(argparse.ArgumentParser):
    def __init__(self, *args, **kwargs) -> None:
        # no abbreviations: "--hour 0.5" was taken as --hours and started a real run
        super().__init__(*args, allow_abbrev=False, **kwargs)

    def error(self, message: str) -> None:  # one line, exit status 2
        sys.stderr.write(f"llp: error: {message}\n")
        raise SystemExit(2)


def _checkpoint_flags(command: argparse.ArgumentParser) -> None:
    command.add_argument("--checkpoint-every", type=_positive_int, metavar="N",
                         help="checkpoint at the first synchronisation time after every N cycles "
                              "(default: the case's run.checkpoint_every, else every 5 min of wall time)")
    command.add_argument("--resume", action="store_true",
                         help="continue from the checkpoint beside the run folder in --out (if there is one); "
                              "without it a run refuses to start over a checkpoint it finds")


def parser() -> argparse.ArgumentParser:
    top = _Parser(prog="llp", description="Allena & Maini (2014) LLP model.")
    sub = top.add_subparsers(dest="command", required=True, parser_class=_Parser)
    chem = sub.add_parser("chem", help="run the chemistry (Eqs 1-4, 15-26) of one or more cases")
    chem.add_argument("cases", nargs="*", metavar="CASE",
                      help="case file, folder of case files, or case name (default: wt)")
    chem.add_argument("--out", type=Path, default=Path("runs"),
                      help="parent folder of the run folders (default: runs)")
    chem.add_argument("--mesh-size", type=_positive_float, metavar="H",
                      help="target triangle size in µm (overrides the case)")
    chem.add_argument("--hours", type=_positive_float, metavar="T",
                      help="simulated time in hours (overrides the case)")
    chem.add_argument("--no-progress", action="store_true", help="no progress bar")
    mech = sub.add_parser("mech", help="run the mechanics under prescribed activation (Eqs 5-7, 27-31)")
    mech.add_argument("case", nargs="?", metavar="CASE",
                      help="case file or name in cases/mech (default: coordinated)")
    mech.add_argument("--out", type=Path, default=Path("runs"), help="parent of the run folder (default: runs)")
    mech.add_argument("--cycles", type=_positive_int, metavar="N", help="number of 60-s cycles (overrides the case)")
    mech.add_argument("--mesh-size", type=_positive_float, metavar="H", help="target triangle size in µm")
    mech.add_argument("--no-progress", action="store_true", help="no progress bar")
    _checkpoint_flags(mech)
    run = sub.add_parser("run", help="the coupled run: chemistry drives the mechanics (default: wt, one day)")
    run.add_argument("cases", nargs="*", metavar="CASE",
                     help="case file, folder of case files, or name in cases/run (default: wt)")
    run.add_argument("--out", type=Path, default=Path("runs"), help="parent of the run folders (default: runs)")
    run.add_argument("--hours", type=_positive_float, metavar="T", help="simulated hours (overrides the case)")
    run.add_argument("--mesh-size", type=_positive_float, metavar="H",
                     help="mechanics triangle size in µm (overrides the case)")
    run.add_argument("--no-progress", action="store_true", help="no progress bar")
    run.add_argument("--no-cache", action="store_true",
                     help="compute the chemistry even when a recording of it is cached")
    _checkpoint_flags(run)
    sweep = sub.add_parser("sweep", help="the runs of a sweep file on dask.distributed, with their table")
    sweep.add_argument("spec", type=Path, metavar="SPEC", help="sweep file (see cases/sweeps/)")
    sweep.add_argument("--out", type=Path, default=Path("runs/sweeps"),
                       help="parent of the sweep's folder (default: runs/sweeps)")
    _cluster_flags(sweep)
    report = sub.add_parser("report", help="run the paper's 12 experiments and write docs/reproduction.md")
    report.add_argument("--runs", type=Path, default=Path("runs/report"),
                        help="folder of the runs, reused where complete and current (default: runs/report)")
    report.add_argument("-j", "--jobs", type=_positive_int, default=1, metavar="N", help="runs at a time")
    report.add_argument("--hours", type=_positive_float, metavar="T",
                        help="simulated hours per run (default: each case's 24 h); for trying the report out")
    report.add_argument("--docs", type=Path, default=DOCS, help="where to write reproduction.md (default: docs/)")
    report.add_argument("--leader-hours", type=_positive_float, metavar="T",
                        help="simulated hours of the 8 Fig. 5 leader runs (a screening fidelity, labelled)")
    report.add_argument("--no-run", action="store_true",
                        help="write the report from the runs already in DIR (c4-reading runs may be missing)")
    report.add_argument("--sdf1", action="store_true",
                        help="instead: the self-generated SDF-1 gradient (cases/sdf1, beside the same cases "
                             "without it in DIR) and docs/sdf1.md")
    robust = sub.add_parser("robustness", help="the paper's conclusions under every reading of the ledger: "
                                               "docs/robustness.md")
    robust.add_argument("--runs", type=Path, default=Path("runs/robustness"),
                        help="parent of the sweeps' folders, reused where complete (default: runs/robustness)")
    robust.add_argument("--docs", type=Path, default=DOCS,
                        help="where to write robustness.md and robustness.png (default: docs/)")
    _cluster_flags(robust)
    robust.add_argument("--no-full", action="store_true",
                        help="skip the full-fidelity days that check the screening (about 1 h on 2 cores)")
    robust.add_argument("--no-run", action="store_true", help="write the map from the runs already in DIR")
    robust.add_argument("--report-runs", type=Path, default=Path("runs/report"), metavar="DIR",
                        help="the reproduction report's runs (llp report --runs): its days with the same numbers "
                             "as the full-fidelity sheet's are read from there, not made again (default: runs/report)")
    cal = sub.add_parser("calibrate", help="designed runs, emulators, Sobol' indices and history matching of a "
                                          "calibration file: docs/calibration.md")
    cal.add_argument("spec", metavar="SPEC", help="calibration file, or the name of one in cases/calibration")
    cal.add_argument("--waves", type=_positive_int, default=2, metavar="N", help="waves of history matching "
                     "(default: 2)")
    cal.add_argument("--out", type=Path, default=Path("runs/calibration"),
                     help="parent of the calibration's run folders, reused where complete (default: runs/calibration)")
    cal.add_argument("--docs", type=Path, default=DOCS,
                     help="where to write calibration.md and its figures (default: docs/)")
    _cluster_flags(cal)
    cal.add_argument("--no-run", action="store_true",
                     help="write the page from the runs already in OUT (a wave with missing runs is the last)")
    return top


def _cluster_flags(parser: argparse.ArgumentParser) -> None:
    """Where a study's runs go: a running dask scheduler, or a LocalCluster of N workers."""
    parser.add_argument("--scheduler", metavar="ADDRESS",
                        help="an existing dask scheduler (default: a LocalCluster on this machine)")
    parser.add_argument("--workers", type=_positive_int, metavar="N",
                        help="LocalCluster workers (default: one per core)")


def _calibrate(args: argparse.Namespace) -> int:
    try:
        study = llp.calibrate(args.spec, args.out, args.waves, args.scheduler, args.workers,
                              run_missing=not args.no_run, docs=args.docs)
    except CaseError as err:
        return _fail(err)
    print(f"calibrate: {args.docs / 'calibration.md'} ({len(study.match.waves)} waves, "
          f"{study.match.waves[-1].fraction:.3%} of the space not ruled out)")
    return 0


def _robustness(args: argparse.Namespace) -> int:
    try:
        path = llp.robustness(args.runs, args.docs, args.scheduler, args.workers, full=not args.no_full,
                              run_missing=not args.no_run, report_runs=args.report_runs)
    except CaseError as err:
        return _fail(err)
    print(f"robustness: {path}")
    return 0


def _report(args: argparse.Namespace) -> int:
    try:
        if args.sdf1:
            if args.leader_hours is not None:
                raise CaseError("--leader-hours: the SDF-1 report has no leader runs; leave it out with --sdf1")
            path = llp.sdf1_report(args.runs, args.jobs, args.hours, run_missing=not args.no_run, docs=args.docs)
        else:
            path = llp.report(args.runs, args.jobs, args.hours, leader_hours=args.leader_hours,
                              run_missing=not args.no_run, docs=args.docs)
    except CaseError as err:
        return _fail(err)
    print(f"report: {path}")
    return 0


def _chem(args: argparse.Namespace) -> int:
    try:
        cases = [llp.configure(llp.load(p, kind="chem"), hours=args.hours, mesh_size=args.mesh_size)
                 for p in llp.case_paths(args.cases, "chem")]
        results = []
        for case in cases:
            result = llp.run(case, out=args.out, progress=not args.no_progress)
            results.append(result)
            s = result.summary
            when = result.polarity_h
            print(f"{case.name}: polarity ({s['polarity']['reading']}) "
                  f"{'never' if when is None else f'{when:.2f} h'}; "
                  f"{json.dumps({k: round(v, 3) for k, v in s['final_region_means'].items()})}; "
                  f"{s['wall_s']:.1f} s -> {result.folder}")
        if len(results) > 1:
            print(f"comparison: {llp.compare_chem(results, args.out)}")
    except CaseError as err:
        return _fail(err)
    return 0


def _sweep(args: argparse.Namespace) -> int:
    try:
        plan = llp.load_sweep(args.spec)
        rows = llp.sweep(plan, args.out, args.workers, args.scheduler)
    except CaseError as err:
        return _fail(err)
    failed = [r for r in rows if r["status"] != "complete"]
    print(f"sweep {plan.name}: {len(rows) - len(failed)} of {len(rows)} runs complete -> "
          f"{args.out / plan.name / 'sweep.csv'}")
    return 1 if failed else 0


#: the commands, by name
COMMANDS = {"chem": _chem, "mech": _mech, "run": _run, "report": _report, "sweep": _sweep,
            "robustness": _robustness, "calibrate": _calibrate}


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    out = getattr(args, "out", None) or getattr(args, "runs", None)
    if out is not None and (why := llp.unwritable(out)) is not None:
        sys.stderr.write(f"llp: error: {'--out' if hasattr(args, 'out') else '--runs'}: {out}: {why}\n")
        return 2
    if (why := unusable_cache()) is not None:       # a setting that cannot work: refused before any command
        sys.stderr.write(f"llp: error: {why}\n")
        return 2
    # SIGTERM (a scheduler's or a worker's stop) ends a run as Ctrl-C does: its temporary folder removed,
    # its checkpoint kept for --resume
    with taken_as_interrupts():
        try:
            return COMMANDS[args.command](args)
        except RunFailed as failed:
            sys.stderr.write(f"llp: error: {failed}\n")
            return 1
        except WriteError as err:       # a run folder another run holds, a full disk: its one line
            sys.stderr.write(f"llp: error: {err}\n")
            return 2
        except (KeyboardInterrupt, SystemError) as error:
            if (stop := interruption(error)) is None:
                raise
            hint = "; a run that checkpointed continues with --resume" if hasattr(args, "resume") else ""
            sys.stderr.write(f"llp: stopped by {str(stop) or 'SIGINT'}; the run in progress was not written{hint}\n")
            return 130

if __name__ == "__main__":
    raise SystemExit(main())
