"""Pins of coupling/cases/calibration.py (issue 36): an input's values, levels and overrides, a target's
scale and variance, the waves' design sizes, the runs a design point makes, and the edges of every
refusal (what is accepted exactly at a bound and refused just past it), each worked out by hand."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from llpmodel.coupling.cases.calibration import Experiment, Input, Target, _corners, load_calibration
from llpmodel.coupling.cases.case import CaseError
from llpmodel.coupling.cases.runcase import CASES_DIR

SMALL = """
[calibration]
{head}
[fidelity]
"run.snapshots" = 1
[experiments.wt]
case = "wt"
hours = {hours}
[inputs.alpha_c]
keys = ["mech.activation.alpha_c"]
range = [1, 5]
unit = "um"
{inputs}
[targets.wt_distance]
experiment = "wt"
output = "{output}"
value = {value}
observation = "{observation}"
discrepancy = "{discrepancy}"
"""


def small(tmp_path, head="points = [10, 8]", hours=1, inputs="", output="distance", value=1800,
          observation="5 %", discrepancy="10 %", extra=""):
    path = tmp_path / "small.toml"
    path.write_text(SMALL.format(head=head, hours=hours, inputs=inputs, output=output, value=value,
                                 observation=observation, discrepancy=discrepancy) + extra)
    return path


def refused(path, says):
    with pytest.raises(CaseError) as err:
        load_calibration(path)
    assert str(err.value).startswith(f"{path}: {says}"), str(err.value)


def test_an_inputs_values_by_hand():
    linear = Input("a", ("k1", "k2"), 1.0, 5.0, "um")
    assert not linear.categorical
    # 1 + u (5 - 1)
    assert linear.value(0.0) == 1.0 and linear.value(0.25) == 2.0 and linear.value(1.0) == 5.0
    assert linear.unit_of(2.0) == 0.25 and linear.unit_of(5.0) == 1.0
    # both keys, the value with six digits and the unit
    assert linear.override(0.5) == {"k1": "3 um", "k2": "3 um"}
    assert linear.label(3.0) == "3 um" and linear.label(2.123456) == "2.123 um"
    # no unit: a number, to six digits: 1 + 4 / 3 = 2.33333...
    bare = Input("b", ("k",), 1.0, 5.0)
    assert bare.override(1 / 3) == {"k": 2.33333} and bare.label(2.5) == "2.5"
    # log-uniform: exp(log 100 + u (log 1e4 - log 100)): the middle is 1000
    log = Input("e", ("k",), 100.0, 1e4, "Pa", "log")
    assert log.value(0.5) == pytest.approx(1000.0, rel=1e-12) and log.value(0.0) == pytest.approx(100.0, rel=1e-12)
    assert log.value(1.0) == pytest.approx(1e4, rel=1e-12) and log.value(0.25) == pytest.approx(100.0 * 10 ** 0.5)
    assert log.unit_of(1000.0) == pytest.approx(0.5, rel=1e-12) and log.unit_of(1e4) == pytest.approx(1.0, rel=1e-12)
    # three levels: floor(3 u), u = 1 the last; a level's coordinate the middle of its third
    levels = Input("c", ("k",), levels=("x", "y", "z"))
    assert levels.categorical
    assert [levels.value(u) for u in (0.0, 0.33, 0.34, 0.67, 1.0)] == ["x", "x", "y", "z", "z"]
    assert [levels.unit_of(v) for v in ("x", "y", "z")] == [1 / 6, 0.5, 2.5 / 3]
    assert levels.override(0.5) == {"k": "y"} and levels.label("y") == "y"


def test_the_defaults_of_an_input_a_target_and_an_experiment():
    # a continuous input on [0, 1], linear, of no unit; no levels, ledger entry or note
    bare = Input("x", ("k",))
    assert bare == Input("x", ("k",), 0.0, 1.0, "", "linear", (), "", "") and bare.value(0.5) == 0.5
    assert Target("t", "wt", "distance", 1.0, 0.1, 0.1) == Target("t", "wt", "distance", 1.0, 0.1, 0.1, False, "")
    assert Experiment("wt", "wt", 1.0) == Experiment("wt", "wt", 1.0, "")


def test_a_loaded_calibration_does_not_change(tmp_path):
    import dataclasses

    cal = load_calibration(small(tmp_path))
    for thing, name in ((cal, "seed"), (cal.inputs[0], "low"), (cal.targets[0], "value"), (cal.experiments[0], "hours")):
        with pytest.raises(dataclasses.FrozenInstanceError):
            setattr(thing, name, 2)


def test_a_targets_scale_and_variance_by_hand():
    distance = Target("t", "wt", "distance", 1800.0, 0.05, 0.1)
    # in log, a relative sd s as log(1 + s)
    assert distance.log and distance.z == math.log(1800.0)
    assert distance.variance == pytest.approx(math.log(1.05) ** 2 + math.log(1.1) ** 2, rel=1e-12)
    assert Target("s", "wt", "stress", 500.0, 0.1, 0.0).variance == pytest.approx(math.log(1.1) ** 2, rel=1e-12)
    # polarity in hours: 0.3^2 + 0.4^2
    polarity = Target("p", "wt", "polarity", 2.0, 0.3, 0.4)
    assert not polarity.log and polarity.z == 2.0 and polarity.variance == pytest.approx(0.25, rel=1e-12)


def test_the_waves_design_sizes(tmp_path, monkeypatch):
    cal = load_calibration(small(tmp_path, head="points = [10, 8, 6]"))
    assert [cal.points_of(k) for k in (1, 2, 3, 4, 9)] == [10, 8, 6, 6, 6]
    # the listed waves, then the last number for each wave past them
    assert [cal.design_points(k) for k in (1, 2, 3, 4, 6)] == [10, 18, 24, 30, 42]
    one = load_calibration(small(tmp_path, head="points = 12"))
    assert one.points == (12,) and one.design_points(3) == 36 and one.points_of(2) == 12
    monkeypatch.setenv("LLP_MAX_DESIGN_POINTS", "30")
    cal.check_waves(4)                                              # 30: at the limit
    with pytest.raises(CaseError) as err:
        cal.check_waves(5)
    assert str(err.value) == (
        "waves = 5: 36 design points, past the limit of 30 (LLP_MAX_DESIGN_POINTS: each is a run of every "
        "experiment, and each wave's emulators are fitted to every run so far: their likelihood's gradient holds "
        f"points² floats per kernel parameter; set it higher to run this), of {cal.source} "
        "(calibration.points = [10, 8, 6])")


def test_the_defaults_of_the_head(tmp_path):
    cal = load_calibration(small(tmp_path))
    assert (cal.seed, cal.holdout, cal.cutoff, cal.replicates, cal.replicate_seeds, cal.checks) == (0, 5, 3.0, 0, (), 0)
    assert cal.description == "" and cal.name == "small" and cal.fidelity == {"run.snapshots": 1}
    assert [e.name for e in cal.experiments] == ["wt"] and cal.experiments[0].hours == 1.0
    assert cal.experiments[0].counterfactual == "" and not cal.targets[0].counterfactual
    head = ('points = [10]\nseed = 7\nholdout = 2\ncutoff = 2.5\nreplicates = 10\nreplicate_seeds = [3, 1]\n'
            'checks = 0\ndescription = "d"')
    cal = load_calibration(small(tmp_path, head=head))
    assert (cal.seed, cal.holdout, cal.cutoff, cal.replicates, cal.replicate_seeds) == (7, 2, 2.5, 10, (3, 1))
    assert cal.description == "d"


def test_a_design_points_runs(tmp_path):
    cal = load_calibration(small(tmp_path, hours=2, inputs='[inputs.c4_reading]\nkeys = ["coupling.c4_reading"]\n'
                                                           'levels = ["per_cell", "none"]'))
    u = np.array([[0.25, 0.75], [1.0, 0.0]])
    assert cal.overrides(u[0]) == {"mech.activation.alpha_c": "2 um", "coupling.c4_reading": "none"}
    sweep = cal.sweep("wave3", cal.experiments[0], u, seeds=(0, 4))
    assert sweep.name == "wave3-wt"
    runs = list(sweep.runs)
    assert len(runs) == 4
    first = runs[0].case
    # alpha_c 2 um over the 10-um cell; the file's fidelity over the experiment's 2 hours
    assert first.mech.activation.strain_c == pytest.approx(0.2) and first.coupling.c4_reading == "none"
    assert first.duration == 2 * 3600.0
    assert sorted({r.case.mech.seed for r in runs}) == [0, 4]
    # seed 0 unless told: the design's own runs
    assert [r.case.mech.seed for r in cal.sweep("wave1", cal.experiments[0], u).runs] == [0, 0]
    assert first.snapshots == 1
    full = list(cal.sweep("check-full", cal.experiments[0], u[:1], full=True).runs)
    # at the case's own fidelity over its whole day
    assert len(full) == 1 and full[0].case.duration == 24 * 3600.0 and full[0].name.startswith("check-full-wt")
    assert full[0].case.snapshots == 1                          # one snapshot, not the case's eight


def test_the_corners_by_hand(tmp_path):
    cal = load_calibration(small(tmp_path, inputs='[inputs.c4_reading]\nkeys = ["coupling.c4_reading"]\n'
                                                  'levels = ["per_cell", "llp_mean", "none"]'))
    # alpha_c's two ends (the upper just inside the cube), the others low; then each of the three levels
    assert _corners(cal).tolist() == [[0.0, 0.0], [1.0 - 1e-12, 0.0], [0.0, 1 / 6], [0.0, 0.5], [0.0, 2.5 / 3]]
    assert _corners(cal, only=1).tolist() == [[0.0, 1 / 6], [0.0, 0.5], [0.0, 2.5 / 3]]
    assert _corners(cal, only=0).tolist() == [[0.0, 0.0], [1.0 - 1e-12, 0.0]]


@pytest.mark.parametrize("kw, says", [
    (dict(head="points = [4]"), None),
    (dict(head="points = [3]"), "calibration.points = 3: must be a whole number >= 4"),
    (dict(head="points = [10, true]"), "calibration.points = True: must be a whole number >= 4"),
    (dict(head="points = true"), "calibration.points = True: must be the design points of each wave"),
    (dict(head="points = []"), "calibration.points = []: must be the design points of each wave"),
    (dict(head="points = [10]\nholdout = 2"), None),
    (dict(head="points = [10]\nholdout = 1"), "calibration.holdout = 1: must be a whole number >= 2"),
    (dict(head="points = [10]\nseed = 0"), None),
    (dict(head="points = [10]\nseed = -1"), "calibration.seed = -1: must be a whole number >= 0"),
    (dict(head="points = [10]\nseed = true"), "calibration.seed = True: must be a whole number >= 0"),
    (dict(head="points = [10]\nholdout = 2.5"), "calibration.holdout = 2.5: must be a whole number >= 2"),
    (dict(head="points = [10]\nreplicates = true\nreplicate_seeds = [1]"),
     "calibration.replicates = True: must be a whole number >= 0"),
    (dict(head="points = [10]\ncutoff = 0"), "calibration.cutoff = 0: must be a finite number > 0"),
    (dict(head="points = [10]\ncutoff = nan"), "calibration.cutoff = nan: must be a finite number > 0"),
    (dict(head="points = [10]\ncutoff = true"), "calibration.cutoff = True: must be a finite number > 0"),
    (dict(head="points = [10]\ncutoff = 0.5"), None),
    (dict(head="points = [10]\nreplicates = 10\nreplicate_seeds = [1]"), None),
    (dict(head="points = [10]\nreplicates = 11\nreplicate_seeds = [1]"),
     "calibration.replicates = 11: more than wave 1's 10 points"),
    (dict(head="points = [10]\nreplicates = 1\nreplicate_seeds = [0]"),
     "calibration.replicate_seeds = [0]: must list distinct seeds > 0"),
    (dict(head="points = [10]\nreplicates = 1\nreplicate_seeds = [1, 1]"),
     "calibration.replicate_seeds = [1, 1]: must list distinct seeds > 0"),
    (dict(head="points = [10]\nreplicates = 1\nreplicate_seeds = [true]"),
     "calibration.replicate_seeds = [True]: must list distinct seeds > 0"),
    (dict(head="points = [10]\nreplicates = 1\nreplicate_seeds = 1"),
     "calibration.replicate_seeds = 1: must list distinct seeds > 0"),
    (dict(head="points = [10]\nreplicates = 1\nreplicate_seeds = [1.5]"),
     "calibration.replicate_seeds = [1.5]: must list distinct seeds > 0"),
    (dict(head="points = [10]\nchecks = -1"), "calibration.checks = -1: must be a whole number >= 0"),
    (dict(head="points = [10]\ndescription = 3"), "calibration.description = 3: must be text"),
    (dict(head="points = [10]\nwidth = 3"), "calibration.width = 3: unknown key"),
    (dict(hours=24), None),
    (dict(hours=24.5), "experiments.wt.hours = 24.5: must be 1-24 h: the targets are of one day (24 h)"),
    (dict(hours=0.99), "experiments.wt.hours = 0.99: must be 1-24 h: a run's day (24 h, the targets') is"),
    (dict(value=0), "targets.wt_distance.value = 0: must be a finite number > 0"),
    (dict(value=-3), "targets.wt_distance.value = -3: must be a finite number > 0"),
    (dict(observation="0 %"), None),
    (dict(observation="-1 %"), "targets.wt_distance.observation = '-1 %': give the standard deviation of a "
                               "distance as \"5 %\" (relative to the value)"),
    (dict(observation="5%"), "targets.wt_distance.observation = '5%': give the standard deviation"),
    (dict(observation="5 h"), "targets.wt_distance.observation = '5 h': give the standard deviation"),
    (dict(observation="x %"), "targets.wt_distance.observation = 'x %': give the standard deviation"),
    (dict(observation="inf %"), "targets.wt_distance.observation = 'inf %': give the standard deviation"),
    (dict(output="polarity", value=2, observation="0.25 h", discrepancy="0 h"), None),
    (dict(output="polarity", value=2, observation="0.25 h", discrepancy="5 %"),
     "targets.wt_distance.discrepancy = '5 %': give the standard deviation of a polarity as \"0.25 h\""),
    (dict(output="stress", value=500), None),
    (dict(inputs='[inputs.c]\nkeys = ["coupling.c4_reading"]\nlevels = ["per_cell", "per_cell"]'),
     "inputs.c.levels = ['per_cell', 'per_cell']: must list at least two distinct readings"),
    (dict(inputs='[inputs.c]\nkeys = ["coupling.c4_reading"]\nlevels = ["per_cell", 3]'),
     "inputs.c.levels = ['per_cell', 3]: must list at least two distinct readings"),
    (dict(inputs='[inputs.c]\nkeys = ["coupling.c4_reading"]\nlevels = "per_cell"'),
     "inputs.c.levels = 'per_cell': must list at least two distinct readings"),
    (dict(inputs='[inputs.c]\nkeys = ["coupling.c4_reading"]\nlevels = ["per_cell", "none"]\nunit = "um"'),
     "inputs.c.unit = 'um': a categorical input (levels) has no range, unit or scale"),
    (dict(inputs='[inputs.c]\nkeys = []\nlevels = ["per_cell", "none"]'), "inputs.c.keys = []: must list the case keys"),
    (dict(inputs='[inputs.c]\nkeys = [""]\nlevels = ["per_cell", "none"]'), "inputs.c.keys = ['']: must list"),
    (dict(inputs='[inputs.c]\nkeys = "coupling.c4_reading"\nlevels = ["per_cell", "none"]'), "inputs.c.keys = "),
    (dict(inputs='[inputs.c]\nkeys = [3]\nlevels = ["per_cell", "none"]'), "inputs.c.keys = [3]: must list"),
    (dict(inputs='[inputs.f]\nkeys = ["chem.polarity.contrast"]\nrange = [0.2]'),
     "inputs.f.range = [0.2]: must be [lower, upper] (or give levels)"),
    (dict(inputs='[inputs.f]\nkeys = ["chem.polarity.contrast"]\nrange = "0.2"'), "inputs.f.range = '0.2': must be"),
    (dict(inputs='[inputs.f]\nkeys = ["chem.polarity.contrast"]\nrange = [0.0, 0.4]'), None),   # a linear range from 0
    (dict(inputs='[inputs.f]\nkeys = ["chem.polarity.contrast"]\nrange = [0.2, 0.4]\nscale = "cubic"'),
     "inputs.f.scale = 'cubic': must be linear or log"),
    (dict(inputs='[inputs.f]\nkeys = ["chem.polarity.contrast"]\nrange = [0.2, 0.4]\nscale = "log"'), None),
    (dict(inputs='[inputs.f]\nkeys = ["chem.polarity.contrast"]\nrange = [0.0, 0.4]\nscale = "log"'),
     "inputs.f.range = [0.0, 0.4]: a log scale needs a lower end > 0"),
    (dict(inputs='[inputs.f]\nkeys = ["chem.polarity.contrast"]\nrange = [0.2, 0.4]\nledger = 3'),
     "inputs.f.ledger = 3: must be text"),
    (dict(inputs="[inputs.f]\n"), "inputs.f.keys = None: must list"),
    (dict(extra='[targets.wt_distance2]\nexperiment = "wt"\noutput = "distance"\nvalue = 1\nobservation = "5 %"'),
     "targets.wt_distance2.discrepancy: missing: a target needs its tolerance"),
    (dict(extra='[targets.x]\nexperiment = "wt"\noutput = "distance"\nvalue = 1\nobservation = "5 %"\n'
                'discrepancy = "5 %"\nnote = 3'), "targets.x.note = 3: must be text"),
    (dict(extra='[targets.x]\nexperiment = "wt"\noutput = "distance"\nvalue = 1\nobservation = "5 %"\n'
                'discrepancy = "5 %"\nunit = 3'), "targets.x.unit = 3: unknown key"),
    (dict(extra='[experiments.a]\ncase = 3\nhours = 1'), "experiments.a.case = 3: must name a coupled case"),
    (dict(extra='[experiments.a]\ncase = ""\nhours = 1'), "experiments.a.case = '': must name a coupled case"),
    (dict(extra='[experiments.a]\ncase = "wt"\nhours = 1\ncounterfactual = 3'),
     "experiments.a.counterfactual = 3: must be text"),
    (dict(extra='[experiments.a]\ncase = "wt"\nhours = 1\nseeds = 3'), "experiments.a.seeds = 3: unknown key"),
    (dict(extra='[experiments.a]\ncase = "nope.toml"\nhours = 1'), "experiments.a.case = 'nope.toml': no such coupled case"),
    (dict(extra='[experiments.a]\ncase = "nope"\nhours = 1'),
     f"experiments.a.case = 'nope': no such coupled case ({CASES_DIR / 'run' / 'nope.toml'}; known: apc, dkk1, "),
    (dict(extra="[fidelity2]\n"), "fidelity2 = {}: unknown table"),
])
def test_every_bound_accepts_its_edge_and_refuses_past_it(tmp_path, kw, says):
    path = small(tmp_path, **kw)
    if says is None:
        load_calibration(path)
    else:
        refused(path, says)


def _without(text: str, table: str) -> str:
    """``text`` without the section ``[table]`` and its subtables ``[table.x]``."""
    out, skip = [], False
    for line in text.splitlines():
        if line.startswith("["):
            skip = line == f"[{table}]" or line.startswith(f"[{table}.")
        if not skip:
            out.append(line)
    return "\n".join(out) + "\n"


def test_a_missing_or_empty_table_and_a_fidelity_that_is_no_table(tmp_path):
    text = small(tmp_path).read_text()
    for table in ("calibration", "experiments", "inputs", "targets"):
        path = tmp_path / f"no_{table}.toml"
        path.write_text(_without(text, table))
        refused(path, f"[{table}]: missing or empty table")
        path.write_text(_without(text, table) + f"[{table}]\n")
        refused(path, f"[{table}]: missing or empty table")
    path = tmp_path / "fidelity.toml"
    path.write_text("fidelity = 3\n" + _without(text, "fidelity"))
    refused(path, "fidelity = 3: must be a table of overrides")
    # no [fidelity] at all: none
    path.write_text(_without(text, "fidelity"))
    assert load_calibration(path).fidelity == {}


def test_a_check_of_a_case_an_hour_long_is_accepted_and_shorter_refused(tmp_path):
    for duration, ok in (('"1 h"', True), ('"50 min"', False)):
        case = tmp_path / "short.toml"
        case.write_text((CASES_DIR / "run" / "wt.toml").read_text().replace('duration = "24 h"', f"duration = {duration}"))
        path = small(tmp_path, head="points = [10]\nchecks = 1")
        path.write_text(path.read_text().replace('case = "wt"', 'case = "short.toml"'))
        if ok:
            assert load_calibration(path).checks == 1
        else:
            refused(path, "experiments.wt.case = 'short.toml': its day of 0.833333 h is shorter than the hour")


def fake_corners_cal(configs_by_experiment):
    """A calibration of one continuous input whose corner runs of each experiment resolve to the
    given configurations (low end, high end)."""
    from types import SimpleNamespace

    def sweep(label, experiment, corners):
        resolved = configs_by_experiment[experiment.name]
        return SimpleNamespace(runs=[SimpleNamespace(case=SimpleNamespace(resolved=lambda c=c: dict(c)))
                                     for c in resolved[:len(corners)]])

    return SimpleNamespace(inputs=(Input("a", ("k",), 1.0, 2.0),), source=Path("cal.toml"), sweep=sweep,
                           experiments=tuple(SimpleNamespace(name=n, case=n) for n in configs_by_experiment))


def test_an_input_that_changes_one_experiment_is_kept_and_one_that_changes_none_refused():
    from llpmodel.coupling.cases.calibration import _check_corners

    # the first experiment's two ends differ, the second's do not: the input changes a case
    _check_corners(fake_corners_cal({"wt": [{"k": 1}, {"k": 2}], "apc": [{"k": 1}, {"k": 1}]}))
    # the same keys and values in another order are the same case
    with pytest.raises(CaseError, match=r"^cal.toml: inputs.a.range = \[1.0, 2.0\]: makes the same case of every "
                                        r"experiment at both ends"):
        _check_corners(fake_corners_cal({"wt": [{"k": 1, "j": 2}, {"j": 2, "k": 1}]}))
