"""``llp report``: the paper's twelve experiments, coupled, beside the paper's numbers.

Runs (or reuses) the 12 cases of ``cases/run`` and, for the c4-reading
table, the four Fig. 4 cases under each reading of Eq. 31's c4 at a stated
shorter fidelity; then writes ``docs/reproduction.md`` and its figures.  A
run folder is reused when its ``config.json`` equals the case's resolved
configuration and its ``versions.json`` has today's physics code version.
"""

from __future__ import annotations

import json
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

from llpmodel.coupling import DOCS
from llpmodel.coupling.llp.c4reading import C4_READINGS
from llpmodel.coupling.cases.case import CaseError
from llpmodel.coupling.run.output import complete_run, replaced_together
from llpmodel.coupling.run.threads import environment
from llpmodel.coupling.cases.runcase import CASES_DIR, RunCase, load_run_case
from llpmodel.coupling.studies.pool import process_pool

FIG4 = ("wt", "apc", "su5402", "dkk1")
FIG5 = ("leaders_r18", "leaders_r17_r18", "leaders_r16_r18", "leaders_front",
        "reversed_r1", "reversed_r1_r2", "reversed_r1_r3", "reversed_r1_r5")
#: Sec. 3.2: bow displacement after one day (µm) and mean stress (Pa), as the paper prints them
PAPER = {"wt": (2480.0, 583.0), "apc": (193.0, 1236.0), "su5402": (415.0, 1068.0), "dkk1": (3170.0, 781.0)}
#: simulated hours of the c4-reading runs (a screening fidelity, stated in the report)
C4_HOURS = 3.0
#: the default reading, whose short runs are the first hours of the day runs; the wild type's is
#: run anyway, to check that claim bit for bit
DEFAULT_C4 = "per_cell"


def plan(runs: Path, hours: float | None = None, leader_hours: float | None = None
         ) -> list[tuple[RunCase, Path]]:
    """Every (case, parent folder) the report needs; ``leader_hours``: a shorter run for Fig. 5."""
    jobs = []
    for name in FIG4 + FIG5:
        length = leader_hours if name in FIG5 and leader_hours else hours
        case = load_run_case(CASES_DIR / "run" / f"{name}.toml").with_overrides(hours=length)
        jobs.append((case, runs if length == hours else runs / f"{length:g}h"))
    for reading in C4_READINGS:
        for name in FIG4:
            if reading == DEFAULT_C4 and name != "wt":
                continue
            case = load_run_case(CASES_DIR / "run" / f"{name}.toml").with_overrides(hours=hours or C4_HOURS)
            case = replace(case, coupling=replace(case.coupling, c4_reading=reading))
            jobs.append((case, runs / "c4_readings" / reading))
    return jobs


def distinct_chemistries(cases: list[RunCase]) -> list[RunCase]:
    """One case per distinct chemistry (resolved configuration without the case's name and labels)."""
    return list({json.dumps(c.chem.resolved() | {"name": None, "source": None, "description": None},
                            sort_keys=True, default=str): c for c in cases}.values())


def _run_one(job: tuple[RunCase, Path]) -> tuple[str, str, float]:
    from llpmodel.coupling.run.coupledrun import run_coupled

    case, parent = job
    start = time.perf_counter()
    run_coupled(case, parent, progress=False, resume=True)
    return case.name, str(parent), time.perf_counter() - start


def _chemistry(case: RunCase) -> str:
    from llpmodel.coupling.run.coupledrun import prepare_chemistry

    return str(prepare_chemistry(case))


def run_all(runs: Path, jobs_at_once: int, hours: float | None = None, leader_hours: float | None = None,
            log=print) -> dict[str, Any]:
    """Run what is not reusable, ``jobs_at_once`` at a time; the wall times."""
    jobs = plan(runs, hours, leader_hours)
    todo = [j for j in jobs if not complete_run(*j)]
    log(f"report: {len(jobs) - len(todo)} of {len(jobs)} runs reusable, {len(todo)} to run, {jobs_at_once} at a time")
    environment()
    start = time.perf_counter()
    walls: dict[str, float] = {}
    with process_pool(jobs_at_once) as pool:
        # distinct chemistries first, each computed once (the leader runs share the wild type's)
        distinct = distinct_chemistries([j[0] for j in todo])
        list(pool.map(_chemistry, distinct))
        log(f"report: {len(distinct)} chemistries ready after {time.perf_counter() - start:.0f} s")
        # the long runs first, so the pool is not left with one long run at the end
        todo.sort(key=lambda j: -j[0].duration)
        for name, parent, wall in pool.map(_run_one, todo):
            walls[f"{Path(parent).relative_to(runs)}/{name}".lstrip("./")] = wall
            log(f"report: {Path(parent).relative_to(runs) / name} done in {wall:.0f} s "
                f"({time.perf_counter() - start:.0f} s so far)")
    return {"total_s": time.perf_counter() - start, "runs_s": walls, "ran": len(todo), "reused": len(jobs) - len(todo)}


def load_summaries(runs: Path, hours: float | None = None, leader_hours: float | None = None
                   ) -> dict[str, dict[str, Any]]:
    """The summaries of the report's runs in ``runs``; a CaseError naming those missing when any
    of the twelve experiments has none (a report is made from runs, never from an empty folder)."""
    jobs = plan(runs, hours, leader_hours)
    missing = [f"{p.relative_to(runs) / c.name}".removeprefix("./") for c, p in jobs[:len(FIG4 + FIG5)]
               if not (p / c.name / "summary.json").is_file()]
    if missing:
        raise CaseError(f"--runs {runs}: no run of {', '.join(missing)} ({len(missing)} of {len(FIG4 + FIG5)} "
                        f"experiments missing); run llp report without --no-run to make them")
    out = {}
    for case, parent in jobs:
        key = case.name if parent == runs or case.name in FIG5 else f"{parent.name}/{case.name}"
        path = parent / case.name / "summary.json"
        if path.exists() or "/" not in key:          # the c4-reading runs may be missing (--no-run)
            out[key] = json.loads(path.read_text())
    for name in FIG4:
        out.setdefault(f"{DEFAULT_C4}/{name}", out[name])
    return out


def main(runs: Path, jobs_at_once: int, hours: float | None = None, docs: Path = DOCS,
         leader_hours: float | None = None, run: bool = True) -> Path:
    """Run what is missing (unless not ``run``) and write the report from the runs in ``runs``."""
    from llpmodel.coupling.figures import report as figures_report

    timing = (run_all(runs, jobs_at_once, hours, leader_hours) if run
              else {"total_s": 0.0, "runs_s": {}, "ran": 0, "reused": len(plan(runs, hours, leader_hours))})
    summaries = load_summaries(runs, hours, leader_hours)
    versions = json.loads((runs / "wt" / "versions.json").read_text())
    path = docs / "reproduction.md"
    with replaced_together(path, docs / "reproduction_fig4.png", docs / "reproduction_fig5.png") as (md, fig4, fig5):
        figures_report.fig4_png(fig4, summaries, PAPER)
        figures_report.fig5_png(fig5, summaries, FIG5, leader_hours)
        md.write_text(figures_report.markdown(summaries, PAPER, FIG4, FIG5, tuple(C4_READINGS), C4_HOURS, timing,
                                              hours, runs, versions, leader_hours))
    return path
