"""Pins of coupling/studies/calibration_doc.py (issue 36): the numbers docs/calibration.md prints, from a
study made by hand (no run, no emulator): the targets' bands, the emulated values turned back into
µm and Pa, the shares and least implausibilities of the answer, the seed spread, the checks, the
variant's table, the cost.  Each expectation is worked out in the comments."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from llpmodel.coupling.cases.calibration import load_calibration
from llpmodel.coupling.stats.design import Space
from llpmodel.coupling.stats.emulator import Validation
from llpmodel.coupling.stats.history import Match, Wave
from llpmodel.coupling.stats.sensitivity import Indices
from llpmodel.coupling.studies import calibration_doc as doc
from llpmodel.coupling.studies.calibrate import Study
from llpmodel.coupling.studies.conclusions import Estimate, Verdict

from .test_calibrate_pins import TEXT


class FakeRuns:
    def __init__(self, folder: Path, failed=None, made=None):
        self.out, self.failed, self.made, self._folder = folder, failed or {}, made or {2: (3, 8)}, folder

    def folder(self, wave):
        return self._folder / f"wave{wave}"


@pytest.fixture
def cal(tmp_path):
    path = tmp_path / "pins.toml"
    path.write_text(TEXT.format(replicates=2, seeds="replicate_seeds = [1, 2]"))
    return load_calibration(path)


SPACE = Space(("alpha_c", "c4_reading", "contrast"), (0, 2, 0))
DESIGN = np.array([[0.5, 0.75, 0.5], [0.0, 0.25, 0.0]])


def study_of(cal, tmp_path, **over) -> Study:
    waves = [Wave(1, DESIGN, "the whole input space", {}, {"wt.distance": Validation(8, 2, np.array([0.5, -2.5]))},
                  np.array([True, True, False, False]), np.zeros(4), True, ["dkk1.polarity"]),
             Wave(2, DESIGN, "the region not ruled out", {}, {}, np.array([True, False, False, False]), np.zeros(4),
                  False)]
    match = Match(SPACE, (), 3.0, np.zeros((4, 3)), waves, DESIGN, {}, {}, False)
    best = {"u": np.zeros(3), "max_implausibility": 1.25, "inputs": {"alpha_c": 3.0, "c4_reading": "none", "contrast": 0.3},
            "implausibility": {"wt_distance": 0.5, "wt_polarity": 1.25, "dkk1_polarity": 4.0},
            "means": {"wt.distance": math.log(2000.0), "wt.polarity": 2.5}}
    names = ("alpha_c", "c4_reading", "contrast")
    sobol = {"wt.distance": Indices(names, np.array([0.5, 0.01, 0.2]), np.array([0.01, 0.02, 0.03]),
                                    np.array([0.6, 0.05, 0.1]), np.array([0.04, 0.05, 0.06])),
             "wt.polarity": Indices(names, np.zeros(3), np.zeros(3), np.array([0.09, 0.02, 0.0]), np.zeros(3))}
    fields = dict(cal=cal, match=match, runs=FakeRuns(tmp_path / "runs"), with_counterfactual=[0.5, 0.125],
                  sobol=sobol, alone={"wt_distance": 0.5, "wt_polarity": 0.75, "dkk1_polarity": 0.0},
                  alone_min={"wt_distance": 0.0, "wt_polarity": 0.0, "dkk1_polarity": 3.44},
                  pairs={("wt_distance", "wt_polarity"): 0.25, ("wt_distance", "dkk1_polarity"): 0.0,
                         ("wt_polarity", "dkk1_polarity"): 0.0},
                  pair_min={("wt_distance", "wt_polarity"): 0.0, ("wt_distance", "dkk1_polarity"): 3.5,
                            ("wt_polarity", "dkk1_polarity"): 3.44},
                  best={"printed": best, "every": {**best, "max_implausibility": 4.0}},
                  discrepancy_scaled={0.5: 0.125, 1.0: 0.25, 2.0: 0.5, 4.0: 1.0}, wall_s=90.0, checks=[], variant={})
    return Study(**{**fields, **over})


def test_values_are_printed_in_their_units_and_emulated_ones_turned_back():
    assert doc._fmt_value("polarity", 2.0) == "2.00 h"
    assert doc._fmt_value("distance", 1800.4) == "1800 µm" and doc._fmt_value("stress", 499.6) == "500 Pa"
    # distances and stresses are emulated in log: exp; polarity as it is
    assert doc._emulated("wt.distance", math.log(2000.0)) == pytest.approx(2000.0, rel=1e-12)
    assert doc._emulated("dkk1.stress", 0.0) == 1.0 and doc._emulated("wt.polarity", 2.5) == 2.5
    # an experiment named with a dot (a quoted TOML key): the output is the last part
    assert doc._emulated("a.b.distance", 0.0) == 1.0 and doc._emulated("a.distance.polarity", 0.0) == 0.0


def test_the_inputs_and_targets_tables_by_hand(cal):
    rows = doc._inputs_table(cal)
    assert rows[2] == "| alpha_c |  | 1 um .. 5 um | linear | `mech.activation.alpha_c` |  |"
    assert rows[3] == "| c4_reading |  | per_cell, none | categorical (2 levels) | `coupling.c4_reading` |  |"
    assert rows[4] == "| contrast |  | 0.2 .. 0.4 | linear | `chem.polarity.contrast` |  |"
    rows = doc._targets_table(cal)
    # wt_distance: 3 sd in log, sd = sqrt(log(1.05)^2 + log(1.1)^2) = 0.10707: 1800 x exp(-+0.32122) =
    # 1305.5 .. 2481.9 µm
    assert rows[2] == "| wt_distance | wt | 1800 µm | 5% | 10% | 1305 .. 2482 µm |"
    # polarity: sd sqrt(0.3^2 + 0.4^2) = 0.5 h, 3 sd = 1.5 h either side of 2 h
    assert rows[3] == "| wt_polarity | wt | 2.00 h | 0.3 h | 0.4 h | 0.50 .. 3.50 h |"
    assert rows[4] == "| dkk1_polarity | dkk1 (counterfactual) | 3.00 h | 0.3 h | 0.4 h | 1.50 .. 4.50 h |"


def test_the_deciders_and_the_pair_table(cal, tmp_path):
    study = study_of(cal, tmp_path)
    # ST >= 0.1, largest first: alpha_c 0.6, then contrast 0.1 (at the bound: decides); c4 0.05 does not
    assert doc._deciders(study, "wt.distance") == "alpha_c (ST 0.60), contrast (ST 0.10)"
    assert doc._deciders(study, "wt.polarity") == "no input has ST >= 0.1"
    assert doc._deciders(study, "dkk1.polarity") == "not emulated"
    lines = doc._pair_table(study)
    assert lines[2] == "| | wt_distance | wt_polarity | dkk1_polarity |" and lines[3] == "|---|---|---|---|"
    assert lines[4] == "| wt_distance | **50.0%** | 25.0% | none (3.5) |"
    assert lines[5] == "| wt_polarity |  | **75.0%** | none (3.4) |"
    assert lines[6] == "| dkk1_polarity |  |  | **none (3.4)** |"
    # a share that could not be measured
    nan = study_of(cal, tmp_path, alone={**study.alone, "wt_distance": float("nan")})
    assert doc._pair_table(nan)[4].startswith("| wt_distance | **n/a** |")


def test_the_answer_in_words_by_hand(cal, tmp_path):
    study = study_of(cal, tmp_path, runs=FakeRuns(tmp_path, made={2: (3, 8)}))
    lines = doc.answer(study)
    assert lines[0].startswith("- **Provisional**: wave 2 has 3 of its 8 runs so far")
    # the last wave leaves 1 of 4 points; two printed targets
    assert lines[1] == ("- **The printed model's targets can hold together**: after wave 2, 25.000% of the input "
                        "space is not ruled out by any of the 2 targets of the printed experiments.")
    assert lines[2] == ("- With the counterfactual targets too (dkk1_polarity): 12.500% of the space is not ruled "
                        "out; the least implausible point has a largest implausibility of 4.0.")
    assert lines[3] == ("- **Targets no setting meets even alone** (least implausibility of the target by itself): "
                        "dkk1_polarity (3.4).")
    assert lines[4].startswith("- **What the tolerances change**") and lines[4].endswith(
        "x0.5: 12.500%, x1: 25.000%, x2: 50.000%, x4: 100.000%.")
    assert lines[5] == "- **Which inputs decide them** (total Sobol' index at least 0.1, on the final emulators):"
    assert lines[6:] == ["  - wt.distance: alpha_c (ST 0.60), contrast (ST 0.10)",
                         "  - wt.polarity: no input has ST >= 0.1", "  - dkk1.polarity: not emulated"]


def test_the_answer_names_the_targets_that_conflict(cal, tmp_path):
    waves = study_of(cal, tmp_path).match.waves
    done = [waves[0], replace(waves[1], kept=np.zeros(4, dtype=bool), complete=True)]
    study = study_of(cal, tmp_path)
    study = replace(study, match=replace(study.match, waves=done),
                    alone={"wt_distance": 0.5, "wt_polarity": 0.75, "dkk1_polarity": 0.25})
    lines = doc.answer(study)
    # nothing left: the least implausible point's largest implausibility; no target never met alone;
    # the pairs with none left, the farthest apart first
    assert lines[0] == ("- **No setting of the inputs within their ranges meets the printed model's targets together**: "
                        "after wave 2 every point of the space is ruled out by at least one of the 2 targets of the "
                        "printed experiments (cut-off 3). The least implausible point still has a largest "
                        "implausibility of 1.2.")
    assert lines[2] == ("- **Targets each met somewhere but never together** (least max(I_a, I_b) over the space: how "
                        "far apart they are): wt_distance with dkk1_polarity (3.5); wt_polarity with dkk1_polarity (3.4).")
    assert not any("Targets no setting" in line for line in lines)
    every = replace(study, pairs=dict.fromkeys(study.pairs, 0.5))
    assert "- Every target is met somewhere, and every pair of targets together." in doc.answer(every)


def test_the_answer_reads_the_last_of_three_waves_and_only_real_conflicts(cal, tmp_path):
    study = study_of(cal, tmp_path)
    w1, w2 = study.match.waves
    # a third wave, complete, leaving 3 of 4; the shares with every target 1/2, 1/8, 1/4
    three = replace(study, match=replace(study.match, waves=[w1, replace(w2, complete=True),
                                                              replace(w2, number=3, kept=np.array([1, 1, 1, 0], bool),
                                                                      complete=True)]),
                    with_counterfactual=[0.5, 0.125, 0.25])
    lines = doc.answer(three)
    assert lines[0].startswith("- **The printed model's targets can hold together**: after wave 3, 75.000% of")
    assert lines[1].startswith("- With the counterfactual targets too (dkk1_polarity): 25.000% of the space")
    # a target never met alone is no conflict of its pairs: only wt_polarity with dkk1_polarity is
    lonely = replace(three, alone={"wt_distance": 0.0, "wt_polarity": 0.75, "dkk1_polarity": 0.25},
                     pairs=dict.fromkeys(three.pairs, 0.0))
    conflict = next(line for line in doc.answer(lonely) if "never together" in line)
    assert conflict.endswith("how far apart they are): wt_polarity with dkk1_polarity (3.4).")
    # no counterfactual target: no line for them
    printed = replace(three, cal=replace(cal, targets=cal.targets[:2]))
    assert not any("counterfactual targets too" in line for line in doc.answer(printed))


def test_the_wall_times_of_the_runs_on_disk(cal, tmp_path):
    study = study_of(cal, tmp_path)
    runs = list(cal.sweep("wave1", cal.experiments[0], DESIGN).runs)
    for run, summary in zip(runs, ({"wall_s": 100.0}, {})):
        (tmp_path / "runs" / "wave1" / run.name).mkdir(parents=True)
        (tmp_path / "runs" / "wave1" / run.name / "summary.json").write_text(json.dumps(summary))
    # a summary without its wall time counts 0 s
    assert doc._walls(study) == [100.0, 0.0]


def test_ratios_the_runs_never_give(cal, tmp_path):
    two = replace(cal, targets=(cal.targets[0], replace(cal.targets[0], name="dkk1_distance", experiment="dkk1",
                                                         value=900.0, counterfactual=True)))
    # dkk1 / wt at the same inputs: exp(log 300 - log 1000) = 0.3 and exp(log 400 - log 1000) = 0.4;
    # the paper's 900 / 1800 = 0.5 is outside: said; a point where one of them failed is left out
    y = {"wt.distance": np.log([1000.0, 1000.0, 1000.0]), "dkk1.distance": np.log([300.0, 400.0, np.nan])}
    study = study_of(two, tmp_path)
    study = replace(study, match=replace(study.match, y=y))
    assert doc._ratios(study) == [
        "- **Ratios the runs never give** (two experiments at the same inputs, every run of every wave where both "
        "ran): dkk1 / wt distance (counterfactual) 0.30-0.40 over 2 points (paper 0.50)."]
    # within the runs' ratios, or fewer than two points where both ran: nothing
    inside = replace(study, match=replace(study.match, y={**y, "dkk1.distance": np.log([300.0, 600.0, np.nan])}))
    assert doc._ratios(inside) == []
    one = replace(study, match=replace(study.match, y={**y, "dkk1.distance": np.log([300.0, np.nan, np.nan])}))
    assert doc._ratios(one) == []
    # the paper's ratio at an end of the runs' range (1 = exp(0) exactly): given
    same = {"wt.distance": np.log([1000.0, 1000.0]), "dkk1.distance": np.log([1000.0, 2000.0])}
    at = replace(two, targets=(two.targets[0], replace(two.targets[1], value=1800.0)))
    for y_ in (same, {**same, "dkk1.distance": np.log([1000.0, 500.0])}):
        assert doc._ratios(replace(study, cal=at, match=replace(study.match, y=y_))) == []


def test_ratios_skip_the_pairs_they_cannot_compare_and_go_on(cal, tmp_path):
    wt_d = cal.targets[0]
    targets = (wt_d, replace(wt_d, name="wt_stress", output="stress", value=500.0),
               replace(wt_d, name="apc_distance", experiment="apc", value=200.0),
               replace(wt_d, name="dkk1_distance", experiment="dkk1", value=900.0))
    # wt's distance and stress are not compared (other outputs; stress / distance here 0.5, paper 0.28);
    # apc ran once with wt: too few; dkk1 / wt 0.3-0.4 against the paper's 0.5: said
    y = {"wt.distance": np.log([1000.0, 1000.0]), "wt.stress": np.log([500.0, 500.0]),
         "apc.distance": np.log([100.0, np.nan]), "dkk1.distance": np.log([300.0, 400.0])}
    study = study_of(cal, tmp_path)
    study = replace(study, cal=replace(cal, targets=targets), match=replace(study.match, y=y))
    assert doc._ratios(study) == [
        "- **Ratios the runs never give** (two experiments at the same inputs, every run of every wave where both "
        "ran): dkk1 / wt distance 0.30-0.40 over 2 points (paper 0.50)."]


def test_the_best_point_table_turns_the_emulated_means_back(cal, tmp_path):
    rows = doc._best_table(study_of(cal, tmp_path), "printed")
    assert rows[0] == "alpha_c = 3 um, c4_reading = none, contrast = 0.3"
    # exp(log 2000) µm; 2.5 h as it is; dkk1's polarity not emulated
    assert rows[4:] == ["| wt_distance | 1800 µm | 2000 µm | 0.50 |", "| wt_polarity | 2.00 h | 2.50 h | 1.25 |",
                        "| dkk1_polarity | 3.00 h | n/a | 4.00 |"]


def check_row(screening, full, made=(True, True), reached=(None, None)):
    return {"screening": screening, "full": full, "made": made, "reached": reached}


def test_the_checks_by_hand(cal, tmp_path):
    study = study_of(cal, tmp_path)
    assert doc._checks(study)[0].endswith("at 2 of its points (every experiment at full fidelity over its whole day "
                                          "beside its screening run); not measured yet.")
    assert doc._checks(replace(study, cal=replace(cal, checks=0)))[0].endswith("not measured (the file's `checks` is 0).")
    checks = [{"u": np.zeros(3), "inputs": {"alpha_c": 3.0, "c4_reading": "none", "contrast": 0.3},
               "wt": check_row((1000.0, 500.0), (900.0, 550.0)),
               "dkk1": check_row((2000.0, 400.0), None, reached=(None, (2.5, 91.6)))},
              {"u": np.zeros(3), "inputs": {"alpha_c": 1.0, "c4_reading": "per_cell", "contrast": 0.2},
               "wt": check_row((1200.0, 500.0), (1140.0, 450.0)),
               "dkk1": check_row(None, None, made=(False, False))}]
    lines = doc._checks(replace(study, checks=checks))
    # 6 of the 8 runs there (point 2's dkk1 pair is not)
    assert lines[0].endswith("(one snapshot) (6 of their 8 runs made so far; `llp calibrate` makes the rest):")
    # full / screening: 900 / 1000 = 0.900 and 550 / 500 = 1.100; 1140 / 1200 = 0.950, 450 / 500 = 0.900
    assert "| 1 | wt | 1000 | 900 | 0.900 | 500 | 550 | 1.100 |" in lines
    assert "| 1 | dkk1 | 2000 | failed at 2.50 h (92 µm) | n/a | | | |" in lines
    assert "| 2 | wt | 1200 | 1140 | 0.950 | 500 | 450 | 0.900 |" in lines
    assert "| 2 | dkk1 | not made yet | not made yet | n/a | | | |" in lines
    assert ("Where both days exist (2 pairs), full / screening is 0.90-0.95 in distance and 0.90-1.10 in stress."
            in lines)
    assert ("1 full day failed where the screening run of the same point did not (point 1 dkk1 at 2.50 h, 92 µm): "
            "there the screening's numbers are of runs the full-fidelity model cannot make.") in lines
    assert "Point 2: alpha_c = 1 um, c4_reading = per_cell, contrast = 0.2." in lines
    # every run made: no count
    for row in checks:
        row["dkk1"] = check_row((2000.0, 400.0), None, reached=(None, (2.5, 91.6)))
    lines = doc._checks(replace(study, checks=checks))
    assert lines[0].endswith("(one snapshot):")
    assert any(line.startswith("2 full days failed where") for line in lines)
    # a first experiment without both days does not end its point's rows
    first = [{**checks[0], "wt": check_row(None, None, made=(False, False)),
              "dkk1": check_row((2000.0, 400.0), (1800.0, 400.0))}]
    lines = doc._checks(replace(study, checks=first))
    assert "| 1 | wt | not made yet | not made yet | n/a | | | |" in lines
    assert "| 1 | dkk1 | 2000 | 1800 | 0.900 | 400 | 400 | 1.000 |" in lines


def test_the_variant_table_by_hand(cal, tmp_path):
    study = study_of(cal, tmp_path)
    assert doc._variant(study)[2] == ("None: the waves are not all complete yet, so no setting is proposed and nothing "
                                      "is run under one.")
    gone = replace(study, match=replace(study.match, waves=[replace(w, kept=np.zeros(4, dtype=bool))
                                                            for w in study.match.waves]))
    assert doc._variant(gone)[2].startswith("None: no region survives the printed targets")
    # the last of three waves decides: wave 2 left 1 of 4, wave 3 nothing
    w1, w2 = study.match.waves
    three = replace(study, match=replace(study.match, waves=[w1, w2, replace(w2, number=3, kept=np.zeros(4, dtype=bool))]))
    assert doc._variant(three)[2].startswith("None: no region survives the printed targets")
    variant = {"path": tmp_path / "calibrated_pins.toml", "inputs": {"alpha_c": 3.0, "c4_reading": "none", "contrast": 0.3},
               "estimates": {"wt": Estimate(2500.4, None, 600.0, 1.256, 1), "apc": Estimate(None, None, None, None, 1),
                             "leaders_r18": Estimate(3000.0, None, 700.0, None, 1)},
               "verdicts": {"1. a title": Verdict(True, "2.0x"), "2. another": Verdict(None, "n/a", seed_robust=False)}}
    lines = doc._variant(replace(study, variant=variant))
    assert lines[2].startswith("`calibrated_pins.toml` (a sweep file") and \
        "alpha_c = 3 um, c4_reading = none, contrast = 0.3." in lines[2]
    # the paper's wt: 2480 µm, 583 Pa (coupling/studies/report.py: PAPER); a leader's run is a prediction
    assert "| wt | 2500 | 2480 | 600 | 583 | 1.26 |" in lines
    assert "| apc | n/a | 193 | n/a | 1236 | never |" in lines
    assert "| leaders_r18 | 3000 (prediction) | withheld | 700 | | never |" in lines
    assert "- 1. a title: **holds**: 2.0x" in lines and "- 2. another: **n/a (not at every seed)**: n/a" in lines


def test_the_page_seed_spread_waves_emulators_sobol_and_cost(cal, tmp_path, monkeypatch):
    import datetime

    from llpmodel.coupling.cases.calibration import Experiment

    monkeypatch.setattr(doc, "versions", lambda: {"git_commit": "abc"})
    monkeypatch.setattr(doc, "source_version", lambda: "physics")
    monkeypatch.setattr(doc, "datetime", SimpleNamespace(date=SimpleNamespace(today=lambda: datetime.date(2026, 12, 24))))
    # three replicate seeds; an experiment no target reads
    cal = replace(cal, replicate_seeds=(1, 2, 3), experiments=(*cal.experiments, Experiment("apc", "apc", 1.0)))
    failed = [f"run{k}" for k in range(9)]
    study = study_of(cal, tmp_path, runs=FakeRuns(tmp_path / "runs", failed={1: failed}, made={2: (3, 8)}))
    # the seed spread: sd sqrt(0.0004) = 2.0 % in log; sqrt(0.01) = 0.10 h
    match = replace(study.match, noise={"wt.polarity": 0.01, "wt.distance": 0.0004, "a.b.distance": 0.0009},
                    exhausted=True)
    study = replace(study, match=match)
    # wall times of the runs on disk: wave 1's wt runs took 100 s and 300 s
    for run, wall in zip(cal.sweep("wave1", cal.experiments[0], DESIGN).runs, (100.0, 300.0)):
        (tmp_path / "runs" / "wave1" / run.name).mkdir(parents=True)
        (tmp_path / "runs" / "wave1" / run.name / "summary.json").write_text(json.dumps({"wall_s": wall}))
    figs = {"wave1": "w1.png", "wave2": "w2.png", "sobol": "s.png", "validation": "v.png"}
    page = doc.markdown(study, tmp_path / "out", figs).splitlines()
    assert page[0] == "# What would it take? History matching the printed model to the paper's Sec. 3.2"
    assert page[2].startswith("Made by `llp calibrate pins.toml` on 2026-12-24 (")
    # an experiment named with a dot: its output is the last part (a distance: in %)
    assert ("**The seed spread** (simulator variance, ledger K2): at wave 1's first 2 points, seeds 0, 1, 2 and 3; "
            "the standard deviation over seeds, per output: a.b.distance 3.0%, wt.distance 2.0%, wt.polarity 0.10 h."
            ) in page
    assert "| wt | `wt` | 1 |  |" in page and "| dkk1 | `dkk1` | 1 | a labelled counterfactual |" in page
    assert "| apc | `apc` | 1 | outputs only, never a target |" in page
    # wave 1: all 2 points, 50 % left of the printed targets, 50 % with the counterfactual; wave 2: 3 of 8
    assert "| 1 | 2 | the whole input space | 9 | 50.000% | 50.000% |" in page
    assert "| 2 | 2 (3 of 8 runs made so far) | the region not ruled out | 0 | 25.000% | 12.500% |" in page
    assert any(line.startswith("The waves stop after wave 2: nothing was left") for line in page)
    assert "Failed runs of wave 1 (outputs left out of the emulators): " + "; ".join(failed[:8]) + " ..." in page
    assert "Not emulated in wave 1 (too few finite outputs): dkk1.polarity." in page
    # the held-out errors 0.5 and -2.5: one of two within 1.96, the largest 2.5
    assert "| 1 | wt.distance | 8 | 2 | 50% | 2.50 |" in page
    # the three largest total indices, largest first
    assert ("| wt.distance | alpha_c 0.60 ± 0.04 (0.50 ± 0.01); contrast 0.10 ± 0.06 (0.20 ± 0.03); "
            "c4_reading 0.05 ± 0.05 (0.01 ± 0.02) |") in page
    assert "![wave 2](w2.png)" in page and "## The answer" in page
    # the cost: 2 runs, mean 200 s, longest 300 s, 400 s = 0.11 core-hours; 90 s = 1.5 min
    cost = next(line for line in page if line.startswith("2 runs of the waves on disk"))
    assert cost == ("2 runs of the waves on disk; mean wall time a run 200 s, longest 300 s, 0.11 core-hours in all "
                    "(each run on one thread, two workers sharing this machine's 2 cores, so these are upper bounds). "
                    "This call took 1.5 min.")
    # per wave 2 points x 3 experiments = 6 runs; wave 1 adds 2 x 3 x 3 = 18 replicates: on 2 workers
    # max(24 x 200 / 2, 300) = 2400 s = 0.67 h and max(6 x 200 / 2, 300) = 600 s = 0.17 h; on 8,
    # max(600, 300) = 0.17 h and max(150, 300) = 300 s = 0.08 h; on 32 and 128, 300 s both
    assert "| workers | wave 1 (6 runs), h | wave 2 (6 runs), h |" in page
    assert "| 2 | 0.67 | 0.17 |" in page and "| 8 | 0.17 | 0.08 |" in page and "| 128 | 0.08 | 0.08 |" in page
    assert "| 32 | 0.08 | 0.08 |" in page and len([line for line in page if line.startswith("| 32 |")]) == 1
    assert "A wave's runs are independent" in "\n".join(page) and "(18 runs):" in "\n".join(page)
    # the least implausible point with the counterfactual targets too: its own table
    assert page.count("| target | paper | emulated there | implausibility |") == 2
    # eight failed runs are all listed; the three largest of four indices
    names = ("a", "b", "c", "d")
    four = Indices(names, np.zeros(4), np.zeros(4), np.array([0.1, 0.4, 0.3, 0.2]), np.zeros(4))
    eight = replace(study, runs=FakeRuns(tmp_path / "runs", failed={1: failed[:8]}), sobol={"wt.stress": four})
    page = doc.markdown(eight, tmp_path / "out", figs).splitlines()
    assert "Failed runs of wave 1 (outputs left out of the emulators): " + "; ".join(failed[:8]) in page
    assert ("| wt.stress | b 0.40 ± 0.00 (0.00 ± 0.00); c 0.30 ± 0.00 (0.00 ± 0.00); d 0.20 ± 0.00 (0.00 ± 0.00) |"
            in page)
    quiet = replace(study, match=replace(match, noise={}, exhausted=False), runs=FakeRuns(tmp_path / "none"))
    page = doc.markdown(quiet, tmp_path / "out", figs)
    assert "The seed spread" not in page and "The waves stop" not in page
    assert "0 runs of the waves on disk; none yet." in page
    assert "A wave's runs are independent" not in page


def test_the_page_and_its_figures_are_written_together(cal, tmp_path, monkeypatch):
    monkeypatch.setattr(doc, "versions", lambda: {"git_commit": "abc"})
    drawn = {}

    def projections(path, sample, score, names, levels, ticks, cutoff, title):
        drawn[path.name] = (ticks, cutoff, title, levels)
        path.write_bytes(b"png")

    monkeypatch.setattr(doc.figures, "projections_png", projections)
    monkeypatch.setattr(doc.figures, "sobol_png", lambda path, outputs, names, first, total, title: (
        drawn.update(sobol=(outputs, first.tolist(), total.tolist(), title)), path.write_bytes(b"png")))
    monkeypatch.setattr(doc.figures, "validation_png", lambda path, errors, title: (
        drawn.update(validation=({k: v.tolist() for k, v in errors.items()}, title)), path.write_bytes(b"png")))
    study = study_of(cal, tmp_path)
    waves = study.match.waves
    study = replace(study, match=replace(study.match, waves=[waves[0], replace(
        waves[1], validation={"wt.distance": Validation(9, 1, np.array([1.0]))})]))
    docs = tmp_path / "docs"
    assert doc.write(study, docs, tmp_path / "out") == docs / "calibration.md"
    assert sorted(p.name for p in docs.iterdir()) == ["calibration.md", "calibration_sobol.png",
                                                      "calibration_validation.png", "calibration_wave1.png",
                                                      "calibration_wave2.png"]
    # ticks: a continuous input's two ends as labels, a categorical one's levels
    ticks = [(("1 um", "5 um")), ("per_cell", "none"), ("0.2", "0.4")]
    assert len(drawn) == 4
    projection = next(v for k, v in drawn.items() if "wave2" in k)
    assert projection[0] == ticks and projection[1] == 3.0 and projection[3] == (0, 2, 0)
    assert projection[2] == "pins, wave 2: printed targets (25.000% not ruled out)"
    assert drawn["sobol"] == (["wt.distance", "wt.polarity"], [[0.5, 0.01, 0.2], [0.0, 0.0, 0.0]],
                              [[0.6, 0.05, 0.1], [0.09, 0.02, 0.0]], "pins: Sobol' indices")
    # every wave's held-out errors of an output, together
    assert drawn["validation"] == ({"wt.distance": [0.5, -2.5, 1.0]}, "pins: held-out runs, every wave")
    assert "# What would it take?" in (docs / "calibration.md").read_text()


def test_the_cost_in_hours_and_minutes_and_where_the_waves_stop(cal, tmp_path, monkeypatch):
    monkeypatch.setattr(doc, "versions", lambda: {"git_commit": "abc"})
    study = study_of(cal, tmp_path, wall_s=603.6)
    w1, w2 = study.match.waves
    # stopped after a third wave, nothing left
    three = [w1, replace(w2, complete=True), replace(w2, number=3, kept=np.zeros(4, dtype=bool), complete=True)]
    study = replace(study, match=replace(study.match, waves=three, exhausted=True), with_counterfactual=[0.5, 0.25, 0.0])
    for run, wall in zip(cal.sweep("wave1", cal.experiments[0], DESIGN).runs, (18000.0, 18021.6)):
        (tmp_path / "runs" / "wave1" / run.name).mkdir(parents=True)
        (tmp_path / "runs" / "wave1" / run.name / "summary.json").write_text(json.dumps({"wall_s": wall}))
    figs = {"wave1": "1", "wave2": "2", "wave3": "3", "sobol": "s", "validation": "v"}
    page = doc.markdown(study, tmp_path / "out", figs).splitlines()
    assert any(line.startswith("The waves stop after wave 3: nothing was left") for line in page)
    # 36021.6 s = 10.006 core-hours; 603.6 s = 10.06 min
    cost = next(line for line in page if line.startswith("2 runs of the waves on disk"))
    assert "mean wall time a run 18011 s, longest 18022 s, 10.01 core-hours in all" in cost
    assert cost.endswith("This call took 10.1 min.")
    # on 128 workers every wave takes its longest run, 18021.6 s = 5.006 h
    assert "| 128 | 5.01 | 5.01 | 5.01 |" in page
