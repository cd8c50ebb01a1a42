"""The robustness map (coupling/studies/robustness.py, coupling/studies/conclusions.py): the day's extrapolation, the
five conclusions on hand-made numbers, the shipped sheets, and docs/robustness.md from made-up runs."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import pytest

from llpmodel.coupling.studies import conclusions as C
from llpmodel.coupling.studies.conclusions import CONCLUSIONS, Estimate
from llpmodel.coupling.studies.robustness import EXPERIMENTS, day_estimate, load_sheets, main


def summary(per_cycle: list[float], stress: list[float], polarity: float | None = None,
            status: str = "complete", case: str = "x") -> dict:
    return {"case": case, "dt_s": 6.0, "steps": 10 * len(per_cycle), "cycles": len(per_cycle),
            "per_cycle_bow_um": per_cycle, "bow_displacement_um": sum(per_cycle),
            "per_cycle": {n: stress for n in ("von_mises_llp", "von_mises_cells", "von_mises_ecm", "pressure_llp")},
            "polarity": {"time_h": polarity}, "status": status, "t_s": [0.0, 60.0 * len(per_cycle)],
            "error": "Newton failed" if status != "complete" else None, "wall_s": 10.0}


def test_the_day_is_extrapolated_from_the_last_hour() -> None:
    """Two hours, 1 then 2 µm per cycle: 180 µm, then 1320 cycles at 2 µm: 2820 µm; stress
    (60 x 100 + 60 x 200 + 1320 x 200) / 1440 = 195.83 Pa."""
    s = summary([1.0] * 60 + [2.0] * 60, [100.0] * 60 + [200.0] * 60)
    day = day_estimate(s)
    assert day["distance_um"] == pytest.approx(2820.0) and day["von_mises_llp"] == pytest.approx(195.8333333)
    whole = summary([1.0] * 1440, [5.0] * 1440)
    assert day_estimate(whole)["distance_um"] == pytest.approx(1440.0)
    with pytest.raises(ValueError, match="fewer than an hour"):
        day_estimate(summary([1.0] * 30, [1.0] * 30))


def est(d: float, stress: float = 500.0, polarity: float | None = None, spread: float = 0.0) -> Estimate:
    return Estimate(d, (d * (1 - spread), d * (1 + spread)), stress, polarity, 3 if spread else 1)


#: the paper's Sec. 3.2 numbers, and leader distances that read as its Sec. 3.3 words
PAPER = {"wt": est(2480, 583, 2.0), "dkk1": est(3170, 781, 3.0), "apc": est(193, 1236), "su5402": est(415, 1068),
         "leaders_r18": est(600), "leaders_r17_r18": est(800), "leaders_r16_r18": est(1000),
         "leaders_front": est(2300), "reversed_r1": est(570), "reversed_r1_r2": est(760),
         "reversed_r1_r3": est(950), "reversed_r1_r5": est(2200)}


def test_the_papers_own_numbers_pass_every_conclusion() -> None:
    assert all(test(PAPER).holds for test in CONCLUSIONS.values())


@pytest.mark.parametrize("change, conclusion", [
    ({"dkk1": est(800, 781, 3.0)}, 0),                                   # 800 < 2 x 415
    ({"apc": est(193, 700)}, 1),                                         # apc's stress below dkk1's 781
    ({"su5402": est(650, 1068)}, 2),                                     # r18 (600) below SU5402
    ({"leaders_r16_r18": est(790), "reversed_r1_r3": est(760)}, 2),     # a row more, less distance
    ({"leaders_front": est(1900), "reversed_r1_r5": est(1850)}, 2),     # 23 % short of wt
    ({"reversed_r1_r3": est(850)}, 3),                                   # 0.85 of normal
    ({"dkk1": est(3170, 781, None)}, 4),                                 # never polarises
    ({"wt": est(2480, 583, 2.6)}, 4),                                    # 0.6 h late
])
def test_each_conclusion_fails_when_its_own_numbers_break(change: dict[str, Estimate], conclusion: int) -> None:
    results = [test({**PAPER, **change}).holds for test in CONCLUSIONS.values()]
    assert results[conclusion] is False
    assert all(r for k, r in enumerate(results) if k != conclusion)


def test_a_verdict_inside_the_seed_spread_says_so() -> None:
    near = {**PAPER, "dkk1": est(840, 781, 3.0, spread=0.05)}        # 840 / 415 = 2.02, 798 / 415 = 1.92
    v = C.migration_order(near)
    assert v.holds and not v.seed_robust and v.word == "holds (not at every seed)"
    failed = {**PAPER, "apc": replace(PAPER["apc"], distance=None, failed="failed at 5.3 h")}
    v = C.migration_order(failed)
    assert v.holds is None and "apc" in v.numbers and "5.3 h" in v.numbers
    unknown = {**PAPER, "dkk1": Estimate(None, None, None, None, 0, "dkk1-0: not run", ran=0)}
    assert C.polarity_times(unknown).holds is None and C.polarity_times(PAPER).holds


def test_the_shipped_sheets_read_every_entry_once_at_one_fidelity() -> None:
    sheets, readings = load_sheets()
    assert readings[0].sheet == "default" and [Path(b).stem for b in sheets["default"].bases] == list(EXPERIMENTS)
    assert {r.ledger for r in readings[1:]} == {"A1", "A2", "A3", "A5", "C3", "M2", "M3", "P2"}
    fixed = sheets["default"].fixed
    assert all(s.fixed == fixed for s in sheets.values()) and fixed["mech.geometry.mesh_size"] == "1.5 um"
    ecm = [r for r in readings if r.ledger == "M3"]
    assert [r.overrides for r in ecm] == [{"mech.mechanics.E_ecm": "100 Pa"}, {"mech.mechanics.E_ecm": "1e4 Pa"}]


def test_the_map_is_written_from_runs(tmp_path: Path) -> None:
    """Made-up summaries in every run folder of the sheets: the default moves the paper's distances
    at 2 µm per cycle for the wild type, and E_ECM = 100 Pa fails in apc."""
    sheets, _ = load_sheets()
    speed = {k: v.distance / 1440 for k, v in PAPER.items()}
    for sheet in sheets.values():
        for run in sheet.runs:
            folder = tmp_path / sheet.name / "runs" / run.name
            folder.mkdir(parents=True)
            fails = run.overrides.get("mech.mechanics.E_ecm") == "100 Pa" and run.base == "apc"
            s = summary([speed[run.base]] * 210, [PAPER[run.base].stress] * 210, PAPER[run.base].polarity_h,
                        "failed" if fails else "complete", run.name)
            (folder / "summary.json").write_text(json.dumps(s))
    path = main(tmp_path, tmp_path / "docs", client=None, full=False)
    text = path.read_text()
    row = next(line for line in text.splitlines() if line.startswith("| default"))
    assert row.split(" | ")[1:] == ["holds"] * 4 + ["holds |"], row
    e_ecm = next(line for line in text.splitlines() if line.startswith("| M3: E_ecm = 100 Pa"))
    assert e_ecm.split(" | ")[1:] == ["n/a"] * 3 + ["holds", "holds |"], e_ecm      # conclusions 1-3 need apc
    numbers = text.split("**M3: E_ecm = 100 Pa**")[1].split("**M3: E_ecm = 1e4 Pa**")[0]
    assert "apc: failed at 3.50 h" in numbers and "Newton failed" in numbers, numbers
    assert "**robust**" in text and (tmp_path / "docs" / "robustness.png").stat().st_size > 10_000
    # written without a client: nothing ran, and the page does not claim this call's minutes
    cost = text.split("## Cost")[1]
    assert "This call ran nothing" in cost and "own wall time" not in cost and "report's runs" not in cost


def test_a_sheet_at_another_fidelity_is_one_line_and_nothing_runs(tmp_path: Path, monkeypatch, capsys) -> None:
    from llpmodel.coupling.studies import robustness
    from llpmodel.coupling.cli import main as cli

    for sheet in ("default", "plane"):
        (tmp_path / f"{sheet}.toml").write_text((robustness.SHEETS / f"{sheet}.toml").read_text())
    plane = tmp_path / "plane.toml"
    plane.write_text(plane.read_text().replace('"mech.run.steps_per_cycle" = 10', '"mech.run.steps_per_cycle" = 12'))
    monkeypatch.setattr(robustness, "SHEETS", tmp_path)
    out = tmp_path / "runs"
    assert cli(["robustness", "--no-run", "--runs", str(out), "--docs", str(tmp_path / "docs")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(plane) in err and "[set] must be the default's" in err, err
    assert not out.exists() and not (tmp_path / "docs").exists()
    (tmp_path / "default.toml").unlink()
    assert cli(["robustness", "--no-run", "--runs", str(out)]) == 2
    assert "no default.toml" in capsys.readouterr().err


def test_a_verdict_that_turns_with_the_screenings_own_error_is_marked() -> None:
    """At the default the screening gives r18 720 µm where the full day gives 600 (+20 %; reversed r1
    likewise). A reading
    screened at r18 = 1300 fails "r18 below half of wt (1240)"; corrected by 600/720 it is 1083 and
    holds: that verdict is marked, the others are not."""
    from llpmodel.coupling.studies.robustness import corrected, fragile, verdicts

    screen = {**PAPER, "leaders_r18": est(720), "reversed_r1": est(684)}     # both +20 %
    reading = {**PAPER, "leaders_r18": est(1300), "leaders_r17_r18": est(1400), "leaders_r16_r18": est(1500),
               "reversed_r1": est(1250), "reversed_r1_r2": est(1350), "reversed_r1_r3": est(1450)}
    assert corrected(reading, screen, PAPER)["leaders_r18"].distance == pytest.approx(1300 * 600 / 720)
    v = verdicts(reading)
    assert v["3. leader rows"].holds is False
    marks = fragile([(None, reading, v)], screen, PAPER)[0]
    assert marks == {t: t == "3. leader rows" for t in CONCLUSIONS}
    assert fragile([(None, reading, v)], screen, None)[0] == dict.fromkeys(CONCLUSIONS, False)


def test_the_full_days_the_report_holds_are_read_from_it_and_the_others_made(tmp_path: Path) -> None:
    """A report folder with a run of wt whose configuration is the sheet's but for its name and
    snapshots (and one of apc made by other physics code): wt is read from the report, apc and the
    rest come from the map's own folder; a day complete there is never taken from the report."""
    from llpmodel.coupling.run.output import source_version
    from llpmodel.coupling.studies.robustness import FULL, full_folders
    from llpmodel.coupling.cases.sweepspec import load_sweep

    sheet = load_sweep(FULL)
    report = tmp_path / "report"

    def made(folder: Path, run, physics: str, **changed) -> None:
        folder.mkdir(parents=True)
        (folder / "config.json").write_text(json.dumps(run.case.resolved() | changed))
        (folder / "versions.json").write_text(json.dumps({"physics_code": physics}))
        (folder / "summary.json").write_text(json.dumps({"status": "complete"}))

    runs = {r.base: r for r in sheet.runs}
    made(report / "wt", runs["wt"], source_version(), name="wt", snapshots=8)
    made(report / "apc", runs["apc"], "0" * 16, name="apc", snapshots=8)
    folders = full_folders(sheet, tmp_path / "map", report)
    own = sheet.runs_folder(tmp_path / "map")
    assert folders[runs["wt"].name] == report / "wt"
    assert all(folders[r.name] == own / r.name for r in sheet.runs if r.base != "wt")
    assert full_folders(sheet, tmp_path / "map", None)[runs["wt"].name] == own / runs["wt"].name
    made(own / runs["wt"].name, runs["wt"], source_version())
    assert full_folders(sheet, tmp_path / "map", report)[runs["wt"].name] == own / runs["wt"].name
