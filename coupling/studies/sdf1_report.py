"""``llp report --sdf1``: the self-generated SDF-1 gradient, two-way coupled (docs/sdf1.md).

Runs (or reuses) the cases of ``cases/sdf1`` into ``RUNS/sdf1`` and, for
each, the same case without SDF-1 from the report's own runs in ``RUNS``
(:data:`WITHOUT`; ``llp report`` makes them, this command makes what is
missing); then writes ``docs/sdf1.md`` and its figures from the runs.
"""

from __future__ import annotations

import json
import platform
import time
from datetime import date
from pathlib import Path
from typing import Any

import numpy as np

from llpmodel.coupling import DOCS
from llpmodel.coupling.cases.case import CaseError
from llpmodel.coupling.cases.runcase import CASES_DIR, RunCase, load_run_case
from llpmodel.coupling.cases.sdf1case import SDF1Config
from llpmodel.coupling.figures import sdf1 as figures_sdf1
from llpmodel.coupling.run.output import complete_run, replaced_together
from llpmodel.coupling.run.sdf1gradient import FORMED, Series, row_means
from llpmodel.coupling.run.threads import environment
from llpmodel.coupling.studies import conclusions
from llpmodel.coupling.studies.pool import process_pool
from llpmodel.coupling.studies.report import _chemistry, _run_one, distinct_chemistries

#: the SDF-1 cases, in the page's order
CASES = ("wt", "cxcr7b", "cxcl12a", "apc", "su5402", "dkk1", "reversed_r1_r5")
#: each SDF-1 case's counterpart without SDF-1 (cases/run)
WITHOUT = {"wt": "wt", "cxcr7b": "wt", "cxcl12a": "wt", "apc": "apc", "su5402": "su5402", "dkk1": "dkk1",
           "reversed_r1_r5": "reversed_r1_r5"}
#: the counterparts of Fig. 5 read beside the leaders SDF-1 chooses
FIG5_FRONT = "leaders_front"


def plan(runs: Path, hours: float | None = None) -> list[tuple[RunCase, Path]]:
    """Every (case, parent folder) the page needs."""
    jobs = [(load_run_case(CASES_DIR / "sdf1" / f"{n}.toml").with_overrides(hours=hours), runs / "sdf1")
            for n in CASES]
    for name in sorted(set(WITHOUT.values()) | {FIG5_FRONT}):
        jobs.append((load_run_case(CASES_DIR / "run" / f"{name}.toml").with_overrides(hours=hours), runs))
    return jobs


def run_all(runs: Path, jobs_at_once: int, hours: float | None = None, log=print) -> dict[str, Any]:
    jobs = plan(runs, hours)
    todo = [j for j in jobs if not complete_run(*j)]
    log(f"report --sdf1: {len(jobs) - len(todo)} of {len(jobs)} runs reusable, {len(todo)} to run")
    environment()
    start = time.perf_counter()
    with process_pool(jobs_at_once) as pool:
        list(pool.map(_chemistry, distinct_chemistries([j[0] for j in todo])))
        todo.sort(key=lambda j: -j[0].duration)
        for name, parent, wall in pool.map(_run_one, todo):
            log(f"report --sdf1: {Path(parent).name}/{name} done in {wall:.0f} s")
    return {"total_s": time.perf_counter() - start, "ran": len(todo)}


def _summary(parent: Path, name: str) -> dict[str, Any]:
    path = parent / name / "summary.json"
    if not path.is_file():
        raise CaseError(f"--runs {parent}: no run of {name}; run llp report --sdf1 without --no-run to make it")
    return json.loads(path.read_text())


def _distance(summary: dict[str, Any]) -> float | None:
    return summary["bow_displacement_um"] if summary.get("status") == "complete" else None


def _um(value: float | None) -> str:
    return "failed" if value is None else f"{value:.0f}"


def _ratio(value: float | None) -> str:
    return "none (no S)" if value is None else f"{value:.2f}"


def _listed(what: str, versions: list[dict[str, Any]], key: str, width: int = 16) -> str:
    """The distinct values of ``key`` over the runs' versions.json (their first ``width`` characters), in
    backticks: runs may be reused from earlier calls, made at other commits of the same physics code."""
    values = sorted({str(v.get(key))[:width] for v in versions})
    noun = f"{what}s " if len(values) > 1 and what else f"{what} " if what else ""
    return noun + ", ".join(f"`{v}`" for v in values)


def _quotient(a: float | None, b: float | None) -> str:
    return "n/a" if a is None or not b else f"{a / b:.2f}"


def _estimate(summary: dict[str, Any]) -> conclusions.Estimate:
    """A full day read as the robustness map reads one (one seed; stress: ledger S1's default reading)."""
    stress = summary.get("stress_readings", {}).get("von_mises_llp", {}).get("run_mean_pa")
    done = summary.get("status") == "complete"
    return conclusions.Estimate(_distance(summary), None, stress if done else None,
                                summary.get("polarity", {}).get("time_h"), 1)


def _verdict(v: conclusions.Verdict) -> str:
    return {True: "holds", False: "fails", None: "not decidable"}[v.holds] + f" ({v.numbers})"


def _rows(rows: list[int]) -> str:
    if not rows:
        return "none"
    spans, start = [], rows[0]
    for a, b in zip(rows, rows[1:] + [None]):
        if b != a + 1:
            spans.append(f"r{start}" if start == a else f"r{start}-r{a}")
            start = b
    return ", ".join(spans)


def main(runs: Path, jobs_at_once: int, hours: float | None = None, docs: Path = DOCS, run: bool = True) -> Path:
    """Run what is missing (unless not ``run``) and write docs/sdf1.md from the runs."""
    timing = run_all(runs, jobs_at_once, hours) if run else {"total_s": 0.0, "ran": 0}
    jobs = plan(runs, hours)
    wt = next(case for case, parent in jobs if case.name == "wt" and parent == runs / "sdf1")
    layout = wt.mech.geometry.layout()
    with_s = {n: _summary(runs / "sdf1", n) for n in CASES}
    without = {n: _summary(runs, WITHOUT[n]) for n in CASES}
    front = _summary(runs, FIG5_FRONT)
    series = {}
    for n in CASES:
        s = Series.load(runs / "sdf1" / n / "sdf1.npz")
        areas = np.ones(layout.n_cells)       # row means of the page: cells alike (the runs' own use areas)
        series[n] = {"t_s": s.t_s, "x_axis": s.x_axis, "S_axis": s.S_axis,
                     "s_rows": row_means(s.s_cells, layout, areas), "S_rows": row_means(s.S_cells, layout, areas)}
    versions = [json.loads((parent / case.name / "versions.json").read_text()) for case, parent in jobs]
    path = docs / "sdf1.md"
    names = ("sdf1_kymographs.png", "sdf1_profiles.png", "sdf1_distances.png")
    with replaced_together(path, *(docs / n for n in names)) as (md, kymo, prof, dist):
        figures_sdf1.kymographs_png(kymo, series, layout.row_x, layout.L)
        figures_sdf1.profiles_png(prof, series, layout.row_x)
        figures_sdf1.distances_png(dist, {n: _distance(with_s[n]) for n in CASES},
                                   {n: _distance(without[n]) for n in CASES})
        md.write_text(markdown(with_s, without, front, runs, versions, timing, hours, layout.n_rows, wt.sdf1,
                               float(series["wt"]["s_rows"][-1].max())))
    return path


def markdown(with_s: dict[str, dict[str, Any]], without: dict[str, dict[str, Any]], front: dict[str, Any],
             runs: Path, versions: list[dict[str, Any]], timing: dict[str, Any], hours: float | None,
             n_rows: int, sdf1: SDF1Config, wt_top: float) -> str:
    """The page; ``sdf1``: the wild type's reading of S, ``wt_top``: its highest row-mean signal s at the end."""
    day = hours or 24.0
    g = {n: s["sdf1"] for n, s in with_s.items()}
    wt = g["wt"]
    out = [
        "# Beyond the paper: the self-generated SDF-1 gradient, two-way coupled", "",
        f"Made by `llp report --sdf1 --runs {runs}` on {date.today().isoformat()} ({platform.machine()}) from the "
        f"runs in `{runs}/sdf1` and, without SDF-1, in `{runs}`, made at git {_listed('commit', versions, 'git_commit', 7)} "
        f"(physics code {_listed('', versions, 'physics_code')}). Every run is a full-fidelity coupled day"
        + ("" if hours is None else f" shortened to {hours:g} h") + ". Nothing here is the paper's model: the fifth "
        "species is this project's (docs/model.md Sec. 8, ledger D1-D6); the four-species runs are unchanged by it. "
        "How these numbers depend on the stripe's margin and grid, its coefficients and the readings is measured in "
        "ledger D2-D5 (docs/interpretation.md): read it beside them.", "",
        "## The question", "",
        "The paper ends (Sec. 3.3, 4) with its own open question: polarity alone cannot say which cells lead, and "
        "it names SDF-1 (Cxcl12a) as the candidate further signal. Experiments since: the primordium migrates over a "
        "stripe of cells that make Cxcl12a uniformly and makes its own gradient, Cxcr7b in the trailing cells "
        "taking the chemokine up and Cxcr4b in the leading cells sensing it (Dona et al. 2013; Venkiteswaran et al. "
        "2013: a linear signalling gradient across the primordium, initiated at the rear, equilibrating within about "
        "200 minutes and operating near steady state; without cxcr7b it flattens and migration fails). Here S is "
        "solved on the stripe under the LLP in its frame, moved past it at the LLP's own velocity from the "
        "mechanics, taken up by the cells' c7 and c4 from the chemistry, and read back by the cells as "
        "s = c4 S: in Eq. 31 in place of c4, and to choose the leaders (reading `"
        f"{sdf1.reading}`, threshold s >= {sdf1.threshold}).", "",
        "## The gradient", "",
        "At the day's end; front and rear as in Eq. 14 (the front rows r14-r18); linearity: R² of the straight line "
        f"through the rows' mean S, and through their mean signal s; formed: the first time after which the rows' S stays within {FORMED:.0%} of its "
        "whole change of its final value.", "",
        "| case | S front/rear | s front/rear | S in the front | S linear (R²) | s linear (R²) | slope of S (per 100 µm) "
        "| formed after (h) | LLP velocity at the end (µm/h) |",
        "|---|---|---|---|---|---|---|---|---|"]
    for n, x in g.items():
        r2, r2_s = ("n/a" if v is None else f"{v:.3f}" for v in (x["linearity_r2"], x["linearity_r2_s"]))
        out.append(f"| {n} | {_ratio(x['front_rear_S'])} | {_ratio(x['front_rear_s'])} | {x['S_front']:.2f} | {r2} | {r2_s} "
                   f"| {x['slope_per_100um']:+.3f} | {x['formation_h']:.1f} | {x['velocity_um_per_h']:.1f} |")
    linear = wt["linearity_r2"] is not None and wt["linearity_r2"] >= 0.9
    out += ["", "![kymographs](sdf1_kymographs.png)", "", "![profiles](sdf1_profiles.png)", "",
            "Against the experiments' statements, in the wild type with SDF-1: "
            f"the gradient runs {'from high at the front to low at the rear' if (wt['front_rear_S'] or 0) > 1 else 'not from high at the front to low at the rear'} "
            f"(S front/rear {_ratio(wt['front_rear_S'])}, signal {_ratio(wt['front_rear_s'])}); it is "
            f"{'close to linear' if linear else 'not linear'} across the primordium (R² {wt['linearity_r2'] if wt['linearity_r2'] is None else round(wt['linearity_r2'], 3)}); "
            f"it forms in {wt['formation_h']:.1f} h ({wt['formation_h'] * 60:.0f} min; the experiments: about 200 min). "
            "The formation time follows mostly from the uptake rate k7, which the ledger (D2) sets from that "
            "200-minute statement's order of magnitude: it is an input here, not a prediction; the ratio, the "
            "linearity and the leaders are outputs.", "",
            f"With cxcr7b lost (k7 = 0) the front/rear ratio of S is {_ratio(g['cxcr7b']['front_rear_S'])} against the "
            f"wild type's {_ratio(wt['front_rear_S'])}; with cxcl12a lost there is no S at all (signal {g['cxcl12a']['S_front']:.2f} "
            "in the front).", "",
            f"## The day's distance, with and without SDF-1 ({day:g} h)", "",
            "| case | without SDF-1 (µm) | with SDF-1 (µm) | ratio | rows with s at the threshold at the end | run (min) with / without |",
            "|---|---|---|---|---|---|"]
    for n in with_s:
        a, b = _distance(without[n]), _distance(with_s[n])
        out.append(f"| {n} (without: `{WITHOUT[n]}`) | {_um(a)} | {_um(b)} | {_quotient(b, a)} | {_rows(g[n]['rows_at_threshold'])} "
                   f"| {with_s[n]['wall_s'] / 60:.1f} / {without[n]['wall_s'] / 60:.1f} |")
    out += ["", "![distances](sdf1_distances.png)", ""]
    out += _fig5(with_s, without, front, g, n_rows, sdf1.threshold, wt_top)
    out += ["", "## Cost", "",
            f"This call ran {timing['ran']} runs in {timing['total_s'] / 60:.1f} min. The runs' own wall times (the "
            "table's last column) are no cost measure: a run may come from an earlier call, made beside other work "
            "on the same cores. What a day with SDF-1 costs beside the same day without it is measured on an idle "
            "machine by `python benchmarks/sdf1_cost.py` (docs/benchmarks.md).", ""]
    return "\n".join(out)


def _fig5(with_s, without, front, g, n_rows: int, threshold: float, wt_top: float) -> list[str]:
    """What SDF-1 changes of Fig. 5's conclusions (docs/robustness.md: 1, 2, 5 by the map's own criteria; 3, 4
    in words, since SDF-1 chooses the leader rows those two compare)."""
    wt_rows = g["wt"]["rows_at_threshold"]
    rev_s, rev = _distance(with_s["reversed_r1_r5"]), _distance(without["reversed_r1_r5"])
    lead_front = _distance(front)
    pairs = {label: {n: _estimate(runs[n]) for n in ("wt", "dkk1", "apc", "su5402")}
             for label, runs in (("with", with_s), ("without", without))}
    tests = ((1, "wt and dkk1 migrate far more than apc and SU5402", conclusions.migration_order),
             (2, "coordinated migration coincides with low mean stress", conclusions.stress_order),
             (5, "wt polarises about 2 h after the start, dkk1 about 1 h later", conclusions.polarity_times))
    out = ["## Which rows lead, and what it changes of Fig. 5", "",
           "The paper's conclusions as the robustness map tests them (docs/robustness.md, the same criteria), "
           "with SDF-1 and without it (the table's runs, one seed):", ""]
    for k, words, test in tests:
        with_v, without_v = test(pairs["with"]), test(pairs["without"])
        change = ("SDF-1 changes the verdict" if with_v.holds != without_v.holds else "the same verdict")
        out.append(f"- Conclusion {k} ({words}): with SDF-1 {_verdict(with_v)}; without {_verdict(without_v)}: "
                   f"{change}.")
    chosen = (f"In the wild type with SDF-1 the rows whose signal reaches the threshold at the end are "
              f"{_rows(wt_rows)} ({len(wt_rows)} of {n_rows} rows); the wave starts at the row of highest signal. "
              "The paper had to choose its leaders by hand (Fig. 5: r18, r17-r18, r16-r18, r14-r18); here they "
              "follow from the gradient." if wt_rows else
              f"In the wild type with SDF-1 no row's signal reaches the threshold ({threshold:g}): the "
              f"highest row mean at the end is {wt_top:.2f}. No cell coordinates and the LLP only drifts: the "
              "gradient chooses no leader, where the paper had to choose its leaders by hand (Fig. 5: r18, r17-r18, "
              "r16-r18, r14-r18).")
    out += ["", chosen, "",
           f"- Conclusion 3 (leader rows): the paper's front rows r14-r18 alone go {_um(lead_front)} µm in the day; "
           f"the wild type {'whose leaders SDF-1 chooses' if wt_rows else 'with SDF-1, which has no leader,'} goes "
           f"{_um(_distance(with_s['wt']))} µm. The map's test "
           "(r18 alone, then each added row) asks of rows chosen by hand; with SDF-1 the gradient chooses them"
           + ("." if wt_rows else ", here none."),
           f"- Conclusion 4 (reversed polarity gives the same): with SDF-1 the reversed case's rows r1-r5 coordinate "
           f"only where their signal reaches the threshold, and the wave starts at the row of highest signal: it "
           f"goes {_um(rev_s)} µm against {_um(rev)} µm without SDF-1; reversed / normal is "
           f"{_quotient(rev_s, _distance(with_s['wt']))} with SDF-1 (against the wild type with SDF-1) and "
           f"{_quotient(rev, lead_front)} without (r1-r5 reversed against r14-r18; the map needs 1 ± "
           f"{conclusions.SAME:g}). "
           + ("A gradient made by the LLP itself leaves no room for a reversed polarity: the stern's rows are "
              "the ones that take the chemokine up, so they never lead."
              if not set(range(1, 6)) & set(g["reversed_r1_r5"]["rows_at_threshold"]) else
              "Some of the stern's rows reach the threshold, so a reversed polarity is not excluded here.")
           + ("" if wt_rows or g["reversed_r1_r5"]["rows_at_threshold"] else
              " Neither the wild type nor the reversed case has a row at the threshold: both only drift, so their "
              "ratio compares two drifts, not two polarities, and does not test the conclusion.")]
    return out
