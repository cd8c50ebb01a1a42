"""``llp robustness``: which of the paper's conclusions survive its ambiguities (docs/robustness.md).

Every sweep file of ``cases/sweeps/robustness/`` is one ledger entry
(docs/interpretation.md): ``default.toml`` holds the ledger's default, and
each ``[[runs]]`` table of the others is one other defensible reading, varied
alone.  Each file names the paper's twelve experiments as its bases (or, for
a reading that concerns some of them only, those; the others are then the
default's) and the same screening fidelity (its ``[set]`` table and
``hours``, or more where a reading polarises later); ``full_fidelity/default_full.toml`` is the default at the cases' own
fidelity over the whole day, against which the screening is checked.

A screening run stops after ``hours`` and its day is extrapolated: the day's
distance is the distance reached plus the last simulated hour's mean speed
over the hours left, and each mean stress likewise (:func:`day_estimate`).
The conclusions are tested on the estimates (coupling/studies/conclusions.py), per
reading; the mean-stress readings of ledger S1 are outputs of every run, so
their rows come from the default's runs at no extra cost.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from llpmodel.coupling.cases.case import CaseError
from llpmodel.coupling.figures import robustness as figures_robustness
from llpmodel.coupling.studies import robustness_doc
from llpmodel.coupling.studies.robustness_doc import summary_path
from llpmodel.coupling.studies.conclusions import CONCLUSIONS, Estimate, Verdict, stress_order
from llpmodel.coupling.run.output import complete_run, replaced_together, same_numbers
from llpmodel.coupling.cases.runcase import CASES_DIR
from llpmodel.coupling.llp.units import DAY_H
from llpmodel.coupling.cases.sweepspec import Sweep, load_sweep

SHEETS = CASES_DIR / "sweeps" / "robustness"
FULL = SHEETS / "full_fidelity" / "default_full.toml"
DEFAULT = "default"
#: the mean-stress readings of ledger S1 besides the default (von_mises_llp), as run means
STRESS_READINGS = ("von_mises_cells", "von_mises_ecm", "pressure_llp")
EXPERIMENTS = ("wt", "apc", "su5402", "dkk1", "leaders_r18", "leaders_r17_r18", "leaders_r16_r18",
               "leaders_front", "reversed_r1", "reversed_r1_r2", "reversed_r1_r3", "reversed_r1_r5")


def day_estimate(summary: dict[str, Any], day_h: float = DAY_H) -> dict[str, float]:
    """The day's bow displacement (µm) and run-mean stresses (Pa) of a run, extrapolated from its last
    simulated hour when it stopped before ``day_h`` (a run of the whole day: its own numbers)."""
    per_cycle = np.asarray(summary["per_cycle_bow_um"], dtype=float)
    period = float(summary["dt_s"]) * summary["steps"] / summary["cycles"]
    day = round(day_h * 3600.0 / period)
    hour = max(1, round(3600.0 / period))
    left = max(day - per_cycle.size, 0)
    if left and per_cycle.size < hour:
        raise ValueError(f"{summary['case']}: {per_cycle.size} cycles, fewer than an hour to extrapolate from")
    out = {"distance_um": float(summary["bow_displacement_um"]) + (per_cycle[-hour:].mean() * left if left else 0.0)}
    for name in ("von_mises_llp", *STRESS_READINGS):
        s = np.asarray(summary["per_cycle"][name], dtype=float)
        out[name] = float((s.sum() + s[-hour:].mean() * left) / (s.size + left))
    return out


@dataclass(frozen=True)
class Reading:
    """One row of the map: a ledger entry's reading, the sheet it was run in, its overrides."""

    ledger: str
    label: str
    sheet: str
    overrides: dict[str, Any]


def load_sheets(folder: Path | None = None) -> tuple[dict[str, Sweep], list[Reading]]:
    """The sweep files of ``folder`` (default :data:`SHEETS`), checked to share the default's fidelity
    and experiments, and the readings."""
    folder = SHEETS if folder is None else folder
    paths = sorted(folder.glob("*.toml"))
    sheets = {p.stem: load_sweep(p) for p in paths}
    if DEFAULT not in sheets:
        raise CaseError(f"{folder}: no {DEFAULT}.toml (the ledger's default reading)")
    base = sheets[DEFAULT]
    if [Path(b).stem for b in base.bases] != list(EXPERIMENTS) or len(base.runs) // len(base.bases) < 1:
        raise CaseError(f"{base.source}: sweep.base must list the twelve experiments {list(EXPERIMENTS)}")
    readings = [Reading("", "default (the ledger's)", DEFAULT, {})]
    for name, sheet in sheets.items():
        if name == DEFAULT:
            continue
        if sheet.fixed != base.fixed or sheet.hours < base.hours or sheet.kind != "run":
            raise CaseError(f"{sheet.source}: its [set] must be the default's ({base.fixed}) and sweep.hours at "
                            f"least the default's ({base.hours:g} h): one screening fidelity for the map")
        unknown = {Path(b).stem for b in sheet.bases} - set(EXPERIMENTS)
        if unknown:
            raise CaseError(f"{sheet.source}: sweep.base = {sorted(unknown)}: not one of the twelve experiments")
        if not sheet.ledger:
            raise CaseError(f"{sheet.source}: sweep.ledger must name the ledger entry it reads")
        sets = list({json.dumps(r.overrides, sort_keys=True): r.overrides for r in sheet.runs}.values())
        for overrides in sets:
            label = ", ".join(f"{k.split('.')[-1]} = {v:.4g}" if isinstance(v, float) else
                              f"{k.split('.')[-1]} = {v}" for k, v in overrides.items())
            readings.append(Reading(sheet.ledger, label, name, overrides))
    order = {"": 0, **{ledger: k + 1 for k, ledger in enumerate(sorted({r.ledger for r in readings} - {""}))}}
    return sheets, sorted(readings, key=lambda r: order[r.ledger])


def estimates(sheet: Sweep, runs: Path, overrides: dict[str, Any],
              folders: dict[str, Path] | None = None) -> dict[str, Estimate]:
    """Per experiment of ``sheet`` under ``overrides``: the seeds' estimates (each run read from its
    folder in ``folders`` where named there, else from the sheet's)."""
    out = {}
    for base in sheet.bases:
        chosen = [r for r in sheet.runs if r.base == base.stem and r.overrides == overrides]
        days, polarity, failed, ran = [], None, "", 0
        for run in chosen:
            path = summary_path(sheet, runs, run, folders)
            if not path.exists():
                failed = failed or f"{run.name}: not run"
                continue
            s = json.loads(path.read_text())
            ran += 1
            polarity = s["polarity"]["time_h"]
            if s["status"] != "complete":
                failed = failed or f"failed at {s['t_s'][-1] / 3600:.2f} h, bow at {s['bow_displacement_um']:.0f} µm: {s.get('error', '')}"
                continue
            days.append(day_estimate(s))
        if failed or not days:
            out[base.stem] = Estimate(None, None, None, polarity, len(days), failed or "no run", ran=ran)
            continue
        d = [x["distance_um"] for x in days]
        out[base.stem] = Estimate(float(np.mean(d)), (min(d), max(d)),
                                  float(np.mean([x["von_mises_llp"] for x in days])), polarity, len(days), ran=ran,
                                  stresses={n: float(np.mean([x[n] for x in days])) for n in STRESS_READINGS})
    return out


def with_seed_spread(e: dict[str, Estimate], default: dict[str, Estimate]) -> dict[str, Estimate]:
    """A reading run at one seed takes the default's relative spread over its seeds, experiment by
    experiment, so that its verdicts say too whether they would turn within the seeds."""
    out = {}
    for name, x in e.items():
        d = default.get(name)
        if x.seeds == 1 and x.distance is not None and d is not None and d.distance and d.seeds > 1:
            lo, hi = d.distance_range
            x = replace(x, distance_range=(x.distance * lo / d.distance, x.distance * hi / d.distance))
        out[name] = x
    return out


def corrected(e: dict[str, Estimate], screen: dict[str, Estimate], full: dict[str, Estimate]) -> dict[str, Estimate]:
    """``e`` with each experiment's distance and stress scaled by the ratio of the full-fidelity day to
    the screening at the default reading (experiments without both left as they are)."""
    out = {}
    for name, x in e.items():
        s, f = screen.get(name), full.get(name)
        if x.distance is not None and s and f and s.distance and f.distance and s.stress and f.stress:
            k = f.distance / s.distance
            x = replace(x, distance=x.distance * k, stress=x.stress * f.stress / s.stress,
                        distance_range=tuple(d * k for d in x.distance_range))
        out[name] = x
    return out


def fragile(table: list, screen: dict[str, Estimate], full: dict[str, Estimate] | None) -> list[dict[str, bool]]:
    """Per row of ``table``, the conclusions whose verdict turns once the screening's error at the
    default is corrected for (none without full-fidelity runs)."""
    if full is None:
        return [dict.fromkeys(CONCLUSIONS, False) for _ in table]
    out = []
    for _, e, v in table:
        again = verdicts(corrected(e, screen, full))
        out.append({t: v[t].holds is not None and again[t].holds != v[t].holds for t in CONCLUSIONS})
    return out


def verdicts(e: dict[str, Estimate]) -> dict[str, Verdict]:
    return {title: test(e) for title, test in CONCLUSIONS.items()}


def run_sheets(sheets: list[Sweep], runs: Path, client, log: Callable[[str], None] = print) -> None:
    from llpmodel.coupling.studies.sweep import run_sweep

    for sheet in sheets:
        run_sweep(sheet, runs, client, log)


def full_folders(sheet: Sweep, runs: Path, report: Path | None) -> dict[str, Path]:
    """Where each full-fidelity day of ``sheet`` lies: in the map's own folder where complete there;
    else the reproduction report's run of its experiment (``report/<experiment>``, made by
    ``llp report``) where that run's numbers are the day's (the same configuration but for its name
    and output, the same physics code: :func:`~llpmodel.coupling.run.output.same_numbers`); else the
    map's own folder, where it is to be made."""
    own = sheet.runs_folder(runs)
    out = {}
    for run in sheet.runs:
        theirs = None if report is None else report / run.base
        reuse = not complete_run(run.case, own) and theirs is not None and same_numbers(run.case, theirs)
        out[run.name] = theirs if reuse else own / run.name
    return out


def main(runs: Path, docs: Path, client=None, full: bool = True, log: Callable[[str], None] = print,
         report: Path | None = None) -> Path:
    """Run what is missing on ``client`` (None: nothing is run) and write ``docs/robustness.md``; the
    full-fidelity days the report's runs in ``report`` already hold are read from there
    (:func:`full_folders`), not made again."""
    from llpmodel.coupling.studies.sweep import run_all

    start = time.perf_counter()
    sheets, readings = load_sheets()
    full_sheet = load_sweep(FULL)
    folders = full_folders(full_sheet, runs, report)
    if client is not None:
        run_sheets([sheets[DEFAULT], *(s for n, s in sheets.items() if n != DEFAULT)], runs, client, log)
        if full:
            borrowed = robustness_doc.borrowed(full_sheet, runs, folders)
            own = [r for r in full_sheet.runs if folders[r.name] not in borrowed]
            if borrowed:
                log(f"sweep {full_sheet.name}: {len(borrowed)} of {len(full_sheet.runs)} days are the report's "
                    f"runs in {report}, with the same numbers")
            run_all(full_sheet.kind, own, full_sheet.runs_folder(runs), client, log, full_sheet.name)
    default = estimates(sheets[DEFAULT], runs, {})
    if not any(e.ran for e in default.values()):
        # a map of n/a cells would replace the page made from runs
        raise CaseError(f"--runs {runs}: holds no run of the default reading ({sheets[DEFAULT].source}); "
                        "nothing written (run llp robustness without --no-run, or give the --runs of a run)")
    table = []
    for reading in readings:
        e = default if reading.sheet == DEFAULT else {**default, **with_seed_spread(
            estimates(sheets[reading.sheet], runs, reading.overrides), default)}
        table.append((reading, e, verdicts(e)))
    stress_rows = [(name, stress_order(default, {n: e.stresses.get(name) for n, e in default.items()}))
                   for name in STRESS_READINGS]
    # the full-fidelity days wherever they exist, run in this call or an earlier one
    full_e = estimates(full_sheet, runs, {}, folders)
    full_e = full_e if any(x.distance is not None for x in full_e.values()) else None
    path = docs / "robustness.md"
    with replaced_together(path, docs / "robustness.png") as (md, png):
        figures_robustness.distance_png(png, table, EXPERIMENTS)
        md.write_text(robustness_doc.markdown(table, stress_rows, full_e, sheets, full_sheet, runs,
                                                  None if client is None else time.perf_counter() - start,
                                                  fragile(table, default, full_e),
                                                  folders))
    return path
