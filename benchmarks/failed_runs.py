r"""The calibration's runs that failed "far from equilibrium", rebuilt as case files (issue 37, part 1).

    python benchmarks/failed_runs.py --out runs/failed_cases [--page-rev 2aaa66e] [--page FILE]
    # one of them (minutes to hours), one thread per library as in the calibration's dask workers:
    env OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1 NUMBA_NUM_THREADS=1 \
        llp run runs/failed_cases/wave1-wt-00.toml --out runs/failed

    # the same case at the code that made the runs (22accfb), without touching this worktree:
    mkdir -p /tmp/at22/src /tmp/at22/pkg/llpmodel
    git archive 22accfb chem mech coupling cases | tar -x -C /tmp/at22/src
    for d in chem mech coupling cases; do ln -s /tmp/at22/src/$d /tmp/at22/pkg/llpmodel/$d; done
    PYTHONPATH=/tmp/at22/pkg .venv/bin/python -c "import sys; from llpmodel.coupling.cli import main; \
        sys.exit(main(sys.argv[1:]))" run runs/failed_cases/wave1-wt-00.toml --out runs/failed_22accfb

docs/calibration.md (made by ``llp calibrate cases/calibration/sec32.toml`` at 22accfb, physics
code 41d44b9bc967a532, the same from b638dde to 2aaa66e) names 16 runs of waves 1 and 2 that ended
"the accepted state is far from equilibrium" and four full-fidelity days at its check point 2 that
failed; their run folders are not kept.  It prints each run's inputs with 4 significant digits,
but the runs had 6 (coupling/cases/calibration.py: ``Input.override`` writes ``f"{v:.6g} {unit}"``
into the case).  This script rebuilds each run's exact case from the calibration file:

- wave 1: the design is ``latin_hypercube(space, 32, seed)`` (coupling/stats/design.py), fixed by
  the file's seed; a run ``wave1-<experiment>-NN`` is design point NN;
- wave 2 and the check points are points of the fixed scrambled Sobol' sample of the cube
  (``cube_sample(space, 14, seed)``, snapped) that the history match chose with wave 1's emulators
  (coupling/stats/history.py: ``_refocused``; coupling/studies/calibrate.py: ``check_points``).
  Wave 1's outputs are not in the repository, so the choice cannot be redone; but the sample is
  fixed, and the sample point whose printed (4-digit) inputs equal the page's, if it is the only
  one, is the run's point;
- the run's case is the calibration's own sweep of that point (``Calibration.sweep``: the
  experiment's base case, the file's [fidelity] and hours, or for a full check day the case's own
  fidelity and day with one snapshot; seed 0), written as a TOML case file for ``llp run``.  Each
  written file is loaded back and its resolved configuration compared with the sweep's.

The calibration ran each case as a task of a dask worker that held BLAS, OpenMP and numba to one
thread (coupling/run/threads.py: ``single_threaded``); the index's command sets the same variables.
A point not found (or not unique) falls back to the page's rounded values, flagged in the index.
Every wave-1 point is checked against the page: the rounded values must be the page's.  Out: one
``<run name>.toml`` per run and ``index.json`` (inputs, hours, fidelity, what the page said).
Nothing is simulated; it takes a few seconds.
"""

from __future__ import annotations

import argparse
import json
import platform
import re
import subprocess
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import scipy

from llpmodel.coupling.cases.calibration import Calibration, Experiment, load_calibration
from llpmodel.coupling.cases.case import read_toml
from llpmodel.coupling.cases.runcase import load_run_case
from llpmodel.coupling.cases.sweepspec import SweepRun, with_overrides
from llpmodel.coupling.run.output import source_version
from llpmodel.coupling.run.threads import VARIABLES
from llpmodel.coupling.stats.design import cube_sample, latin_hypercube
from llpmodel.coupling.studies.calibrate import SAMPLE_M, space_of

ROOT = Path(__file__).resolve().parents[1]
CALIBRATION = ROOT / "cases" / "calibration" / "sec32.toml"
#: the commit whose docs/calibration.md lists the failures (the page is unchanged since, up to today)
PAGE_REV = "2aaa66e"
#: the environment of the calibration's runs (a dask worker's single_threaded(), coupling/run/threads.py)
SINGLE = " ".join(f"{v}=1" for v in VARIABLES)
#: a failed run of the waves, as the page prints it
FAILED = re.compile(r"(wave(\d+)-(\w+?)-(\d+)) \((E_ecm = [^()]*?)\): step (\d+): (the accepted state is far from "
                    r"equilibrium) \(relative residual ([0-9.eE+-]+);")
#: a full-fidelity check day that failed: | point | experiment | screening distance | failed at h (µm) |
CHECK_FAILED = re.compile(r"^\| (\d+) \| (\w+) \| (\d+) \| failed at ([0-9.]+) h \(([0-9.]+) µm\)", re.M)
POINT = re.compile(r"^Point (\d+): (E_ecm = .*)\.$", re.M)
HEADER = re.compile(r"at git commit `([0-9a-f]+)` \(physics code `([0-9a-f]+)`\)")


def git(*args: str) -> str:
    return subprocess.run(["git", "-C", str(ROOT), *args], check=True, capture_output=True, text=True).stdout


def labels(cal: Calibration, u: np.ndarray) -> str:
    """A point's inputs as the page prints them (``Input.label``: 4 significant digits)."""
    return ", ".join(f"{i.name} = {i.label(i.value(float(x)))}" for i, x in zip(cal.inputs, u))


def parse_labels(cal: Calibration, text: str) -> dict[str, float | str]:
    """The page's printed inputs of a point: name -> value (a number, or a level)."""
    out: dict[str, float | str] = {}
    for part in text.split(", "):
        name, _, value = part.partition(" = ")
        inp = next(i for i in cal.inputs if i.name == name)
        out[name] = value if inp.categorical else float(value.split()[0])
    return out


def rounded_point(cal: Calibration, printed: dict[str, float | str]) -> np.ndarray:
    """The unit coordinates of the page's rounded values (the fallback where the point is not found)."""
    return np.array([i.unit_of(printed[i.name]) for i in cal.inputs])


def toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    raise TypeError(f"no TOML for {v!r}")


def toml_key(k: str) -> str:
    return k if re.fullmatch(r"[A-Za-z0-9_-]+", k) else json.dumps(k)


def toml_text(doc: dict[str, Any], head: list[str] | None = None) -> str:
    """A TOML document of nested tables of scalars and lists (what a case file holds)."""
    head = head or []
    scalars = [(k, v) for k, v in doc.items() if not isinstance(v, dict)]
    lines = ([f"[{'.'.join(toml_key(h) for h in head)}]"] if head and scalars else [])
    lines += [f"{toml_key(k)} = {toml_value(v)}" for k, v in scalars]
    text = "\n".join(lines) + ("\n\n" if lines else "")
    for k, v in doc.items():
        if isinstance(v, dict):
            text += toml_text(v, head + [k])
    return text


def case_data(cal: Calibration, experiment: Experiment, run: SweepRun, full: bool) -> dict[str, Any]:
    """The case file of ``run`` as the sweep built it: the base case with the sweep's [set], the run's
    overrides and its seed, and the experiment's hours (screening) or the case's own day (full)."""
    base = (cal.source.parent / experiment.case) if experiment.case.endswith(".toml") \
        else ROOT / "cases" / "run" / f"{experiment.case}.toml"
    raw = read_toml(base)
    for key in ("chemistry", "mechanics"):       # a base given as a path stays the same file
        ref = raw.get("case", {}).get(key, "")
        if isinstance(ref, str) and ref.endswith(".toml"):
            raw["case"][key] = str((base.parent / ref).resolve())
    fixed: dict[str, Any] = {"run.snapshots": 1} if full else dict(cal.fidelity)
    data = with_overrides(raw, {**fixed, **run.overrides, "case.seed": run.seed})
    if not full:
        data = with_overrides(data, {"run.duration": f"{experiment.hours:g} h"})
    return data


def fidelity(resolved: dict[str, Any]) -> dict[str, Any]:
    """What a run's cost and accuracy depend on, from its resolved configuration."""
    m = resolved["mechanics"]
    return {"hours": resolved["duration_s"] / 3600.0, "cycles": resolved["cycles"],
            "snapshots": resolved["snapshots"], "sync_interval_s": resolved["coupling"]["sync_interval"],
            "mech.mesh_size_um": m["geometry"]["mesh_size"], "mech.steps_per_cycle": m["run"]["steps_per_cycle"],
            "mech.threads": m["threads"], "mech.predictor": m["predictor"], "mech.ecm_rate": m["ecm_rate"],
            "mech.factor": m["factor"], "mech.du_tol": m["du_tol"], "mech.refresh_ratio": m["refresh_ratio"],
            "chem.mesh_size_um": resolved["chemistry"]["geometry"]["mesh_size"], "seed": m["seed"]}


def comparable(resolved: dict[str, Any]) -> str:
    return json.dumps({k: v for k, v in resolved.items() if k not in ("name", "source")},
                      sort_keys=True, default=str)


def page_text(args: argparse.Namespace) -> tuple[str, str]:
    if args.page is not None:
        return args.page.read_text(), str(args.page)
    return git("show", f"{args.page_rev}:docs/calibration.md"), f"{args.page_rev}:docs/calibration.md"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, required=True, help="folder of the case files and index.json")
    ap.add_argument("--page-rev", default=PAGE_REV, help=f"git revision of docs/calibration.md (default {PAGE_REV})")
    ap.add_argument("--page", type=Path, help="a calibration page file instead of --page-rev")
    ap.add_argument("--calibration", type=Path, default=CALIBRATION, help="the calibration file (default sec32)")
    args = ap.parse_args()

    page, page_source = page_text(args)
    cal = load_calibration(args.calibration)
    space = space_of(cal)
    wave1 = latin_hypercube(space, cal.points_of(1), cal.seed)
    sample = space.snapped(cube_sample(space, SAMPLE_M, cal.seed))
    sample_labels: dict[str, list[int]] = {}
    for k, p in enumerate(sample):
        sample_labels.setdefault(labels(cal, p), []).append(k)
    experiments = {e.name: e for e in cal.experiments}

    def locate(wave: int | None, index: int, printed: str) -> tuple[np.ndarray, str, bool]:
        """The run's unit point, how it was found, and whether it is exact."""
        if wave == 1:
            u = wave1[index]
            if labels(cal, u) == printed:
                return u, f"wave 1's Latin hypercube (seed {cal.seed}), point {index}; its rounding is the page's", True
            return (rounded_point(cal, parse_labels(cal, printed)),
                    f"ROUNDED: wave 1's design point {index} ({labels(cal, u)}) is not the page's", False)
        hits = sample_labels.get(printed, [])
        if len(hits) == 1:
            return sample[hits[0]], (f"the only point of the cube sample (Sobol', 2^{SAMPLE_M}, seed {cal.seed}) "
                                     f"whose rounding is the page's: sample index {hits[0]}"), True
        return (rounded_point(cal, parse_labels(cal, printed)),
                f"ROUNDED: {len(hits)} points of the cube sample round to the page's values", False)

    jobs = []   # (name, wave, experiment, index, printed inputs, page facts, full)
    for m in FAILED.finditer(page):
        name, wave, exp, index, printed, step, error, residual = m.groups()
        jobs.append((name, int(wave), exp, int(index), printed,
                     {"step": int(step), "relative_residual": float(residual), "error": error}, False))
    points = {int(k): text for k, text in POINT.findall(page)}
    n_checks = len(points)
    for m in CHECK_FAILED.finditer(page):
        point, exp, screening, hour, bow = m.groups()
        index = int(point) - 1
        width = len(str(n_checks - 1))
        jobs.append((f"check-full-{exp}-{index:0{width}d}", None, exp, index, points[int(point)],
                     {"failed_at_h": float(hour), "bow_um": float(bow), "screening_distance_um": float(screening),
                      "error": "full-fidelity day failed (the page prints when and how far, not the message)"},
                     True))
    if not jobs:
        sys.exit(f"{page_source}: no failed runs found")

    args.out.mkdir(parents=True, exist_ok=True)
    rows, by_point = [], {}
    for name, wave, exp, index, printed, said, full in jobs:
        e = experiments[exp]
        u, how, exact = locate(wave, index, printed)
        key = (wave, index)
        if key in by_point and not np.array_equal(by_point[key], u):
            how += f"; WARNING: another run of point {index} was located elsewhere"
        by_point[key] = u
        label = "check-full" if full else f"wave{wave}"
        run = cal.sweep(label, e, u[None], full=full).runs[0]
        run = replace(run, name=name, case=replace(run.case, name=name))
        data = case_data(cal, e, run, full)
        path = args.out / f"{name}.toml"
        command = f"env {SINGLE} llp run {path} --out runs/failed"
        text = (f"# {name}: rebuilt by benchmarks/failed_runs.py from {cal.source.relative_to(ROOT)} "
                f"({'exact' if exact else 'ROUNDED inputs'})\n# {how}\n# run: {command}\n\n" + toml_text(data))
        path.write_text(text)
        written = load_run_case(path)
        same = comparable(written.resolved()) == comparable(run.case.resolved())
        if not same:
            print(f"{name}: WARNING: the written case does not resolve to the sweep's", file=sys.stderr)
        rounded_again = labels(cal, u) == printed
        rows.append({
            "name": name, "wave": wave if wave is not None else "check (full fidelity)", "experiment": exp,
            "base_case": e.case, "point": index, "exact": exact, "how": how,
            "inputs": {i.name: i.value(float(x)) for i, x in zip(cal.inputs, u)},
            "case_overrides": run.overrides,
            "unit_point": [float(x) for x in u],
            "rounded_as_page": labels(cal, u), "page_inputs": printed, "rounding_matches_page": rounded_again,
            "hours": written.duration / 3600.0, "fidelity": fidelity(written.resolved()),
            "set": {"run.snapshots": 1} if full else dict(cal.fidelity),
            "page": said, "calibration_folder": f"runs/calibration/{cal.name}/{'check' if full else label}/{name}",
            "case_file": str(path), "resolves_as_sweep": same,
            "command": command})
        print(f"{name:28s} {'exact  ' if exact else 'ROUNDED'} {rows[-1]['hours']:4g} h  "
              f"{'matches' if rounded_again else 'DIFFERS from'} the page; page: "
              + (f"step {said['step']}, residual {said['relative_residual']}" if not full else
                 f"failed at {said['failed_at_h']} h ({said['bow_um']:g} µm)"))

    head = HEADER.search(page)
    same_file = None
    if head:
        try:
            rel = args.calibration.resolve().relative_to(ROOT)
            same_file = git("show", f"{head.group(1)}:{rel}") == args.calibration.read_text()
        except (ValueError, subprocess.CalledProcessError):
            same_file = None
        if same_file is False:
            print(f"WARNING: {args.calibration} is not the file of {head.group(1)[:7]}, which made the page",
                  file=sys.stderr)
    index = {
        "page": page_source, "page_git_commit": head.group(1) if head else None,
        "page_physics_code": head.group(2) if head else None, "physics_code_today": source_version(),
        "calibration": str(args.calibration), "calibration_as_at_page_commit": same_file, "seed": cal.seed,
        "cube_sample_m": SAMPLE_M,
        "note": ("inputs: the values the runs' cases had (Input.override writes 6 significant digits; "
                 "unit_point gives the design's coordinates). The page prints the first 8 failures of a wave, in "
                 "the order of [experiments] then point: wave 1's other 22 (30 in all) and wave 2's ninth are not "
                 "named anywhere in the repository, nor are wave 1's outputs (wave 2's design cannot be redone, "
                 "only its printed points found in the cube sample). physics_code_today is of this worktree."),
        "environment": {v: "1" for v in VARIABLES},
        "versions": {"python": platform.python_version(), "numpy": np.__version__, "scipy": scipy.__version__},
        "runs": rows}
    (args.out / "index.json").write_text(json.dumps(index, indent=1, ensure_ascii=False, default=str) + "\n")
    exact = sum(r["exact"] for r in rows)
    print(f"{len(rows)} runs ({exact} exact, {len(rows) - exact} rounded) -> {args.out}/index.json")
    if not all(r["rounding_matches_page"] and r["resolves_as_sweep"] for r in rows if r["wave"] == 1):
        sys.exit("wave 1: a rebuilt run does not round to the page's inputs or does not resolve as the sweep's")


if __name__ == "__main__":
    main()
