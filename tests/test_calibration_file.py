"""Calibration files (coupling/cases/calibration.py): the shipped one loads, bad ones are refused in one
line naming the file, the key and the value, by the loader and by ``llp calibrate`` (exit 2)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from llpmodel.coupling.cases.calibration import CALIBRATION_DIR, load_calibration
from llpmodel.coupling.cases.case import CaseError
from llpmodel.coupling.cli import main

SHIPPED = CALIBRATION_DIR / "sec32.toml"


def test_shipped_file_loads_with_its_inputs_and_targets():
    cal = load_calibration(SHIPPED)
    assert [i.name for i in cal.inputs] == ["E_ecm", "alpha_c", "alpha_uc_max", "phase_lag", "friction",
                                            "contrast", "c4_reading", "idle_rows"]
    assert {t.name for t in cal.targets if t.counterfactual} == {"dkk1_distance", "dkk1_stress"}
    e = {i.name: i for i in cal.inputs}
    # the unit cube's ends are the ranges' ends; log inputs are log-uniform between them
    assert e["E_ecm"].value(0.0) == pytest.approx(100.0) and e["E_ecm"].value(0.5) == pytest.approx(1000.0)
    assert e["alpha_c"].value(0.25) == pytest.approx(2.0)
    assert e["c4_reading"].value(0.3) == "llp_mean" and e["idle_rows"].value(0.99) == "anchored"
    for inp in cal.inputs:
        for u in (0.1, 0.6):
            v = inp.value(u)
            assert inp.value(inp.unit_of(v)) == (v if inp.categorical else pytest.approx(v))
    over = cal.overrides(np.full(len(cal.inputs), 0.5))
    assert over["mech.mechanics.mu_f"] == over["mech.mechanics.mu_r"] == "1e+08 Pa s/m^2"
    t = {t.name: t for t in cal.targets}
    # relative sds in log: 5 % and 10 % -> log(1.05)^2 + log(1.1)^2; polarity in hours
    assert t["wt_distance"].variance == pytest.approx(math.log(1.05) ** 2 + math.log(1.1) ** 2)
    assert t["wt_polarity"].variance == pytest.approx(2 * 0.25 ** 2) and t["wt_polarity"].z == 2.0


def test_a_design_point_is_a_run_of_every_experiment():
    cal = load_calibration(SHIPPED)
    u = np.array([[0.5, 0.25, 0.0, 0.0, 0.5, 0.5, 0.9, 0.1]])
    runs = {e.name: cal.sweep("wave1", e, u).runs[0] for e in cal.experiments}
    assert runs["wt"].name == "wave1-wt-0" and runs["dkk1"].case.coupling.polarity_time == 3 * 3600.0
    case = runs["apc"].case
    assert case.mech.params.ecm.E == pytest.approx(1.0)                 # kPa
    assert case.mech.activation.strain_c == pytest.approx(2.0 / 10.0)   # alpha_c over the 10-um cell
    assert case.coupling.c4_reading == "none" and case.mech.activation.idle_rows == "uncoordinated"
    assert case.mech.geometry.mesh_size == 1.5 and case.duration == 3 * 3600.0


BAD = [
    ('keys = ["mech.mechanics.E_ecm"]', 'keys = ["mech.mechanics.E_nope"]', "inputs.E_ecm on experiments.wt"),
    ("range = [1, 5]", "range = [5, 5]", "inputs.alpha_c.range = [5, 5]: is empty"),
    ("range = [1, 5]", "range = [5, 1]", "inputs.alpha_c.range = [5, 1]: lower > upper"),
    ("range = [100, 1e4]", "range = [0, 1e4]", "a log scale needs a lower end > 0"),
    ('levels = ["per_cell", "llp_mean", "front_mean", "none"]', 'levels = ["per_cell", "bogus"]',
     "inputs.c4_reading on experiments.wt"),
    # a later input's refused low end, named as its own (each input's corners held the others at their
    # low ends, so every input's points failed and the first input, E_ecm, was blamed)
    ("range = [0.2, 0.4]", "range = [-0.2, 0.4]", "inputs.contrast on experiments.wt"),
    ('levels = ["uncoordinated", "passive", "anchored"]', 'levels = ["uncoordinated"]',
     "inputs.idle_rows.levels = ['uncoordinated']: must list at least two"),
    ('value = 193\nobservation = "5 %"\n', "value = 193\n", "targets.apc_distance.observation: missing"),
    ('value = 2.0\nobservation = "0.25 h"', 'value = 2.0\nobservation = "5 %"',
     "targets.wt_polarity.observation = '5 %': give the standard deviation of a polarity as \"0.25 h\""),
    ('value = 2480\nobservation = "5 %"', 'value = 2480\nobservation = 5', "targets.wt_distance.observation = 5"),
    ('experiment = "apc"\noutput = "distance"', 'experiment = "nope"\noutput = "distance"',
     "targets.apc_distance.experiment = 'nope': not an experiment"),
    ('output = "distance"\nvalue = 415', 'output = "speed"\nvalue = 415', "targets.su5402_distance.output = 'speed'"),
    ('case = "apc"', 'case = "no_such_case"', "experiments.apc.case = 'no_such_case': no such coupled case"),
    ("points = [32, 20]", "points = [32, 2]", "calibration.points = 2: must be a whole number >= 4"),
    ("replicates = 2 ", "replicates = 40 ", "calibration.replicates = 40: more than wave 1's 32 points"),
    ("[inputs.E_ecm]", "[inputs.E_ecm]\nwidth = 3", "inputs.E_ecm.width = 3: unknown key"),
    ("[fidelity]", "[fidelty]\n[fidelity]", "fidelty = {}: unknown table"),
    ('"run.snapshots" = 1', '"run.snapshots" = 1\n"chem.polarity.contrast" = 0.3',
     "fidelity.chem.polarity.contrast = 0.3: is an input too"),
]


def _bad_file(tmp_path: Path, old: str, new: str) -> Path:
    text = SHIPPED.read_text()
    assert old in text, old
    path = tmp_path / "cases" / "calibration" / "bad.toml"
    path.parent.mkdir(parents=True)
    # beside a copy of cases/variants, so that the dkk1 experiment's relative path resolves
    (tmp_path / "cases" / "variants").mkdir()
    for variant in (CALIBRATION_DIR.parent / "variants").glob("*.toml"):
        (tmp_path / "cases" / "variants" / variant.name).write_text(variant.read_text())
    path.write_text(text.replace(old, new, 1))
    return path


@pytest.mark.parametrize("old, new, says", BAD, ids=[b[2][:40] for b in BAD])
def test_bad_calibration_file_is_one_line(tmp_path, old, new, says):
    path = _bad_file(tmp_path, old, new)
    with pytest.raises(CaseError) as err:
        load_calibration(path)
    message = str(err.value)
    assert "\n" not in message and message.startswith(str(path)) and says in message, message


def test_llp_calibrate_refuses_a_bad_file_with_exit_2(tmp_path, capsys):
    path = _bad_file(tmp_path, "range = [1, 5]", "range = [5, 1]")
    assert main(["calibrate", str(path), "--no-run", "--docs", str(tmp_path / "docs"),
                 "--out", str(tmp_path / "runs")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "lower > upper" in err
    assert not (tmp_path / "docs").exists() and not (tmp_path / "runs").exists()


def test_llp_calibrate_names_an_unknown_calibration(tmp_path, capsys):
    assert main(["calibrate", "no_such_calibration", "--no-run", "--docs", str(tmp_path)]) == 2
    assert "no_such_calibration" in capsys.readouterr().err


#: faults refused by the key the file spells (not blamed on the first input, nor on a sweep's key): the
#: message begins with the file and this
NAMED = [
    ('keys = ["chem.polarity.contrast"]', 'keys = ["mech.activation.alpha_c"]',
     "inputs.contrast.keys = ['mech.activation.alpha_c']: sets mech.activation.alpha_c, which inputs.alpha_c "
     "sets too"),
    ('keys = ["mech.mechanics.mu_f", "mech.mechanics.mu_r"]', 'keys = ["mech.mechanics.mu_f", "mech.mechanics.mu_f"]',
     "inputs.friction.keys = ['mech.mechanics.mu_f', 'mech.mechanics.mu_f']: lists mech.mechanics.mu_f twice"),
    ("range = [1, 5]", "range = [1, 1.000001]",
     "inputs.alpha_c.range = [1.0, 1.000001]: makes the same case of every experiment at both ends"),
    ("replicate_seeds = [1, 2]", "replicate_seeds = []",
     "calibration.replicate_seeds = []: replicates = 2 reruns wave 1's first points at these seeds"),
    ("replicate_seeds = [1, 2]", "", "calibration.replicate_seeds: missing: replicates = 2"),
    ("replicates = 2 ", "replicates = 0 ", "calibration.replicate_seeds = [1, 2]: unused"),
    ("points = [32, 20]", "points = [1000000000]",
     "calibration.points = [1000000000]: 1e+09 design points, past the limit of 1,000 (LLP_MAX_DESIGN_POINTS: "),
    ("points = [32, 20]", "points = [600, 500]", "calibration.points = [600, 500]: 1.1e+03 design points"),
    ('case = "apc"\nhours = 3', 'case = "apc"\nhours = 0.5',
     "experiments.apc.hours = 0.5: must be 1-24 h: a run's day (24 h, the targets') is extrapolated"),
    ('case = "apc"\nhours = 3', 'case = "apc"\nhours = 1e9', "experiments.apc.hours = 1000000000.0: must be 1-24 h"),
    ('dkk1_polarised.toml"\nhours = 5', 'dkk1_polarised.toml"\nhours = 2',
     "experiments.dkk1.hours = 2.0: case ../variants/dkk1_polarised.toml: shorter than "),
    ('"run.snapshots" = 1', '"run.snapshots" = -1', "fidelity.run.snapshots = -1 on experiments.wt (wt): "),
    ('"run.snapshots" = 1', '"run.snapshots" = 1\n"run.nope" = 1', "fidelity.run.nope = 1 on experiments.wt (wt): "),
]


@pytest.mark.parametrize("old, new, says", NAMED, ids=[n[2][:40] for n in NAMED])
def test_a_fault_is_named_as_the_file_spells_it(tmp_path, old, new, says):
    path = _bad_file(tmp_path, old, new)
    with pytest.raises(CaseError) as err:
        load_calibration(path)
    message = str(err.value)
    assert "\n" not in message and message.startswith(f"{path}: {says}"), message


def test_the_design_points_limit_is_a_setting(tmp_path, monkeypatch):
    path = _bad_file(tmp_path, "points = [32, 20]", "points = [600, 500]")
    monkeypatch.setenv("LLP_MAX_DESIGN_POINTS", "1100")
    cal = load_calibration(path)
    assert cal.design_points(1) == 600 and cal.design_points(3) == 1600
    cal.check_waves(2)
    with pytest.raises(CaseError, match=r"^waves = 3: 1\.6e\+03 design points, past the limit of 1,100 "
                                        r"\(LLP_MAX_DESIGN_POINTS: .*\), of .*bad\.toml \(calibration\.points = "
                                        r"\[600, 500\]\)$"):
        cal.check_waves(3)


def test_a_full_fidelity_check_of_a_case_shorter_than_an_hour_is_refused(tmp_path):
    path = _bad_file(tmp_path, "hours = 5\ncounterfactual", "hours = 5\ncounterfactual")
    variant = tmp_path / "cases" / "variants" / "dkk1_polarised.toml"
    text = variant.read_text().replace('duration = "24 h"', 'duration = "30 min"')
    variant.write_text(text.replace('polarity_time = "3 h"', ""))
    with pytest.raises(CaseError) as err:
        load_calibration(path)
    assert str(err.value) == (f"{path}: experiments.dkk1.case = '../variants/dkk1_polarised.toml': its day of 0.5 h "
                              "is shorter than the hour a day is extrapolated from, and calibration.checks = 2 runs "
                              "it whole")


def test_llp_calibrate_refuses_more_waves_than_the_design_limit_before_anything(tmp_path, capsys):
    assert main(["calibrate", str(SHIPPED), "--waves", "1000", "--no-run", "--docs", str(tmp_path / "docs"),
                 "--out", str(tmp_path / "runs")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("llp: error: waves = 1000: 2e+04 design points, past the limit of 1,000") and \
        err.count("\n") == 1, err
    assert not (tmp_path / "docs").exists() and not (tmp_path / "runs").exists()
