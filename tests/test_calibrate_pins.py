"""Pins of coupling/studies/calibrate.py (issue 36): which targets enter, how a run's summary and the
emulators' means become numbers, the seed spread, the waves' checks and the study's end, on a small
calibration whose run folders are written by hand (tests/test_calibrate_study.py's fake_run) and on
emulators that predict what they are told.  Every expectation is worked out in the comments."""

from __future__ import annotations

import json
import math
import os
from dataclasses import replace
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from llpmodel.coupling.cases.calibration import load_calibration
from llpmodel.coupling.cases.case import CaseError
from llpmodel.coupling.stats.design import Space
from llpmodel.coupling.stats.history import Match, Wave
from llpmodel.coupling.studies import calibrate, sweep
from llpmodel.coupling.studies.calibrate import (Runs, check_points, conclusion_ratios, least_implausible,
                                                 observations, outputs_of, printed, run_outputs, space_of,
                                                 variant_text)
from llpmodel.coupling.studies.robustness import EXPERIMENTS

from .test_calibrate_study import day_um, fake_run

TEXT = """
[calibration]
seed = 3
points = [10, 8]
holdout = 5
replicates = {replicates}
{seeds}
checks = 2
[fidelity]
"run.snapshots" = 1
[experiments.wt]
case = "wt"
hours = 1
[experiments.dkk1]
case = "dkk1"
hours = 1
counterfactual = "a labelled counterfactual"
[inputs.alpha_c]
keys = ["mech.activation.alpha_c"]
range = [1, 5]
unit = "um"
[inputs.c4_reading]
keys = ["coupling.c4_reading"]
levels = ["per_cell", "none"]
[inputs.contrast]
keys = ["chem.polarity.contrast"]
range = [0.2, 0.4]
[targets.wt_distance]
experiment = "wt"
output = "distance"
value = 1800
observation = "5 %"
discrepancy = "10 %"
[targets.wt_polarity]
experiment = "wt"
output = "polarity"
value = 2.0
observation = "0.3 h"
discrepancy = "0.4 h"
[targets.dkk1_polarity]
experiment = "dkk1"
output = "polarity"
value = 3.0
observation = "0.3 h"
discrepancy = "0.4 h"
"""


@pytest.fixture
def cal(tmp_path):
    path = tmp_path / "pins.toml"
    path.write_text(TEXT.format(replicates=0, seeds=""))
    return load_calibration(path)


@pytest.fixture
def replicated(tmp_path):
    path = tmp_path / "replicated.toml"
    path.write_text(TEXT.format(replicates=2, seeds="replicate_seeds = [1]"))
    return load_calibration(path)


def test_the_shares_and_the_indices_are_measured_on_the_documented_samples():
    # docs/calibration.md: the shares on 2**14 Sobol' points of the cube, the indices from 2**12 base points
    assert (calibrate.SAMPLE_M, calibrate.SOBOL_M) == (14, 12)
    assert calibrate.DISCREPANCY_FACTORS == (0.5, 1.0, 2.0, 4.0)


def test_the_space_the_outputs_and_the_targets_that_enter(cal):
    space = space_of(cal)
    assert space == Space(("alpha_c", "c4_reading", "contrast"), (0, 2, 0))
    # every experiment's distance and stress, then the polarity of each experiment a target asks it of
    assert outputs_of(cal) == ["wt.distance", "wt.stress", "dkk1.distance", "dkk1.stress", "wt.polarity",
                               "dkk1.polarity"]
    # the printed model's targets: not dkk1's, whose experiment is a counterfactual
    assert [t.name for t in printed(cal)] == ["wt_distance", "wt_polarity"]
    obs = observations(cal.targets)
    # distance in log, its relative sds as log(1 + s); polarity in hours
    assert (obs[0].name, obs[0].output, obs[0].z) == ("wt_distance", "wt.distance", math.log(1800.0))
    assert obs[0].variance == pytest.approx(math.log(1.05) ** 2 + math.log(1.1) ** 2, rel=1e-12)
    assert obs[1].output == "wt.polarity" and obs[1].z == 2.0 and obs[1].variance == pytest.approx(0.25)
    assert obs[2].name == "dkk1_polarity" and obs[2].output == "dkk1.polarity"


def summary(**over):
    """60 cycles of 60 s (600 steps of 6 s): an hour; 3 µm a cycle."""
    s = {"status": "complete", "case": "x", "per_cycle_bow_um": [3.0] * 60, "dt_s": 6.0, "steps": 600,
         "cycles": 60, "bow_displacement_um": 180.0, "polarity": {"time_h": 1.5},
         "per_cycle": {n: [250.0] * 60 for n in ("von_mises_llp", "von_mises_cells", "von_mises_ecm",
                                                  "pressure_llp")}}
    return {**s, **over}


def test_a_runs_outputs_by_hand():
    out = run_outputs(summary())
    # the day: 180 µm in the hour + 3 µm x the 1380 cycles left of 1440 = 4320 µm; stress 250 Pa
    assert out["distance"] == pytest.approx(math.log(4320.0), rel=1e-12)
    assert out["stress"] == pytest.approx(math.log(250.0), rel=1e-12) and out["polarity"] == 1.5
    # no distance (the day's bow at 0 or behind): no log of it
    still = run_outputs(summary(per_cycle_bow_um=[0.0] * 60, bow_displacement_um=0.0))
    assert math.isnan(still["distance"]) and still["stress"] == pytest.approx(math.log(250.0))
    back = run_outputs(summary(per_cycle_bow_um=[-1.0] * 60, bow_displacement_um=-60.0))
    assert math.isnan(back["distance"])
    # under a micrometre a day is still a distance: 0.5 / 24 µm in the hour + (0.5 / 1440) x 1380 = 0.5 µm
    short = run_outputs(summary(per_cycle_bow_um=[0.5 / 1440] * 60, bow_displacement_um=0.5 / 24))
    assert short["distance"] == pytest.approx(math.log(0.5), rel=1e-9)
    assert math.isnan(run_outputs(summary(polarity={"time_h": None}))["polarity"])
    assert math.isnan(run_outputs({k: v for k, v in summary().items() if k != "polarity"})["polarity"])
    for missing in (None, summary(status="failed"), {k: v for k, v in summary().items() if k != "status"}):
        assert all(math.isnan(v) for v in run_outputs(missing).values())
        assert sorted(run_outputs(missing)) == ["distance", "polarity", "stress"]


U = np.array([[0.5, 0.75, 0.0], [0.0, 0.25, 0.5], [0.25, 0.75, 0.999]])


def wave_runs(cal, label, e, u=U, seeds=(0,)):
    return list(cal.sweep(label, e, u, seeds).runs)


def test_a_waves_outputs_failures_and_counts(cal, tmp_path):
    out = tmp_path / "runs"
    runs = Runs(cal, out, None, lambda _: None)
    assert runs.folder(1) == out / "pins" / "wave1" and runs.folder("check") == out / "pins" / "check"
    wt, dkk1 = cal.experiments
    parent = runs.folder(1)
    for run in wave_runs(cal, "wave1", wt):
        fake_run(run, parent)
    first, second, _ = wave_runs(cal, "wave1", dkk1)
    fake_run(first, parent)
    fake_run(second, parent)
    failed = parent / second.name / "summary.json"
    failed.write_text(json.dumps({**json.loads(failed.read_text()), "status": "failed",
                                  "error": "a step did not converge (t = 120 s)"}))
    y, complete = runs(1, U)
    assert not complete                                  # dkk1's third run is missing
    assert list(y) == outputs_of(cal)
    # day_um of each run, in log: the hand-written folders' distances
    assert y["wt.distance"] == pytest.approx([math.log(day_um(r)) for r in wave_runs(cal, "wave1", wt)], rel=1e-12)
    assert y["wt.stress"] == pytest.approx([math.log(500.0)] * 3) and y["wt.polarity"].tolist() == [0.5] * 3
    assert y["dkk1.distance"][0] == pytest.approx(math.log(day_um(first))) and np.isnan(y["dkk1.distance"][1:]).all()
    # the failed run, at u = (0, 0.25, 0.5): alpha_c = 1 um, level 0 (per_cell), contrast 0.3
    assert runs.failed[1] == ["wave1-dkk1-1 (alpha_c = 1 um, c4_reading = per_cell, contrast = 0.3): "
                              "a step did not converge"]
    assert runs.made[1] == (5, 6)                        # 3 of wt, 2 of dkk1 (one failed), of 6
    # every run there: complete
    fake_run(wave_runs(cal, "wave1", dkk1)[2], parent)
    assert runs(1, U)[1] and runs.made[1] == (6, 6)
    # one missing that is not the last: still incomplete
    for name in ("summary.json", "config.json", "versions.json"):
        (parent / wave_runs(cal, "wave1", wt)[1].name / name).unlink()
    assert not runs(1, U)[1] and runs.made[1] == (5, 6)


def test_runs_are_made_on_the_client_except_those_that_failed(cal, tmp_path, monkeypatch):
    made = []
    monkeypatch.setattr(sweep, "run_all", lambda kind, todo, parent, client, log, label: made.append(
        (kind, [r.name for r in todo], parent, client, label)))
    runs = Runs(cal, tmp_path, "a client", print)
    wt = cal.experiments[0]
    failed = wave_runs(cal, "wave2", wt)[1]
    fake_run(failed, runs.folder(2))
    path = runs.folder(2) / failed.name / "summary.json"
    path.write_text(json.dumps({**json.loads(path.read_text()), "status": "failed", "error": "x"}))
    runs(2, U)
    assert made == [("run", ["wave2-wt-0", "wave2-wt-2", "wave2-dkk1-0", "wave2-dkk1-1", "wave2-dkk1-2"],
                     runs.folder(2), "a client", "wave2")]
    made.clear()
    Runs(cal, tmp_path, None, print)(2, U)              # no client: only what is on disk is read
    assert made == []


def test_the_seed_spread_by_hand(replicated, tmp_path):
    cal = replicated
    runs = Runs(cal, tmp_path, None, lambda _: None)
    assert runs.noise() == {}                          # wave 1 not designed yet: no replicates
    parent = runs.folder(1)
    for e in cal.experiments:
        for run in wave_runs(cal, "wave1", e) + wave_runs(cal, "replicates", e, U[:2], (1,)):
            fake_run(run, parent)
    y, complete = runs(1, U)
    assert complete and runs.made[1] == (10, 10)        # 2 x 3 design runs, 2 x 2 replicates
    assert np.array_equal(runs.replicate_u, U[:2])
    noise = runs.noise()
    # seed 1 goes 2 % further (day_um): two log distances log d, log d + log 1.02, whose variance
    # (ddof 1) is log(1.02)^2 / 2 at each replicated point; the stress (500 Pa) and polarity (0.5 h)
    # do not move: 0
    assert sorted(noise) == ["dkk1.distance", "dkk1.polarity", "dkk1.stress", "wt.distance", "wt.polarity",
                             "wt.stress"]
    assert noise["wt.distance"] == pytest.approx(math.log(1.02) ** 2 / 2, rel=1e-9)
    assert noise["dkk1.distance"] == pytest.approx(math.log(1.02) ** 2 / 2, rel=1e-9)
    assert noise["wt.stress"] == pytest.approx(0.0, abs=1e-24) and noise["wt.polarity"] == 0.0
    # a point whose replicate failed has one value: only the other point's spread enters; where no
    # point has two, the output has none
    rep = wave_runs(cal, "replicates", cal.experiments[0], U[:2], (1,))[0]
    path = parent / rep.name / "summary.json"
    path.write_text(json.dumps({**json.loads(path.read_text()), "status": "failed", "error": "x"}))
    assert runs.noise()["wt.distance"] == pytest.approx(math.log(1.02) ** 2 / 2, rel=1e-9)
    rep = wave_runs(cal, "replicates", cal.experiments[0], U[:2], (1,))[1]
    path = parent / rep.name / "summary.json"
    path.write_text(json.dumps({**json.loads(path.read_text()), "status": "failed", "error": "x"}))
    assert "wt.distance" not in runs.noise() and "dkk1.distance" in runs.noise()


def test_the_seed_spread_of_points_that_differ(replicated, tmp_path):
    """Each replicated point is compared with its own seed-0 run: point 0's replicate set 5 % further and
    point 1's 1 %, the spreads are log(1.05)^2 / 2 and log(1.01)^2 / 2, and their mean enters."""
    cal = replicated
    runs = Runs(cal, tmp_path, None, lambda _: None)
    parent = runs.folder(1)
    wt = cal.experiments[0]
    for e in cal.experiments:
        for run in wave_runs(cal, "wave1", e) + wave_runs(cal, "replicates", e, U[:2], (1,)):
            fake_run(run, parent)
    runs(1, U)
    base = wave_runs(cal, "wave1", wt)
    for i, (rep, factor) in enumerate(zip(wave_runs(cal, "replicates", wt, U[:2], (1,)), (1.05, 1.01))):
        path = parent / rep.name / "summary.json"
        s = json.loads(path.read_text())
        day = day_um(base[i]) * factor
        path.write_text(json.dumps({**s, "per_cycle_bow_um": [day / 1440.0] * 60, "bow_displacement_um": day / 24}))
    want = (math.log(1.05) ** 2 / 2 + math.log(1.01) ** 2 / 2) / 2
    assert runs.noise()["wt.distance"] == pytest.approx(want, rel=1e-9)


def test_the_full_fidelity_check_of_a_point_by_hand(cal, tmp_path):
    runs = Runs(cal, tmp_path, None, lambda _: None)
    points = U[:2]
    wt, dkk1 = cal.experiments
    parent = runs.folder("check")
    for e in cal.experiments:
        for run in [*cal.sweep("check-screen", e, points).runs, *cal.sweep("check-full", e, points, full=True).runs]:
            fake_run(run, parent)
    full = list(cal.sweep("check-full", dkk1, points, full=True).runs)[1]
    path = parent / full.name / "summary.json"
    path.write_text(json.dumps({**json.loads(path.read_text()), "status": "failed", "error": "x",
                                "t_s": [0.0, 1800.0, 5400.0], "bow_displacement_um": 42.0}))
    missing = list(cal.sweep("check-screen", wt, points).runs)[1]
    for name in ("summary.json", "config.json", "versions.json"):
        (parent / missing.name / name).unlink()
    rows = runs.check(points)
    assert len(rows) == 2 and np.array_equal(rows[0]["u"], points[0])
    assert rows[0]["inputs"] == {"alpha_c": 3.0, "c4_reading": "none", "contrast": 0.2}
    screen = day_um(list(cal.sweep("check-screen", wt, points).runs)[0])
    # the whole day at the case's fidelity goes 0.9 as far (day_um); both at 500 Pa
    assert rows[0]["wt"]["screening"] == pytest.approx((screen, 500.0), rel=1e-12)
    assert rows[0]["wt"]["full"] == pytest.approx((0.9 * screen, 500.0), rel=1e-12)
    assert rows[0]["wt"]["made"] == (True, True) and rows[0]["wt"]["reached"] == (None, None)
    # point 2: wt's screening run is not there; dkk1's full day failed at 1.5 h, 42 µm
    assert rows[1]["wt"]["screening"] is None and rows[1]["wt"]["made"] == (False, True)
    assert rows[1]["wt"]["reached"] == (None, None)
    assert rows[1]["dkk1"]["full"] is None and rows[1]["dkk1"]["made"] == (True, True)
    assert rows[1]["dkk1"]["reached"] == (None, (1.5, 42.0))


#: twelve sample points along the first input, x = i / 12; level 0 of c4_reading (snapped to 0.25)
SAMPLE = np.column_stack([np.arange(12) / 12, np.full(12, 0.1), np.zeros(12)])
SPACE = Space(("alpha_c", "c4_reading", "contrast"), (0, 2, 0))


def match_of(score, emulators=None, kept=None, observations_=(), noise=None, waves=None, exhausted=False):
    score = np.asarray(score, dtype=float)
    wave = Wave(1, SAMPLE[:4], "the whole input space", dict(emulators or {}), {},
                score < 3.0 if kept is None else kept, score)
    return Match(SPACE, observations_, 3.0, SAMPLE, waves or [wave], SAMPLE[:4], {}, noise or {}, exhausted)


def test_the_check_points_by_hand():
    # ten left (POOL x 2): from the least implausible, x = 5/12, the region's farthest are x = 0 and
    # x = 10/12, 5/12 away both: the first of the region in sample order, x = 0
    score = [1, 1, 1, 1, 1, 0, 1, 1, 1, 5, 0.5, 5]
    assert check_points(match_of(score), 2).tolist() == [[5 / 12, 0.25, 0.0], [0.0, 0.25, 0.0]]
    # three left (0, 1 and 3; 10 at the cut-off is out), fewer than ten: the ten least implausible, 3,
    # 0, 1, 10, 2, 4, ..., 8; from x = 3/12 the farthest of them is x = 10/12
    score = [1, 2, 4, 0.5, 6, 6, 6, 6, 6, 6, 3, 9]
    assert check_points(match_of(score), 2).tolist() == [[0.25, 0.25, 0.0], [10 / 12, 0.25, 0.0]]
    # none left: the same ten
    assert check_points(match_of(np.add(score, 3)), 2).tolist() == [[0.25, 0.25, 0.0], [10 / 12, 0.25, 0.0]]
    # nine left and x = 0 at the cut-off (out): the ten least implausible in their order, 5, 10, 1, ...,
    # 8, 0; from x = 5/12 the first of the two farthest (x = 0 and 10/12) in that order is x = 10/12
    score = [3, 1, 1, 1, 1, 0, 1, 1, 1, 5, 0.5, 5]
    assert check_points(match_of(score), 2).tolist() == [[5 / 12, 0.25, 0.0], [10 / 12, 0.25, 0.0]]


class FakeEm:
    """An emulator whose mean at x is ``f(x)``, with no variance and no noise."""

    noise = 0.0

    def __init__(self, f):
        self.f = f

    def predict(self, u):
        return self.f(u), np.zeros(len(u))


def test_the_least_implausible_point_is_of_the_region_left(cal):
    em = {"wt.polarity": FakeEm(lambda u: 2.0 + u[:, 0])}
    polarity = printed(cal)[1:]
    # wt_polarity: |2 - (2 + x)| / 0.5 = 2x; least at x = 0
    i, most = least_implausible(match_of(np.zeros(12), em, kept=np.zeros(12, dtype=bool)), polarity)
    assert (i, most) == (0, 0.0)
    # only x = 4/12 .. 6/12 left: the least of them, 2 x 4/12
    kept = np.isin(np.arange(12), [4, 5, 6])
    i, most = least_implausible(match_of(np.zeros(12), em, kept=kept), polarity)
    assert i == 4 and most == pytest.approx(8 / 12, rel=1e-12)


def test_conclusion_ratios_from_emulated_logs_by_hand():
    logs = {f"{k}.distance": math.log(v) for k, v in {
        "wt": 100.0, "dkk1": 80.0, "apc": 40.0, "su5402": 50.0, "leaders_r18": 30.0, "leaders_front": 60.0,
        "reversed_r1_r5": 45.0}.items()}
    logs.update({f"{k}.stress": math.log(v) for k, v in {"wt": 200.0, "dkk1": 250.0, "apc": 600.0,
                                                          "su5402": 500.0}.items()})
    logs["wt.polarity"] = 2.5
    means = {k: np.array([v]) for k, v in logs.items()}
    got = {k: float(v[0]) for k, v in conclusion_ratios(None, means).items()}
    assert got == pytest.approx({
        "C1: min(wt, dkk1) / max(apc, SU5402) distance": 80 / 50,
        "C2: min(apc, SU5402) / max(wt, dkk1) stress": 500 / 250,
        "C3: r18 / wt distance": 30 / 100,
        "C3: r14-r18 / wt distance": 60 / 100,
        "C4: reversed r1-r5 / r14-r18 distance": 45 / 60,
        "C5: wt polarity (h)": 2.5}, rel=1e-12)
    # a conclusion whose experiments are not all emulated is left out
    del means["su5402.distance"], means["leaders_r18.distance"], means["wt.polarity"]
    assert list(conclusion_ratios(None, means)) == ["C4: reversed r1-r5 / r14-r18 distance"]
    del means["reversed_r1_r5.distance"]
    assert conclusion_ratios(None, means) == {}
    # exactly the experiments a conclusion needs, no others
    for names, wanted in (
            (("wt", "dkk1", "apc", "su5402"), ["C1: min(wt, dkk1) / max(apc, SU5402) distance",
                                               "C2: min(apc, SU5402) / max(wt, dkk1) stress"]),
            (("wt", "leaders_r18", "leaders_front"), ["C3: r18 / wt distance", "C3: r14-r18 / wt distance"]),
            (("leaders_front", "reversed_r1_r5"), ["C4: reversed r1-r5 / r14-r18 distance"])):
        exact = {f"{n}.{o}": np.array([logs.get(f"{n}.{o}", 0.0)]) for n in names for o in ("distance", "stress")}
        assert list(conclusion_ratios(None, exact)) == wanted
    only = {"leaders_front.distance": means["leaders_front.distance"], "wt.distance": means["wt.distance"]}
    assert list(conclusion_ratios(None, only)) == []


def test_the_variant_is_a_sweep_file_by_hand(cal):
    # u = (0.5, 0.75, 0.5): alpha_c 3 um, level 1 (none), contrast 0.3 (a number: written as one)
    text = variant_text(cal, np.array([0.5, 0.75, 0.5]), 1.234, 2)
    assert text.splitlines() == [
        "# Calibrated variant of pins.toml (llp calibrate; docs/calibration.md): NOT the ledger's default.",
        "# The least implausible point of the region the printed targets leave after wave 2 (largest",
        "# implausibility 1.23), written by llp calibrate; run: llp sweep <this file>.",
        "[sweep]",
        'description = "Calibrated variant (pins): the twelve experiments at the least implausible point"',
        'ledger = "K1-K6"',
        'note = "A labelled variant: one setting for all experiments, history-matched to Sec. 3.2; the Fig. 5 '
        'runs are blind predictions"',
        "base = [" + ", ".join(f'"{e}"' for e in EXPERIMENTS) + "]",
        'kind = "run"', "seeds = 1", "", "[set]", '"run.snapshots" = 1',
        '"mech.activation.alpha_c" = "3 um"', '"coupling.c4_reading" = "none"', '"chem.polarity.contrast" = 0.3',
        "", "[[runs]]"]
    assert text.endswith("[[runs]]\n")


def two_targets(cal):
    """Emulators of the two polarity targets (sd 0.5 h each): I_wt = 4.4 x, I_dkk1 = 4.4 (1 - x)."""
    return {"wt.polarity": FakeEm(lambda u: 2.0 + 2.2 * u[:, 0]),
            "dkk1.polarity": FakeEm(lambda u: 3.0 + 2.2 * (1.0 - u[:, 0]))}


def test_the_studys_shares_alone_in_pairs_and_with_scaled_tolerances_by_hand(cal, monkeypatch):
    asked = {}

    def sobol(f, names, m, seed):
        asked.update(names=names, m=m, seed=seed, f=f(np.array([[0.5, 0.25, 0.0]])))
        return {"indices": "of f"}

    monkeypatch.setattr(calibrate, "sobol_indices", sobol)
    cal = cal.__class__(**{**cal.__dict__, "targets": tuple(t for t in cal.targets if t.output == "polarity")})
    ems = two_targets(cal)
    x = SAMPLE[:, 0]
    # the waves' match is of the printed target alone: 4.4 x < 3 for x <= 8/12 (2.93; 9/12 gives 3.3)
    match = match_of(4.4 * x, ems, noise={})
    study = calibrate.analyse(cal, match, "runs", 12.5, ["checks"], {"variant": 1})
    assert asked == {"names": SPACE.names, "m": calibrate.SOBOL_M, "seed": 3,
                     "f": {"wt.polarity": pytest.approx([3.1]), "dkk1.polarity": pytest.approx([4.1]),
                           "C5: wt polarity (h)": pytest.approx([3.1])}}
    assert study.sobol == {"indices": "of f"} and study.wall_s == 12.5 and study.checks == ["checks"]
    assert study.variant == {"variant": 1} and study.runs == "runs"
    # dkk1 alone: 4.4 (1 - x) < 3 for x >= 4/12 (2.93): 8 of 12; both: x = 4/12 .. 8/12, 5 of 12
    assert study.alone == pytest.approx({"wt_polarity": 9 / 12, "dkk1_polarity": 8 / 12})
    assert study.pairs == pytest.approx({("wt_polarity", "dkk1_polarity"): 5 / 12})
    assert study.with_counterfactual == pytest.approx([5 / 12])
    # least alone: wt 0 at x = 0; dkk1 4.4 / 12 at x = 11/12; the pair max(4.4 x, 4.4 (1 - x)), least
    # at x = 1/2: 2.2
    assert study.alone_min == pytest.approx({"wt_polarity": 0.0, "dkk1_polarity": 4.4 / 12})
    assert study.pair_min == pytest.approx({("wt_polarity", "dkk1_polarity"): 2.2})
    # the printed target with its discrepancy sd x f: sd sqrt(0.3^2 + (0.4 f)^2); I = 2.2 x / sd
    # f = 0.5: sd 0.361, I = 6.10 x < 3 for x <= 5/12 (2.54; 6/12 gives 3.05): 6 of 12
    # f = 1: 9 of 12; f = 2: sd 0.854, I <= 2.36 everywhere; f = 4 likewise
    assert study.discrepancy_scaled == pytest.approx({0.5: 6 / 12, 1.0: 9 / 12, 2.0: 1.0, 4.0: 1.0})
    # the best point of the printed target: x = 0 (I 0) in the region x <= 8/12; of every target, the
    # least max(4.4 x, 4.4 (1 - x)) in it: x = 6/12 (2.2)
    best = study.best["printed"]
    assert best["u"].tolist() == [0.0, 0.25, 0.0] and best["max_implausibility"] == 0.0
    assert best["implausibility"] == pytest.approx({"wt_polarity": 0.0, "dkk1_polarity": 4.4})
    assert best["means"] == pytest.approx({"wt.polarity": 2.0, "dkk1.polarity": 5.2})
    assert best["inputs"] == {"alpha_c": 1.0, "c4_reading": "per_cell", "contrast": 0.2}
    every = study.best["every"]
    assert every["u"].tolist() == [0.5, 0.25, 0.0] and every["max_implausibility"] == pytest.approx(2.2)
    assert every["inputs"] == {"alpha_c": 3.0, "c4_reading": "per_cell", "contrast": 0.2}


def test_the_share_with_every_target_accumulates_over_the_waves(cal, monkeypatch):
    monkeypatch.setattr(calibrate, "sobol_indices", lambda *a: {})
    cal = cal.__class__(**{**cal.__dict__, "targets": tuple(t for t in cal.targets if t.output == "polarity")})
    x = SAMPLE[:, 0]
    # wave 1 emulates only wt (dkk1's target rules nothing out): 9 of 12; wave 2 both: 5 of 12; a wave 3
    # whose emulators leave everything cannot bring back what wave 2 ruled out
    ems = two_targets(cal)
    flat = {"wt.polarity": FakeEm(lambda u: np.full(len(u), 2.0)), "dkk1.polarity": FakeEm(lambda u: np.full(len(u), 3.0))}
    waves = [Wave(k, SAMPLE[:4], "", e, {}, np.ones(12, dtype=bool), np.zeros(12))
             for k, e in ((1, {"wt.polarity": ems["wt.polarity"]}), (2, ems), (3, flat))]
    match = match_of(4.4 * x, waves=waves)
    assert calibrate.analyse(cal, match, None, 0.0, [], {}).with_counterfactual == pytest.approx([9 / 12, 5 / 12, 5 / 12])


def test_calibrate_runs_the_match_of_the_printed_targets_then_checks_only_when_done(cal, tmp_path, monkeypatch):
    seen = {}

    def history_match(simulate, space, obs, points, waves, cutoff, seed, holdout, sample_m, noise, log):
        seen.update(simulate=simulate, space=space, obs=obs, points=points(1), waves=waves, cutoff=cutoff,
                    seed=seed, holdout=holdout, sample_m=sample_m, noise=noise, log=log)
        return seen["match"]

    monkeypatch.setattr(calibrate, "history_match", history_match)
    monkeypatch.setattr(calibrate.Runs, "check", lambda self, points: ["checked", points.tolist()])
    monkeypatch.setattr(calibrate, "run_variant", lambda cal, match, runs, variants: {"variant": variants})
    monkeypatch.setattr(calibrate, "analyse", lambda cal, match, runs, wall_s, checks, variant: (checks, variant))
    clock = iter(np.arange(100.0, 200.0, 2.5))
    monkeypatch.setattr(calibrate, "time", SimpleNamespace(perf_counter=lambda: float(next(clock))))
    score = [1, 1, 1, 1, 1, 0, 1, 1, 1, 5, 0.5, 5]
    em = {"wt.distance": FakeEm(lambda u: np.zeros(len(u)))}

    def waves(*complete):
        return [Wave(k + 1, SAMPLE[:4], "", em, {}, np.asarray(score) < 3, np.asarray(score, dtype=float), c)
                for k, c in enumerate(complete)]

    log = lambda _: None                                              # noqa: E731
    seen["match"] = match_of(score, waves=waves(True, True))
    checks, variant = calibrate.calibrate(cal, tmp_path, 2, log=log, variants=tmp_path / "v")
    assert isinstance(seen["simulate"], Runs) and seen["space"] == space_of(cal)
    assert seen["obs"] == observations(printed(cal)) and seen["points"] == 10 and seen["waves"] == 2
    assert (seen["cutoff"], seen["seed"], seen["holdout"], seen["sample_m"]) == (3.0, 3, 5, calibrate.SAMPLE_M)
    assert seen["noise"] == seen["simulate"].noise and seen["log"] is log
    # the two waves asked for, complete: the checks (cal.checks = 2 points of the region) and the variant
    assert checks == ["checked", [[5 / 12, 0.25, 0.0], [0.0, 0.25, 0.0]]] and variant == {"variant": tmp_path / "v"}
    assert calibrate.calibrate(cal, tmp_path, 2, log=log)[1] == {}           # no variants folder: no variant
    # fewer waves than asked, or the last incomplete: not done, neither made
    for match in (match_of(score, waves=waves(True)), match_of(score, waves=waves(True, False)),
                  match_of(score, waves=waves(True, False), exhausted=True)):
        seen["match"] = match
        assert calibrate.calibrate(cal, tmp_path, 2, log=log, variants=tmp_path) == ([], {})
    # stopped early because nothing was left: done
    seen["match"] = match_of(score, waves=waves(True, True), exhausted=True)
    assert calibrate.calibrate(cal, tmp_path, 5, log=log, variants=tmp_path)[1] == {"variant": tmp_path}
    # three waves, the last incomplete: not done
    seen["match"] = match_of(score, waves=waves(True, True, False))
    assert calibrate.calibrate(cal, tmp_path, 3, log=log, variants=tmp_path) == ([], {})
    # the study's wall time: from before the match to after the checks and the variant, 2.5 s here
    monkeypatch.setattr(calibrate, "analyse", lambda cal, match, runs, wall_s, checks, variant: wall_s)
    seen["match"] = match_of(score, waves=waves(True, True))
    assert calibrate.calibrate(cal, tmp_path, 2, log=log) == 2.5
    monkeypatch.setattr(calibrate, "analyse", lambda cal, match, runs, wall_s, checks, variant: (checks, variant))
    # no checks asked: none made
    seen["match"] = match_of(score, waves=waves(True, True))
    nochecks = cal.__class__(**{**cal.__dict__, "checks": 0})
    assert calibrate.calibrate(nochecks, tmp_path, 2, log=log)[0] == []
    # wave 1 without a run to emulate: refused, naming the folder
    seen["match"] = match_of(score, waves=[Wave(1, SAMPLE[:4], "", {}, {}, None, None, False)])
    with pytest.raises(CaseError, match=rf"^--out {tmp_path}: holds no complete run of .*pins\.toml's wave 1 "
                                        rf"\({tmp_path / 'pins' / 'wave1'}\); nothing written"):
        calibrate.calibrate(cal, tmp_path, 2, log=log)
    # the design limit is checked before anything
    seen.clear()
    with pytest.raises(CaseError, match="^waves = 1000: "):
        calibrate.calibrate(cal, tmp_path, 1000, log=log)
    assert seen == {}


def test_the_variant_is_written_once_run_and_judged(cal, tmp_path, monkeypatch):
    from llpmodel.coupling.studies import robustness

    made = []
    monkeypatch.setattr(sweep, "run_sweep", lambda plan, parent, client, log: made.append((plan.name, parent, client)))
    monkeypatch.setattr(robustness, "estimates", lambda plan, parent, over: {"read": (plan.name, parent, over)})
    monkeypatch.setattr(robustness, "verdicts", lambda e: {"judged": e})
    em = {"wt.polarity": FakeEm(lambda u: 2.0 + u[:, 0])}
    # the third of three waves leaves x = 4/12 .. 6/12; the least implausible of them for the printed
    # targets (wt_polarity: 2x) is x = 4/12
    kept = np.isin(np.arange(12), [4, 5, 6])
    first = Wave(1, SAMPLE[:4], "", {}, {}, np.ones(12, dtype=bool), np.zeros(12))
    middle = replace(first, number=2)
    second = Wave(3, SAMPLE[:4], "", em, {}, kept, np.where(kept, 1.0, 5.0))
    match = match_of(np.zeros(12), waves=[first, middle, second])
    runs = Runs(cal, tmp_path / "out", "a client", print)
    variants = tmp_path / "cases" / "variants"                       # neither folder there yet
    got = calibrate.run_variant(cal, match, runs, variants)
    path = variants / "calibrated_pins.toml"
    u = np.array([4 / 12, 0.25, 0.0])
    assert got["path"] == path and got["u"].tolist() == u.tolist()
    assert path.read_text() == variant_text(cal, u, 2 * 4 / 12, 3) and sorted(os.listdir(variants)) == [path.name]
    assert got["inputs"] == {"alpha_c": pytest.approx(1 + 4 * 4 / 12), "c4_reading": "per_cell", "contrast": 0.2}
    # the twelve experiments under it, in <out>/<calibration>, on the client; then read and judged
    parent = tmp_path / "out" / "pins"
    assert made == [("calibrated_pins", parent, "a client")]
    assert got["estimates"] == {"read": ("calibrated_pins", parent, {})}
    assert got["verdicts"] == {"judged": got["estimates"]}
    # the same text: the file is left as it is; another: replaced
    os.utime(path, (1000.0, 1000.0))
    calibrate.run_variant(cal, match, Runs(cal, tmp_path / "out", None, print), variants)
    assert path.stat().st_mtime == 1000.0 and len(made) == 1          # no client: nothing run
    path.write_text("# an older variant\n")
    calibrate.run_variant(cal, match, runs, variants)
    assert path.read_text() == variant_text(cal, u, 2 * 4 / 12, 3) and sorted(os.listdir(variants)) == [path.name]
    # nothing left: no variant
    gone = match_of(np.zeros(12), waves=[first, middle, replace(second, kept=np.zeros(12, dtype=bool))])
    assert calibrate.run_variant(cal, gone, runs, tmp_path / "elsewhere") == {}
    assert not (tmp_path / "elsewhere").exists()


def test_a_point_at_the_cut_off_is_ruled_out_in_every_share_of_the_study(cal, monkeypatch):
    monkeypatch.setattr(calibrate, "sobol_indices", lambda *a: {})
    # sd 1 h exactly (observation 0, discrepancy 1 h): emulated 3 h from the target everywhere, I = 3
    targets = tuple(replace(t, observation=0.0, discrepancy=1.0) for t in cal.targets if t.output == "polarity")
    cal = replace(cal, targets=targets)
    ems = {"wt.polarity": FakeEm(lambda u: np.full(len(u), 5.0)), "dkk1.polarity": FakeEm(lambda u: np.full(len(u), 6.0))}
    study = calibrate.analyse(cal, match_of(np.full(12, 3.0), ems), None, 0.0, [], {})
    assert study.with_counterfactual == [0.0] and study.alone == {"wt_polarity": 0.0, "dkk1_polarity": 0.0}
    assert study.pairs == {("wt_polarity", "dkk1_polarity"): 0.0} and study.discrepancy_scaled[1.0] == 0.0
