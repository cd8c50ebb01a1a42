"""docs/sdf1.md from synthetic runs (coupling/studies/sdf1_report.py): its tables follow the runs' numbers,
its plain sentences follow its verdicts, and nothing is written when a run is missing."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from llpmodel.coupling.cases.case import CaseError
from llpmodel.coupling.cases.runcase import CASES_DIR, load_run_case
from llpmodel.coupling.run.sdf1gradient import Series, gradient
from llpmodel.coupling.studies import sdf1_report

LAYOUT = load_run_case(CASES_DIR / "sdf1" / "wt.toml").mech.geometry.layout()


def _series(S_rows: np.ndarray, c4: np.ndarray) -> Series:
    n = len(S_rows)
    S_cells = S_rows[:, LAYOUT.rows - 1]
    x = np.linspace(-200.0, 200.0, 9)
    return Series(np.arange(n) * 600.0, np.tile([0.01, 0.0], (n, 1)), x, np.ones((n, len(x))), S_cells,
                  c4 * S_cells)


def _write(folder: Path, distance: float, series: Series | None = None, stress: float = 300.0) -> None:
    folder.mkdir(parents=True)
    # a run with SDF-1 took 10 min, one without 20
    summary = {"status": "complete", "bow_displacement_um": distance, "wall_s": 600.0 if series else 1200.0,
               "stress_readings": {"von_mises_llp": {"run_mean_pa": stress}}, "polarity": {"time_h": 2.0}}
    if series is not None:
        summary["sdf1"] = gradient(series, LAYOUT, np.ones(LAYOUT.n_cells), 0.5)
        series.save(folder / "sdf1.npz")
    (folder / "summary.json").write_text(json.dumps(summary))
    (folder / "versions.json").write_text(json.dumps({"git_commit": "abcdef0123456789", "physics_code": "def"}))


def _runs(tmp_path: Path, rear_rows_lead: bool) -> Path:
    """Every run the page reads: S rising linearly to the bow (the rear's rows at the threshold or not)."""
    runs = tmp_path / "runs"
    x = LAYOUT.row_x
    S = 0.2 + 0.8 * (x - x.min()) / (x.max() - x.min())
    c4 = np.ones(LAYOUT.n_cells)
    for k, name in enumerate(sdf1_report.CASES):
        rows = np.full_like(S, 0.9) if rear_rows_lead and name == "reversed_r1_r5" else S
        rows = 0.0 * rows if name == "cxcl12a" else rows           # no supply: no S
        # with SDF-1 the uncoordinated apc and SU5402 stressed more than the others: conclusion 2 holds
        _write(runs / "sdf1" / name, 100.0 * (k + 1), _series(np.stack([np.ones_like(S), rows, rows]), c4),
               stress=400.0 if name in ("apc", "su5402") else 200.0)
    for name in {*sdf1_report.WITHOUT.values(), sdf1_report.FIG5_FRONT}:
        _write(runs / name, 1000.0)
    return runs


def test_the_page_reports_the_runs_numbers_and_the_fig5_verdict_they_give(tmp_path) -> None:
    docs = tmp_path / "docs"
    docs.mkdir()
    md = sdf1_report.main(_runs(tmp_path, rear_rows_lead=False), 1, docs=docs, run=False).read_text()
    assert "the gradient chooses them." in md and "both only drift" not in md
    wt = next(line for line in md.splitlines() if line.startswith("| wt |"))
    # a linear profile: R² 1; S from 0.2 at the stern to 1 at the bow
    assert "| 1.000 | 1.000 |" in wt and "| 0.0 |" not in wt
    g = json.loads((tmp_path / "runs" / "sdf1" / "wt" / "summary.json").read_text())["sdf1"]
    assert wt.startswith(f"| wt | {g['front_rear_S']:.2f} | {g['front_rear_s']:.2f} | ")
    assert next(line for line in md.splitlines() if line.startswith("| cxcl12a |")).startswith(
        "| cxcl12a | none (no S) | none (no S) | 0.00 |")
    assert "close to linear" in md and "from high at the front to low at the rear" in md
    assert "| wt (without: `wt`) | 1000 | 100 | 0.10 |" in md
    assert "| apc (without: `apc`) | 1000 | 400 | 0.40 |" in md
    assert "leaves no room for a reversed polarity" in md
    # the map's criteria on these numbers: wt 100, dkk1 600 against apc 400, SU5402 500 µm with SDF-1
    assert "Conclusion 1 (wt and dkk1 migrate far more than apc and SU5402): with SDF-1 fails (wt 100" in md
    assert ("Conclusion 2 (coordinated migration coincides with low mean stress): with SDF-1 holds (wt 200, dkk1 200 "
            "against apc 400, SU5402 400 Pa); without fails") in md and "SDF-1 changes the verdict" in md
    assert "with SDF-1 fails (wt 2.00 h, dkk1 2.00 h); without fails (wt 2.00 h, dkk1 2.00 h): the same verdict" in md
    assert "reversed / normal is 7.00 with SDF-1" in md and "and 1.00 without" in md
    assert {p.name for p in docs.iterdir()} == {"sdf1.md", "sdf1_kymographs.png", "sdf1_profiles.png",
                                                 "sdf1_distances.png"}


def test_a_stern_that_reaches_the_threshold_keeps_the_reversed_polarity_open(tmp_path) -> None:
    docs = tmp_path / "docs"
    docs.mkdir()
    md = sdf1_report.main(_runs(tmp_path, rear_rows_lead=True), 1, docs=docs, run=False).read_text()
    assert "a reversed polarity is not excluded here" in md


def test_a_missing_run_is_one_line_and_no_page(tmp_path) -> None:
    runs = _runs(tmp_path, rear_rows_lead=False)
    (runs / "sdf1" / "dkk1" / "summary.json").unlink()
    docs = tmp_path / "docs"
    docs.mkdir()
    with pytest.raises(CaseError, match="no run of dkk1"):
        sdf1_report.main(runs, 1, docs=docs, run=False)
    assert list(docs.iterdir()) == []


def test_the_plan_is_every_sdf1_case_beside_its_counterparts_at_the_hours_asked(tmp_path) -> None:
    jobs = sdf1_report.plan(tmp_path, hours=3.0)
    with_s = sorted(c.name for c, parent in jobs if parent == tmp_path / "sdf1")
    without = sorted(c.name for c, parent in jobs if parent == tmp_path)
    assert with_s == sorted(sdf1_report.CASES)
    assert without == sorted({*sdf1_report.WITHOUT.values(), sdf1_report.FIG5_FRONT})
    assert len(jobs) == len(with_s) + len(without)
    assert {c.duration for c, _ in jobs} == {3.0 * 3600.0}
    assert all(c.sdf1 is not None for c, parent in jobs if parent == tmp_path / "sdf1")
    assert all(c.sdf1 is None for c, parent in jobs if parent == tmp_path)


def test_run_all_makes_only_what_is_missing_longest_first_after_their_chemistries(tmp_path, monkeypatch) -> None:
    """The runs themselves stand in: which are made, in which order, and the one line it logs."""
    from concurrent.futures import ThreadPoolExecutor

    jobs = sdf1_report.plan(tmp_path)
    hours = {"wt": 2.0, "apc": 4.0, "dkk1": 1.0}           # the runs not yet made, of different lengths
    jobs = [(c.with_overrides(hours=hours.get(c.name, 24.0)), p) for c, p in jobs]
    missing = {(c.name, p) for c, p in jobs if c.name in hours and p == tmp_path}
    monkeypatch.setattr(sdf1_report, "plan", lambda runs, h: jobs)
    monkeypatch.setattr(sdf1_report, "complete_run", lambda case, parent: (case.name, parent) not in missing)
    monkeypatch.setattr(sdf1_report, "process_pool", lambda workers: ThreadPoolExecutor(max_workers=1))
    monkeypatch.setattr(sdf1_report, "environment", lambda: None)
    events = []
    monkeypatch.setattr(sdf1_report, "_chemistry", lambda case: events.append(("chem", case.chem.name)))
    monkeypatch.setattr(sdf1_report, "_run_one",
                        lambda job: events.append(("run", job[0].name)) or (job[0].name, job[1], 1.0))
    lines = []
    timing = sdf1_report.run_all(tmp_path, 2, log=lines.append)
    assert sorted(events[:3]) == [("chem", "apc"), ("chem", "dkk1"), ("chem", "wt")]
    assert events[3:] == [("run", "apc"), ("run", "wt"), ("run", "dkk1")]
    assert lines[0] == f"report --sdf1: {len(jobs) - 3} of {len(jobs)} runs reusable, 3 to run"
    assert timing["ran"] == 3 and 0.0 <= timing["total_s"] < 60.0


def test_the_page_lists_each_commit_once_and_says_n_a_for_a_ratio_it_cannot_form() -> None:
    one = [{"git_commit": "a" * 40}] * 3
    two = [{"git_commit": "b" * 40, "physics_code": "c" * 16}, {"git_commit": "a" * 40, "physics_code": "c" * 16}]
    assert sdf1_report._listed("commit", one, "git_commit", 7) == "commit `aaaaaaa`"
    assert sdf1_report._listed("commit", two, "git_commit", 7) == "commits `aaaaaaa`, `bbbbbbb`"
    assert sdf1_report._listed("", two, "physics_code") == f"`{'c' * 16}`"
    assert [sdf1_report._quotient(a, b) for a, b in ((3.0, 2.0), (None, 2.0), (3.0, None), (3.0, 0.0))] == [
        "1.50", "n/a", "n/a", "n/a"]


def _edit(runs: Path, name: str, **sdf1) -> None:
    """Set numbers of the SDF-1 run ``name``'s gradient in its summary."""
    path = runs / "sdf1" / name / "summary.json"
    summary = json.loads(path.read_text())
    summary["sdf1"] |= sdf1
    path.write_text(json.dumps(summary))


def _page(tmp_path: Path, runs: Path, **kw) -> str:
    docs = tmp_path / "docs"
    docs.mkdir(exist_ok=True)
    return sdf1_report.main(runs, 1, docs=docs, **{"run": False, **kw}).read_text()


def test_the_page_words_follow_the_wild_types_numbers_at_their_edges(tmp_path) -> None:
    runs = _runs(tmp_path, rear_rows_lead=False)
    _edit(runs, "wt", front_rear_S=1.33, linearity_r2=0.9, formation_h=2.5)
    md = _page(tmp_path, runs)
    assert "the gradient runs from high at the front to low at the rear (S front/rear 1.33" in md
    assert "it is close to linear across the primordium (R² 0.9)" in md
    assert "it forms in 2.5 h (150 min;" in md
    assert "made at git commit `abcdef0` (physics code `def`)" in md
    assert "## The day's distance, with and without SDF-1 (24 h)" in md
    assert "| wt (without: `wt`) | 1000 | 100 | 0.10 | r8-r18 | 10.0 / 20.0 |" in md
    assert "- Conclusion 5 (wt polarises" in md
    assert "This call ran 0 runs in 0.0 min." in md
    _edit(runs, "wt", front_rear_S=1.0, linearity_r2=0.38123)
    md = _page(tmp_path, runs)
    assert "the gradient runs not from high at the front to low at the rear (S front/rear 1.00" in md
    assert "it is not linear across the primordium (R² 0.381)" in md
    _edit(runs, "wt", front_rear_S=None, linearity_r2=None)
    md = _page(tmp_path, runs)
    assert "runs not from high at the front" in md and "not linear across the primordium (R² None)" in md


def test_a_wild_type_without_leaders_is_said_so_with_its_highest_signal(tmp_path) -> None:
    runs = _runs(tmp_path, rear_rows_lead=False)
    _edit(runs, "wt", rows_at_threshold=[])
    # S rising to the bow's 0.8 at the end, from 0.4 and 0.6 before it (c4 = 1): the end's row means are read
    x = LAYOUT.row_x
    S = 0.2 + 0.6 * (x - x.min()) / (x.max() - x.min())
    _series(np.stack([np.ones_like(S), S / 2, 0.75 * S, S]), np.ones(LAYOUT.n_cells)).save(
        runs / "sdf1" / "wt" / "sdf1.npz")
    md = _page(tmp_path, runs)
    assert "no row's signal reaches the threshold (0.5): the highest row mean at the end is 0.80." in md
    assert "the wild type with SDF-1, which has no leader, goes 100 µm" in md
    assert "the rows whose signal reaches" not in md and "the gradient chooses them, here none." in md
    assert "both only drift" not in md                      # the reversed case's rows still reach it
    _edit(runs, "reversed_r1_r5", rows_at_threshold=[])
    md = _page(tmp_path, runs)
    assert "both only drift, so their ratio compares two drifts, not two polarities" in md


def test_the_reversed_polarity_is_open_exactly_when_a_row_of_r1_r5_reaches_the_threshold(tmp_path) -> None:
    runs = _runs(tmp_path, rear_rows_lead=False)
    for rows, open_ in (([1], True), ([5], True), ([6], False), ([], False)):
        _edit(runs, "reversed_r1_r5", rows_at_threshold=rows)
        md = _page(tmp_path, runs)
        assert ("a reversed polarity is not excluded here" in md) is open_, rows
        assert ("leaves no room for a reversed polarity" in md) is not open_, rows


def test_the_page_runs_what_is_missing_unless_told_not_and_says_how_long(tmp_path, monkeypatch) -> None:
    runs = _runs(tmp_path, rear_rows_lead=False)
    calls = []
    monkeypatch.setattr(sdf1_report, "run_all",
                        lambda r, jobs, hours: calls.append((r, jobs, hours)) or {"total_s": 600.0, "ran": 3})
    md = _page(tmp_path, runs, run=True)
    assert calls == [(runs, 1, None)] and "This call ran 3 runs in 10.0 min." in md
    docs = tmp_path / "docs"
    sdf1_report.main(runs, 2, docs=docs)                    # by default it runs
    assert calls[-1] == (runs, 2, None)


@pytest.mark.parametrize(("rows", "words"), [([], "none"), ([3], "r3"), ([1, 2], "r1-r2"),
                                             ([14, 15, 16, 18], "r14-r16, r18"), ([2, 4, 6], "r2, r4, r6")])
def test_rows_are_written_as_spans(rows, words) -> None:
    assert sdf1_report._rows(rows) == words


def test_the_page_gives_the_wild_type_cases_own_reading_and_threshold(tmp_path, monkeypatch) -> None:
    import dataclasses

    runs = _runs(tmp_path, rear_rows_lead=False)
    _edit(runs, "wt", rows_at_threshold=[])
    planned = sdf1_report.plan

    def plan(r, hours=None):
        return [(dataclasses.replace(c, sdf1=dataclasses.replace(c.sdf1, threshold=0.4, reading="leaders"))
                 if c.name == "wt" and p == r / "sdf1" else c, p) for c, p in planned(r, hours)]

    monkeypatch.setattr(sdf1_report, "plan", plan)
    md = _page(tmp_path, runs)
    assert "(reading `leaders`, threshold s >= 0.4)" in md
    assert "no row's signal reaches the threshold (0.4)" in md
