"""docs/robustness.md: the conclusions under every reading, the distances, the fidelity."""

from __future__ import annotations

import datetime
import json
import os
import platform
from pathlib import Path
from typing import Any

import numpy as np

from llpmodel.coupling.cases.sweepspec import Sweep, SweepRun
from llpmodel.coupling.figures.robustness import SHORT, Row, reading_name
from llpmodel.coupling.studies import conclusions as C
from llpmodel.coupling.studies.conclusions import CONCLUSIONS, Estimate, Verdict


def summary_path(sheet: Sweep, runs: Path, run: SweepRun, folders: dict[str, Path] | None = None) -> Path:
    """Where ``run``'s summary is: in its folder in ``folders`` where named there, else in the sheet's."""
    return (folders or {}).get(run.name, sheet.runs_folder(runs) / run.name) / "summary.json"


def _versions(runs: Path, sheet) -> dict[str, Any]:
    for run in sheet.runs:
        path = sheet.runs_folder(runs) / run.name / "versions.json"
        if path.exists():
            return json.loads(path.read_text())
    return {}


def _cell(v: Verdict) -> str:
    return f"**{v.word}**: {v.numbers}"


def _walls(runs: Path, sheets, folders: dict[str, Path] | None = None) -> list[float]:
    out = []
    for sheet in sheets:
        for run in sheet.runs:
            path = summary_path(sheet, runs, run, folders)
            if path.exists():
                out.append(float(json.loads(path.read_text()).get("wall_s", 0.0)))
    return out


def summary_lines(table: list[Row], stress_rows: list[tuple[str, Verdict]]) -> list[str]:
    """A plain account per conclusion: robust, hinging on some readings, or rescued by none."""
    lines = []
    default = table[0][2]
    for k, title in enumerate(CONCLUSIONS):
        other = [(reading_name(r), v[title]) for r, _, v in table[1:]]
        if k == 1:
            other += [(f"S1: {name}", v) for name, v in stress_rows]
        base = default[title].holds
        flip = [n for n, v in other if v.holds is not None and v.holds != base]
        undecided = [n for n, v in other if v.holds is None]
        shaky = [n for n, v in [("default", default[title]), *other] if not v.seed_robust]
        if base is None:
            text = "cannot be decided at the default (a run it needs failed)"
        elif base and not flip:
            text = "**robust**: holds under the default and under every other reading"
        elif base:
            text = f"holds under the default, but **hinges on** {', '.join(flip)}: it fails there"
        elif flip:
            text = f"fails under the default; **holds only under** {', '.join(flip)}"
        else:
            text = "**fails under every reading**: no reading rescues it"
        if undecided:
            text += f" (not decidable under {', '.join(undecided)}: runs failed)"
        if shaky:
            text += f"; the verdict is not the same at every seed under {', '.join(shaky)}"
        lines.append(f"- **{title}**: {text}.")
    return lines


def markdown(table: list[Row], stress_rows: list[tuple[str, Verdict]], full: dict[str, Estimate] | None,
             sheets: dict[str, Any], full_sheet, runs: Path, wall_s: float | None,
             turns: list[dict[str, bool]] | None = None, folders: dict[str, Path] | None = None) -> str:
    """The page; ``wall_s``: this call's wall time (None: it ran nothing); ``folders``: where each
    full-fidelity day was read from (robustness.full_folders)."""
    default_sheet = sheets["default"]
    versions = _versions(runs, default_sheet)
    hours = default_sheet.hours
    seeds = sorted({r.seed for r in default_sheet.runs})
    today = datetime.date.today().isoformat()
    titles = list(CONCLUSIONS)
    out = [
        "# Robustness map: which of the paper's conclusions survive its ambiguities",
        "",
        f"Made by `llp robustness` on {today} ({platform.machine()}), from the sweep files of "
        "`cases/sweeps/robustness/` (one per ledger entry, docs/interpretation.md), at git commit "
        f"`{versions.get('git_commit')}` (physics code `{versions.get('physics_code')}`). Each reading is varied "
        "alone against the ledger's default; no reading was chosen or tuned per case.",
        "",
        "## How the conclusions are tested",
        "",
        "The paper's words, read into criteria fixed before any run of this map (coupling/studies/conclusions.py):",
        "",
        f"1. *wt and dkk1 migrate far more than apc and SU5402*: min(wt, dkk1) >= {C.FAR:g} x max(apc, SU5402).",
        "2. *coordinated migration coincides with low mean stress*: max(stress of wt, dkk1) < min(stress of apc, "
        "SU5402), the S1 default reading (area-mean von Mises over the LLP, run mean).",
        f"3. *leader rows*: r18 alone beyond max(apc, SU5402) and below {C.MUCH:g} x wt; every added row adds "
        f"distance; r14-r18 within {C.CLOSE:.0%} of wt.",
        f"4. *reversed polarity as efficient as normal*: each reversed / normal ratio (1, 2, 3, 5 leader rows) "
        f"within 1 ± {C.SAME:g}.",
        f"5. *wt polarises about 2 h after the start, dkk1 about 1 h later*: wt within 2 ± {C.POLARITY_H:g} h, dkk1 "
        f"{1:g} ± {C.POLARITY_H:g} h after wt.",
        "",
        f"**Fidelity.** Every reading's runs are at one screening fidelity: {_fidelity(default_sheet)}, "
        f"{hours:g} simulated hours; the day's distance is the distance reached plus the last hour's mean speed "
        "over the hours left, and each mean stress alike. Its error against full-fidelity days at the default "
        "reading is measured below. "
        f"Seeds of the uncoordinated cells: {', '.join(map(str, seeds))} in the default sheet; "
        "a verdict marked *(not at every seed)* changes between the extremes of the seeds' distances.",
        "",
        "## The map",
        "",
        "| reading | " + " | ".join(titles) + " |",
        "|---|" + "---|" * len(titles),
    ]
    rows = [(reading_name(r), [v[t] for t in titles]) for r, _, v in table]
    rows += [(f"S1: {name} (run mean)", [None, v, None, None, None]) for name, v in stress_rows]
    marks = [[turns[i][t] for t in titles] if turns else [False] * len(titles) for i in range(len(table))]
    marks += [[False] * len(titles)] * len(stress_rows)
    for (name, verdicts), mark in zip(rows, marks):
        out.append(f"| {name} | " + " | ".join("as the default" if v is None else v.word + (" †" if m else "")
                                               for v, m in zip(verdicts, mark)) + " |")
    out += ["", "†: the verdict turns once every experiment's distance and stress are corrected by the "
            "screening's own error at the default reading (the fidelity section below)." if full is not None else
            "The screening's error is not corrected for here: no full-fidelity day has been run yet.",
            "", "## Summary", "", *summary_lines(table, stress_rows), "",
            "## The deciding numbers", "",
            "Per reading, each conclusion's verdict and the numbers behind it (day distances in µm, mean "
            "stresses in Pa, polarity times in h).", ""]
    for name, verdicts in rows:
        out += [f"**{name}**", ""]
        out += [f"- {t}: {_cell(v)}" for t, v in zip(titles, verdicts) if v is not None]
        out.append("")
    out += [
            "## The distance of every experiment under every reading", "",
            "![distance under every reading](robustness.png)", "",
            "| reading | " + " | ".join(SHORT[x] for x in table[0][1]) + " |",
            "|---|" + "---|" * len(table[0][1])]
    for reading, e, _ in table:
        out.append(f"| {reading_name(reading)} | " + " | ".join(_distance(e[x]) for x in table[0][1]) + " |")
    out += ["", "Day distances in µm (the seeds' range in brackets where there are several); n/a: the runs "
            "failed, with where they stopped:", ""]
    for reading, e, _ in table:
        for x, est in e.items():
            if est.failed and (reading.sheet == "default" or est is not table[0][1].get(x)):
                out.append(f"- {reading_name(reading)}, {x}: {est.failed}")
    notes = [f"- **{sheet.ledger or name}** ({name}.toml): {sheet.note}" for name, sheet in sheets.items() if sheet.note]
    if notes:
        out += ["", "## Notes on the readings", "", *notes]
    out += ["", "## The screening fidelity against full-fidelity days (default reading)", ""]
    out += _fidelity_section(table[0][1], full, full_sheet, borrowed(full_sheet, runs, folders))
    out += ["", "## Cost", "", *cost_lines(runs, sheets, full_sheet, wall_s, folders), ""]
    return "\n".join(out) + "\n"


def borrowed(full_sheet, runs: Path, folders: dict[str, Path] | None) -> list[Path]:
    """The full-fidelity days read from outside the map's own folder (the report's runs)."""
    own = full_sheet.runs_folder(runs)
    return [f for f in (folders or {}).values() if f.parent != own]


def cost_lines(runs: Path, sheets: dict[str, Any], full_sheet, wall_s: float | None,
               folders: dict[str, Path] | None = None) -> list[str]:
    """The runs' measured wall times and the map's projected wall time on N workers.

    Each run is one task (a screening run on one thread); the sheets run one after another, so on N workers a sheet
    takes about max(its runs' total / N, its longest run) (the chemistries, computed once per
    distinct chemistry before a sheet's runs, are left out)."""
    groups = [(name, _walls(runs, [sheet])) for name, sheet in sheets.items()]
    if full_sheet is not None:
        groups.append((full_sheet.name, _walls(runs, [full_sheet], folders)))
    walls = [w for _, ws in groups for w in ws]
    if not walls:
        return ["No run of the map has been made yet."]
    lent = len(borrowed(full_sheet, runs, folders)) if full_sheet is not None else 0
    where = (f"; {lent} of the full-fidelity days are the report's runs, their wall times as `llp report` measured "
             "them" if lent else "")
    out = [f"{len(walls)} runs made, {sum(walls) / 3600:.2f} h of run wall time in all (a screening run on one "
           f"thread, a full-fidelity day on the cases' {_threads(full_sheet)}; on this machine, {os.cpu_count()} "
           f"cores, two runs at a time{where}). "
           + ("This call ran nothing: the page is written from the runs on disk." if wall_s is None else
              f"This command's own wall time: {wall_s / 60:.0f} min (runs reused from an earlier call cost "
              "nothing here)."), "",
           "| sheet | runs | mean wall a run (s) | longest (s) | total wall (h) |", "|---|---|---|---|---|"]
    out += [f"| {name} | {len(ws)} | {np.mean(ws):.0f} | {max(ws):.0f} | {sum(ws) / 3600:.2f} |"
            for name, ws in groups if ws]
    # a sheet not run yet is priced at the mean screening run, scaled by its simulated hours
    every = [*sheets.values(), *([full_sheet] if full_sheet is not None else [])]
    screening = [w for name, ws in groups if name != getattr(full_sheet, "name", None) for w in ws]
    hours = sheets["default"].hours
    cost = []
    for sheet, (_, ws) in zip(every, groups):
        each = np.mean(ws) if ws else np.mean(screening or walls) * sheet.hours / hours
        cost.append((len(sheet.runs) * each, max(ws) if ws else each))
    total = sum(c for c, _ in cost)
    priced = (" (sheets not run yet priced at the mean screening run, scaled by their simulated hours: an "
              "underestimate for full-fidelity days, at a finer mesh and step)"
              if any(not ws for _, ws in groups) else ", every sheet as measured")
    out += ["", f"The whole map, {sum(len(s.runs) for s in every)} runs, costs about {total / 3600:.1f} h of run wall time"
            f"{priced}. Its projected wall time on N workers, the sheets one after another, each about max(its total / N, "
            "its longest run):", "",
            "| workers | " + " | ".join(str(n) for n in (2, 8, 32, 128)) + " |", "|---|---|---|---|---|",
            "| hours | " + " | ".join(f"{sum(max(c / n, m) for c, m in cost) / 3600:.2f}" for n in (2, 8, 32, 128))
            + " |"]
    return out


def _threads(full_sheet) -> str:
    """The solver threads of the full-fidelity days ("2 threads"; "own threads" where they differ)."""
    threads = {r.case.mech.threads for r in full_sheet.runs} if full_sheet is not None else set()
    return f"{threads.pop()} threads" if len(threads) == 1 else "own threads"


def _fidelity(sheet) -> str:
    return ", ".join(f"{k} = {v}" for k, v in sheet.fixed.items()) or "the cases' own fidelity"


def _distance(e: Estimate) -> str:
    if e.distance is None:
        return "n/a"
    lo, hi = e.distance_range
    return f"{e.distance:.0f}" + (f" [{lo:.0f}-{hi:.0f}]" if e.seeds > 1 and hi > lo else "")


def _fidelity_section(screen: dict[str, Estimate], full: dict[str, Estimate] | None, full_sheet,
                      borrowed: tuple[Path, ...] | list[Path] = ()) -> list[str]:
    if full is None:
        return ["No full-fidelity day has been run yet (`llp robustness` without `--no-full` runs them, "
                "about an hour of both cores): the screening's error is not measured here."]
    out = []
    if borrowed:
        parents = sorted({str(f.parent) for f in borrowed})
        out += [f"{len(borrowed)} of the {len(full_sheet.runs)} full-fidelity days are the reproduction report's own "
                f"runs (`llp report`, in {', '.join(f'`{p}`' for p in parents)}: "
                f"{', '.join(f.name for f in borrowed)}), read from there rather than made again: each has the "
                f"configuration of `{full_sheet.source.name}`'s run but for its name and output (snapshots), and "
                "the same physics code, so the same numbers bit for bit (tests/test_output_only.py).", ""]
    out += ["| experiment | full day (µm) | screening (µm) | difference | S1 stress, full (Pa) | screening (Pa) "
           "| difference |", "|---|---|---|---|---|---|---|"]
    errors = []
    for x, f in full.items():
        s = screen.get(x)
        if f.distance is None or s is None or s.distance is None:
            out.append(f"| {x} | {_distance(f)} | {'n/a' if s is None else _distance(s)} | | | | |")
            continue
        dd, ds = s.distance / f.distance - 1, s.stress / f.stress - 1
        errors.append(dd)
        out.append(f"| {x} | {f.distance:.0f} | {s.distance:.0f} | {dd:+.1%} | {f.stress:.0f} | {s.stress:.0f} "
                   f"| {ds:+.1%} |")
    both = [(t, CONCLUSIONS[t](full), CONCLUSIONS[t](screen)) for t in CONCLUSIONS]
    same = all(a.holds == b.holds for _, a, b in both)
    out += ["", f"Distance error of the screening: {min(errors):+.1%} to {max(errors):+.1%} "
            f"(mean {np.mean(errors):+.1%}) over {len(errors)} experiments." if errors else "",
            "", "| conclusion | full fidelity | screening |", "|---|---|---|"]
    out += [f"| {t} | {_cell(a)} | {_cell(b)} |" for t, a, b in both]
    out += ["", "The verdicts " + ("**agree** at the two fidelities." if same else
                                   "**differ** between the two fidelities: see the rows above.")]
    return out

