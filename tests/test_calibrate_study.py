"""``llp calibrate`` from run folders (coupling/studies/calibrate.py, calibration_doc.py), without running
the model: each run folder of a small calibration is written by hand, with the configuration the
case resolves to and a summary whose day distance is a known function of the inputs.  So the
study's reading of the runs, the waves that wait for missing runs, the seed spread, the answer and
the page can be checked against numbers known beforehand."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

from llpmodel.coupling import api
from llpmodel.coupling.cases.calibration import load_calibration
from llpmodel.coupling.run.output import source_version
from llpmodel.coupling.cases.case import CaseError
from llpmodel.coupling.cases.sweepspec import load_sweep
from llpmodel.coupling.studies.robustness import EXPERIMENTS
from llpmodel.coupling.stats import emulator
from llpmodel.coupling.stats.design import latin_hypercube
from llpmodel.coupling.studies import calibrate
from llpmodel.coupling.studies.calibrate import run_outputs, space_of

CALIBRATION = """
[calibration]
seed = 3
points = [10, 8]
holdout = 5
replicates = 2
replicate_seeds = [1]
checks = {checks}
[fidelity]
"run.snapshots" = 1
[experiments.wt]
case = "wt"
hours = 1
[experiments.apc]
case = "apc"
hours = 1
[inputs.alpha_c]
keys = ["mech.activation.alpha_c"]
range = [1, 5]
unit = "um"
[inputs.c4_reading]
keys = ["coupling.c4_reading"]
levels = ["per_cell", "none"]
[targets.wt_distance]
experiment = "wt"
output = "distance"
value = 1800
observation = "5 %"
discrepancy = "5 %"
[targets.apc_distance]
experiment = "apc"
output = "distance"
value = {apc}
observation = "5 %"
discrepancy = "5 %"
"""


def day_um(run) -> float:
    """The synthetic model: the day's distance of a run, from its case (seed 1 moves 2 % further; a
    run of the whole day at the case's fidelity 10 % less far than the screening)."""
    case = run.case
    alpha_c = case.mech.activation.strain_c * 10.0
    gain = 1.5 if case.coupling.c4_reading == "none" else 1.0
    base = 400.0 * alpha_c if run.base == "wt" else 50.0 * alpha_c
    full = 0.9 if case.duration == 24 * 3600.0 else 1.0
    return base * gain * full * (1.02 if case.mech.seed == 1 else 1.0)


def fake_run(run, parent: Path) -> None:
    """A complete run folder of ``run`` as the coupled run writes one, its numbers from :func:`day_um`
    (a folder already there is left as it is)."""
    folder = parent / run.name
    if folder.exists():
        return
    folder.mkdir(parents=True)
    cycles, day = 60, day_um(run)
    per_cycle = [day / 1440.0] * cycles
    stress = [500.0] * cycles
    (folder / "config.json").write_text(json.dumps(run.case.resolved(), default=str))
    (folder / "versions.json").write_text(json.dumps({"physics_code": source_version()}))
    (folder / "summary.json").write_text(json.dumps({
        "status": "complete", "case": run.name, "per_cycle_bow_um": per_cycle, "dt_s": 6.0, "steps": 600,
        "cycles": cycles, "bow_displacement_um": sum(per_cycle), "wall_s": 2.0, "polarity": {"time_h": 0.5},
        "per_cycle": {n: stress for n in ("von_mises_llp", "von_mises_cells", "von_mises_ecm", "pressure_llp")}}))


def fake_wave(cal, out: Path, wave: int, design: np.ndarray) -> None:
    parent = out / cal.name / f"wave{wave}"
    for e in cal.experiments:
        for run in cal.sweep(f"wave{wave}", e, design).runs:
            fake_run(run, parent)
        if wave == 1:
            for run in cal.sweep("replicates", e, design[:cal.replicates], cal.replicate_seeds).runs:
                fake_run(run, parent)


@pytest.fixture
def calibration(tmp_path, monkeypatch):
    # smaller samples than the page's (2**14 points for the shares, 2**12 for the indices): the
    # answers here are coarse enough for them
    monkeypatch.setattr(calibrate, "SAMPLE_M", 11)
    monkeypatch.setattr(calibrate, "SOBOL_M", 9)
    monkeypatch.setattr(emulator, "RESTARTS", 1)

    def make(apc: float, checks: int = 0):
        path = tmp_path / f"small_{int(apc)}.toml"
        path.write_text(CALIBRATION.format(apc=apc, checks=checks))
        return load_calibration(path)
    return make


def test_run_outputs_read_the_day_estimate():
    summary = {"status": "complete", "per_cycle_bow_um": [2.0] * 60, "dt_s": 6.0, "steps": 600, "cycles": 60,
               "bow_displacement_um": 120.0, "polarity": {"time_h": None},
               "per_cycle": {n: [300.0] * 60 for n in ("von_mises_llp", "von_mises_cells", "von_mises_ecm",
                                                        "pressure_llp")}}
    out = run_outputs(summary)
    assert out["distance"] == pytest.approx(math.log(2.0 * 1440)) and out["stress"] == pytest.approx(math.log(300.0))
    assert math.isnan(out["polarity"])
    assert all(math.isnan(v) for v in run_outputs({**summary, "status": "failed"}).values())


def test_waves_wait_for_their_runs_then_match(calibration, tmp_path):
    # apc's target (225 um) and wt's (1800 um) hold together at alpha_c = 4.5 um under per_cell
    cal = calibration(225.0)
    out, docs = tmp_path / "runs", tmp_path / "docs"
    with pytest.raises(CaseError, match="holds no complete run of .* nothing written"):
        api.calibrate(cal, out, waves=2, run_missing=False, docs=docs, log=lambda _: None)
    assert not docs.exists()
    fake_wave(cal, out, 1, latin_hypercube(space_of(cal), cal.points_of(1), cal.seed))
    # half of wave 2's runs: the page is written, provisional
    study = api.calibrate(cal, out, waves=2, run_missing=False, docs=None, log=lambda _: None)
    half = study.match.waves[1].design[:4]
    fake_wave(cal, out, 2, half)
    study = api.calibrate(cal, out, waves=2, run_missing=False, docs=docs, log=lambda _: None)
    assert study.runs.made[2] == (8, 16) and not study.match.waves[1].complete
    assert "**Provisional**: wave 2 has 8 of its 16 runs so far" in (docs / "calibration.md").read_text()

    study = api.calibrate(cal, out, waves=2, run_missing=False, docs=None, log=lambda _: None)
    assert [w.complete for w in study.match.waves] == [True, False]             # wave 2 designed, not run
    fake_wave(cal, out, 2, study.match.waves[1].design)
    study = api.calibrate(cal, out, waves=2, run_missing=False, docs=docs, log=lambda _: None)
    assert [w.complete for w in study.match.waves] == [True, True]
    assert "Provisional" not in (docs / "calibration.md").read_text()
    # the seed spread: seed 1 moves 2 % further, so the variance of log distance over two seeds
    assert study.match.noise["wt.distance"] == pytest.approx(math.log(1.02) ** 2 / 2, rel=1e-6)
    # the region, known: alpha_c near 4.5 um under per_cell (1800 / 400), near 3 um under none
    sample = study.match.sample
    alpha = 1 + 4 * sample[:, 0]
    gain = np.where(sample[:, 1] >= 0.5, 1.5, 1.0)
    sd = math.sqrt(2 * math.log(1.05) ** 2 + math.log(1.02) ** 2 / 2)
    truth = np.abs(np.log(400 * alpha * gain / 1800)) / sd < 3
    assert study.match.waves[-1].fraction == pytest.approx(truth.mean(), abs=0.02)
    best = study.best["printed"]["inputs"]
    assert best["alpha_c"] == pytest.approx({"per_cell": 4.5, "none": 3.0}[best["c4_reading"]], abs=0.2)
    # alpha_c decides both distances; c4_reading too
    ix = study.sobol["wt.distance"]
    assert ix.total[0] > 0.5 and ix.total[1] > 0.05
    page = (docs / "calibration.md").read_text()
    assert "**The printed model's targets can hold together**" in page
    # the region's best point is a variant: a sweep file of the twelve experiments, beside docs/
    variant = tmp_path / "cases" / "variants" / f"calibrated_{cal.name}.toml"
    sweep = load_sweep(variant)
    assert [b.stem for b in sweep.bases] == list(EXPERIMENTS) and len(sweep.runs) == 12
    assert sweep.name == variant.stem and sweep.runs_folder(out / cal.name) == out / cal.name / variant.stem / "runs"
    assert sweep.runs[0].case.mech.activation.strain_c * 10 == pytest.approx(best["alpha_c"], rel=1e-5)
    assert sweep.runs[0].case.duration == 24 * 3600.0 and "## The calibrated variant" in page
    for run in sweep.runs:
        fake_run(run, sweep.runs_folder(out / cal.name))
    study = api.calibrate(cal, out, waves=2, run_missing=False, docs=docs, log=lambda _: None)
    wt = study.variant["estimates"]["wt"]
    assert wt.distance == pytest.approx(day_um(sweep.runs[0]), rel=1e-9)
    assert study.variant["verdicts"]["1. wt, dkk1 far beyond apc, SU5402"].holds is not None
    page = (docs / "calibration.md").read_text()
    assert f"| wt | {wt.distance:.0f} | 2480 |" in page and "(prediction) | withheld" in page
    assert f"{study.match.waves[-1].fraction:.3%}" in page
    for name in ("calibration_wave1.png", "calibration_wave2.png", "calibration_sobol.png", "calibration_validation.png"):
        assert (docs / name).stat().st_size > 1000


def test_conflicting_targets_are_named(calibration, tmp_path):
    """apc at 400 um needs alpha_c = 8 (per_cell) or 5.3 um (none), wt at 1800 needs 4.5 or 3: no
    alpha_c meets both, though each alone is met; the page says so."""
    cal = calibration(400.0)
    out, docs = tmp_path / "runs", tmp_path / "docs"
    fake_wave(cal, out, 1, latin_hypercube(space_of(cal), cal.points_of(1), cal.seed))
    study = api.calibrate(cal, out, waves=2, run_missing=False, docs=None, log=lambda _: None)
    fake_wave(cal, out, 2, study.match.waves[1].design)
    study = api.calibrate(cal, out, waves=2, run_missing=False, docs=docs, log=lambda _: None)
    assert study.match.waves[-1].fraction == 0
    assert study.alone["wt_distance"] > 0 and study.alone["apc_distance"] > 0
    assert study.pairs["wt_distance", "apc_distance"] == 0
    page = (docs / "calibration.md").read_text()
    assert "**No setting of the inputs within their ranges meets the printed model's targets together**" in page
    assert "wt_distance with apc_distance" in page
    # the pair table: the two targets' row gives their pair as none left, with how far apart they are
    row = next(line for line in page.splitlines() if line.startswith("| wt_distance | **"))
    assert row.split(" | ")[1].endswith("%**") and row.split(" | ")[2].startswith("none (")
    # why: apc goes an eighth of wt at every input (day_um), the paper's 400 / 1800 = 0.22 of it
    assert re.search(r"apc / wt distance 0\.1[23]-0\.1[23] over \d+ points \(paper 0\.22\)", page)
    assert "The waves stop" not in page


def test_the_waves_stop_when_nothing_is_left_and_the_study_ends_there(calibration, tmp_path):
    """100 waves asked where nothing is left (apc's target and wt's cannot hold together): after the
    wave in the least implausible part, the study stops designing waves, and is done: the region's
    checks are read (none made yet here) and the page says why it ends at wave 2."""
    cal = calibration(400.0, checks=2)
    out, docs = tmp_path / "runs", tmp_path / "docs"
    fake_wave(cal, out, 1, latin_hypercube(space_of(cal), cal.points_of(1), cal.seed))
    study = api.calibrate(cal, out, waves=2, run_missing=False, docs=None, log=lambda _: None)
    fake_wave(cal, out, 2, study.match.waves[1].design)
    lines: list[str] = []
    study = api.calibrate(cal, out, waves=100, run_missing=False, docs=docs, log=lines.append)
    assert [w.complete for w in study.match.waves] == [True, True] and study.match.exhausted
    assert lines[-1].endswith("stopping after 2 of 100 waves") and not (out / cal.name / "wave3").exists()
    assert len(study.checks) == 2 and study.checks[0]["wt"]["made"] == (False, False)
    page = (docs / "calibration.md").read_text()
    assert "The waves stop after wave 2: nothing was left" in page and "| 1 | wt | not made yet |" in page


def test_screening_checked_at_full_fidelity_in_the_region(calibration, tmp_path):
    cal = calibration(225.0, checks=2)
    out, docs = tmp_path / "runs", tmp_path / "docs"
    fake_wave(cal, out, 1, latin_hypercube(space_of(cal), cal.points_of(1), cal.seed))
    study = api.calibrate(cal, out, waves=2, run_missing=False, docs=None, log=lambda _: None)
    assert study.checks == []                       # wave 2 not made: no checks yet
    fake_wave(cal, out, 2, study.match.waves[1].design)
    study = api.calibrate(cal, out, waves=2, run_missing=False, docs=docs, log=lambda _: None)
    assert len(study.checks) == 2 and study.checks[0]["wt"] == {"screening": None, "full": None,
                                                                 "made": (False, False), "reached": (None, None)}
    page = (docs / "calibration.md").read_text()
    assert "| 1 | wt | not made yet | not made yet |" in page and "(0 of their 8 runs made so far" in page
    points = calibrate.check_points(study.match, 2)
    # the least implausible point first, both inside the region
    final = study.match.waves[-1]
    assert np.array_equal(points[0], study.match.space.snapped(study.match.sample[[np.argmin(final.score)]])[0])
    assert all(final.kept[np.flatnonzero(np.all(np.isclose(study.match.space.snapped(study.match.sample), p),
                                                axis=1))].any() for p in points)
    for e in cal.experiments:
        for full in (False, True):
            for run in cal.sweep("check-full" if full else "check-screen", e, points, full=full).runs:
                fake_run(run, out / cal.name / "check")
    second = list(cal.sweep("check-full", cal.experiments[0], points, full=True).runs)[1]
    failed = out / cal.name / "check" / second.name / "summary.json"
    failed.write_text(json.dumps({**json.loads(failed.read_text()), "status": "failed", "error": "x",
                                  "t_s": [0.0, 9300.0], "bow_displacement_um": 91.8}))
    study = api.calibrate(cal, out, waves=2, run_missing=False, docs=docs, log=lambda _: None)
    page = (docs / "calibration.md").read_text()
    assert f"| 2 | {cal.experiments[0].name} | " in page and " | failed at 2.58 h (92 µm) | n/a |" in page
    assert "made so far" not in page
    assert re.search(r"\n1 full day failed where the screening run of the same point did not \(point 2 \w+ at "
                     r"2\.58 h, 92 µm\)", page)
    assert re.search(r"Where both days exist \(3 pairs\), full / screening is 0\.90-0\.90 in distance and "
                     r"1\.00-1\.00 in stress", page)
    assert study.checks[1][cal.experiments[0].name]["full"] is None
    assert study.checks[1][cal.experiments[0].name]["reached"] == (None, (9300.0 / 3600.0, 91.8))
    for row in study.checks:
        for e in [x.name for x in cal.experiments if row[x.name]["full"] is not None]:
            screening, full = row[e]["screening"], row[e]["full"]
            assert full[0] / screening[0] == pytest.approx(0.9) and full[1] == screening[1] == pytest.approx(500.0)
    assert "| 0.900 |" in (docs / "calibration.md").read_text()


def test_a_failed_run_is_kept_not_made_again(calibration, tmp_path):
    cal = calibration(225.0)
    u = latin_hypercube(space_of(cal), 3, 0)
    runs = list(cal.sweep("wave1", cal.experiments[0], u).runs)
    parent = tmp_path / "runs"
    fake_run(runs[0], parent)                                    # complete: handed on, to be reused
    fake_run(runs[1], parent)                                    # failed with this configuration: kept
    summary = json.loads((parent / runs[1].name / "summary.json").read_text())
    (parent / runs[1].name / "summary.json").write_text(json.dumps({**summary, "status": "failed", "error": "x"}))
    assert calibrate.to_make(runs, parent) == [runs[0], runs[2]]
    # a failed run of another physics code is made again
    (parent / runs[1].name / "versions.json").write_text(json.dumps({"physics_code": "0" * 16}))
    assert calibrate.to_make(runs, parent) == runs


def test_a_calibration_of_one_input_gets_its_page(calibration, tmp_path):
    """One input: the projections are one panel (it ended after all the runs in "TypeError: 'Axes'
    object is not subscriptable")."""
    text = CALIBRATION.format(apc=225.0, checks=0).replace(
        '[inputs.c4_reading]\nkeys = ["coupling.c4_reading"]\nlevels = ["per_cell", "none"]\n', "")
    path = tmp_path / "one.toml"
    path.write_text(text)
    cal = load_calibration(path)
    assert [i.name for i in cal.inputs] == ["alpha_c"]
    out, docs = tmp_path / "runs", tmp_path / "docs"
    fake_wave(cal, out, 1, latin_hypercube(space_of(cal), cal.points_of(1), cal.seed))
    study = api.calibrate(cal, out, waves=2, run_missing=False, docs=None, log=lambda _: None)
    fake_wave(cal, out, 2, study.match.waves[1].design)
    study = api.calibrate(cal, out, waves=2, run_missing=False, docs=docs, log=lambda _: None)
    # per_cell: wt's 1800 um at alpha_c = 4.5 um (day_um)
    assert study.best["printed"]["inputs"]["alpha_c"] == pytest.approx(4.5, abs=0.2)
    assert "![wave 2](calibration_wave2.png)" in (docs / "calibration.md").read_text()
    for name in ("calibration_wave1.png", "calibration_wave2.png", "calibration_sobol.png"):
        assert (docs / name).stat().st_size > 1000
