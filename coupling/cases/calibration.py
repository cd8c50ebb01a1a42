"""Calibration files: the experiments, the inputs with their ranges, the targets with their tolerances.

    [calibration]
    description = "..."
    seed = 2026                 # of the space-filling designs and the emulators' optimiser restarts
    points = [32, 20]           # design points of wave 1, 2, ... (the last number serves later waves)
    holdout = 5                 # every 5th point of wave 1 is held out to validate the emulators
    cutoff = 3.0                # implausibility cut-off (Pukelsheim's three-sigma rule)
    replicates = 2              # wave 1's first 2 points are rerun at replicate_seeds: the seed spread
    replicate_seeds = [1, 2]
    checks = 2                  # points of the final region where every experiment is also run at full
                                # fidelity over its whole day: the screening's error there
    [fidelity]                  # overrides of every run (dotted keys, as a sweep file's [set])
    "mech.geometry.mesh_size" = "1.5 um"
    [experiments.wt]            # one table per experiment: its coupled case and simulated hours
    case = "wt"                 # a case of cases/run, or a path ending .toml beside this file
    hours = 5
    counterfactual = ""         # optional: why this experiment is not the printed model (a ledger entry)
    [inputs.E_ecm]              # one table per input
    keys = ["mech.mechanics.E_ecm"]   # the case keys it sets (several: one value for all)
    range = [100, 1e4]          # lower, upper
    unit = "Pa"                 # the value is written "<number> <unit>" into the keys ("" for a number)
    scale = "log"               # "log" (the range spans decades) or "linear"
    ledger = "M3"
    [inputs.c4_reading]         # a categorical input: levels instead of range, unit and scale
    keys = ["coupling.c4_reading"]
    levels = ["per_cell", "llp_mean", "front_mean", "none"]
    [targets.wt_distance]
    experiment = "wt"
    output = "distance"         # distance (µm over the day), stress (Pa, ledger S1) or polarity (h)
    value = 2480
    observation = "5 %"         # standard deviation of the observation: % of the value for distance and
    discrepancy = "10 %"        # stress (emulated in log), hours for polarity; likewise the model discrepancy

Every input's keys and every level are tried on every experiment's case
when the file is loaded (a design point at the range's corners), so a key
the cases do not have, or a value they refuse, is one line naming the file,
the input and the key before anything runs; [fidelity] and each experiment's
hours are tried first, alone, so that their faults are named as the file
spells them.  What the study could not use is refused there too: two inputs
that set one key (the later would win, and the other would enter the
emulators and the Sobol' indices while changing nothing), an input that
changes no experiment's case, hours outside 1-24 (a run's day is extrapolated
from its last simulated hour), replicates without seeds, and designs past
``LLP_MAX_DESIGN_POINTS`` (coupling/limits.py).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from llpmodel.coupling.cases.case import CaseError, read_toml
from llpmodel.coupling.cases.runcase import load_run_case
from llpmodel.coupling.cases.sweepspec import KINDS, Sweep, sweep_from, with_overrides
from llpmodel.coupling.limits import excess
from llpmodel.coupling.llp.units import DAY_H

CALIBRATION_DIR = Path(__file__).resolve().parents[2] / "cases" / "calibration"
OUTPUTS = {"distance": "µm", "stress": "Pa", "polarity": "h"}
#: outputs emulated in log: positive and compared by ratio; their tolerances are relative
LOG_OUTPUTS = ("distance", "stress")
_TABLES = {"calibration", "fidelity", "experiments", "inputs", "targets"}
_HEAD = {"description", "seed", "points", "holdout", "cutoff", "replicates", "replicate_seeds", "checks"}
_EXPERIMENT = {"case", "hours", "counterfactual"}
_INPUT = {"keys", "range", "unit", "scale", "ledger", "levels", "note"}
_TARGET = {"experiment", "output", "value", "observation", "discrepancy", "note"}
#: the fewest simulated hours of an experiment: a run's day is extrapolated from its last hour
#: (coupling/studies/robustness.py: day_estimate)
MIN_HOURS = 1.0
#: why the design's points are bounded (LLP_MAX_DESIGN_POINTS), for the refusal's line
_DESIGN_WHY = ("each is a run of every experiment, and each wave's emulators are fitted to every run so far: "
               "their likelihood's gradient holds points² floats per kernel parameter")


@dataclass(frozen=True)
class Input:
    """One input of the design: continuous on [low, high] (log or linear), or categorical on levels.
    Designs live on the unit cube; :meth:`value` maps a coordinate to the input's value."""

    name: str
    keys: tuple[str, ...]
    low: float = 0.0
    high: float = 1.0
    unit: str = ""
    scale: str = "linear"
    levels: tuple[str, ...] = ()
    ledger: str = ""
    note: str = ""

    @property
    def categorical(self) -> bool:
        return bool(self.levels)

    def value(self, u: float) -> float | str:
        """The input at unit coordinate ``u`` in [0, 1] (a level: the ``floor(u k)``-th of k)."""
        if self.categorical:
            return self.levels[min(int(u * len(self.levels)), len(self.levels) - 1)]
        if self.scale == "log":
            return float(math.exp(math.log(self.low) + u * (math.log(self.high) - math.log(self.low))))
        return float(self.low + u * (self.high - self.low))

    def unit_of(self, value: float | str) -> float:
        """The unit coordinate of ``value`` (a level: the middle of its interval)."""
        if self.categorical:
            return (self.levels.index(value) + 0.5) / len(self.levels)
        if self.scale == "log":
            return (math.log(value) - math.log(self.low)) / (math.log(self.high) - math.log(self.low))
        return (value - self.low) / (self.high - self.low)

    def override(self, u: float) -> dict[str, Any]:
        """The case overrides that set this input to its value at ``u``."""
        v = self.value(u)
        text = v if isinstance(v, str) else (f"{v:.6g} {self.unit}" if self.unit else float(f"{v:.6g}"))
        return dict.fromkeys(self.keys, text)

    def label(self, value: float | str) -> str:
        return value if isinstance(value, str) else f"{value:.4g}{' ' + self.unit if self.unit else ''}"


@dataclass(frozen=True)
class Target:
    """One number of the paper: an experiment's output, its value and standard deviations (relative
    for the outputs emulated in log, in hours for polarity)."""

    name: str
    experiment: str
    output: str
    value: float
    observation: float
    discrepancy: float
    counterfactual: bool = False
    note: str = ""

    @property
    def log(self) -> bool:
        return self.output in LOG_OUTPUTS

    @property
    def z(self) -> float:
        """The target on the emulated scale."""
        return math.log(self.value) if self.log else self.value

    @property
    def variance(self) -> float:
        """Observation plus discrepancy variance on the emulated scale (a relative sd s is log(1 + s))."""
        if self.log:
            return math.log1p(self.observation) ** 2 + math.log1p(self.discrepancy) ** 2
        return self.observation ** 2 + self.discrepancy ** 2


@dataclass(frozen=True)
class Experiment:
    name: str
    case: str
    hours: float
    counterfactual: str = ""


@dataclass(frozen=True)
class Calibration:
    name: str
    source: Path
    description: str
    seed: int
    points: tuple[int, ...]
    holdout: int
    cutoff: float
    replicates: int
    replicate_seeds: tuple[int, ...]
    checks: int
    fidelity: dict[str, Any]
    experiments: tuple[Experiment, ...]
    inputs: tuple[Input, ...]
    targets: tuple[Target, ...]

    def points_of(self, wave: int) -> int:
        """Design points of wave ``wave`` (1-based)."""
        return self.points[min(wave, len(self.points)) - 1]

    def design_points(self, waves: int) -> int:
        """The design points of waves 1 .. ``waves`` together (the last number of points serves the
        waves past the listed ones)."""
        return sum(self.points[:waves]) + max(waves - len(self.points), 0) * self.points[-1]

    def check_waves(self, waves: int) -> None:
        """Refuse ``waves`` waves whose design points together pass ``LLP_MAX_DESIGN_POINTS``."""
        if why := excess(self.design_points(waves), "design points", "LLP_MAX_DESIGN_POINTS", _DESIGN_WHY):
            raise CaseError(f"waves = {waves}: {why}, of {self.source} (calibration.points = {list(self.points)})")

    def overrides(self, u: np.ndarray) -> dict[str, Any]:
        """The case overrides of one design point (unit coordinates, one per input)."""
        out: dict[str, Any] = {}
        for x, inp in zip(u, self.inputs):
            out.update(inp.override(float(x)))
        return out

    def sweep(self, label: str, experiment: Experiment, design: np.ndarray, seeds: tuple[int, ...] = (0,),
              full: bool = False, runs: list[dict[str, Any]] | None = None) -> Sweep:
        """The runs of ``experiment`` at the design's points, as a sweep named ``<label>-<experiment>``
        (built and validated by the sweep loader, run by the sweep machinery); at the file's fidelity
        over the experiment's hours, or ``full``: at the case's own fidelity over its whole duration
        (one snapshot).  ``runs``: the runs' overrides as given, instead of the design's points."""
        head = {"description": f"{self.name} {label}: {experiment.name}", "base": experiment.case,
                "kind": "run", "seeds": list(seeds)}
        if not full:
            head["hours"] = experiment.hours
        doc = {"sweep": head, "set": {"run.snapshots": 1} if full else dict(self.fidelity),
               "runs": [self.overrides(u) for u in design] if runs is None else runs}
        return sweep_from(self.source, doc, name=f"{label}-{experiment.name}")


def _fail(path: Path, key: str, value: Any, why: str) -> CaseError:
    return CaseError(f"{path}: {key} = {value!r}: {why}")


def _table(path: Path, doc: dict[str, Any], name: str) -> dict[str, Any]:
    table = doc.get(name)
    if not isinstance(table, dict) or not table:
        raise CaseError(f"{path}: [{name}]: missing or empty table")
    return table


def _keys(path: Path, where: str, table: Any, allowed: set[str]) -> dict[str, Any]:
    if not isinstance(table, dict):
        raise _fail(path, where, table, "must be a table")
    for key in table:
        if key not in allowed:
            raise _fail(path, f"{where}.{key}", table[key], f"unknown key (known: {', '.join(sorted(allowed))})")
    return table


def _text(path: Path, where: str, raw: Any) -> str:
    if not isinstance(raw, str):
        raise _fail(path, where, raw, "must be text")
    return raw


def _number(path: Path, where: str, raw: Any, positive: bool = True) -> float:
    if isinstance(raw, bool) or not isinstance(raw, (int, float)) or not math.isfinite(raw) or (
            positive and raw <= 0):
        raise _fail(path, where, raw, "must be a finite number" + (" > 0" if positive else ""))
    return float(raw)


def _count(path: Path, where: str, raw: Any, low: int = 1) -> int:
    if isinstance(raw, bool) or not isinstance(raw, int) or raw < low:
        raise _fail(path, where, raw, f"must be a whole number >= {low}")
    return raw


def _input(path: Path, name: str, t: Any) -> Input:
    where = f"inputs.{name}"
    t = _keys(path, where, t, _INPUT)
    keys = t.get("keys")
    if not isinstance(keys, list) or not keys or not all(isinstance(k, str) and k for k in keys):
        raise _fail(path, f"{where}.keys", keys, "must list the case keys the input sets")
    ledger, note = _text(path, f"{where}.ledger", t.get("ledger", "")), _text(path, f"{where}.note", t.get("note", ""))
    if "levels" in t:
        levels = t["levels"]
        if not isinstance(levels, list) or len(levels) < 2 or not all(isinstance(v, str) for v in levels) \
                or len(set(levels)) < len(levels):
            raise _fail(path, f"{where}.levels", levels, "must list at least two distinct readings")
        for key in {"range", "unit", "scale"} & set(t):
            raise _fail(path, f"{where}.{key}", t[key], "a categorical input (levels) has no range, unit or scale")
        return Input(name, tuple(keys), levels=tuple(levels), ledger=ledger, note=note)
    rng = t.get("range")
    if not isinstance(rng, list) or len(rng) != 2:
        raise _fail(path, f"{where}.range", rng, "must be [lower, upper] (or give levels)")
    low, high = (_number(path, f"{where}.range", r, positive=False) for r in rng)
    if not low < high:
        raise _fail(path, f"{where}.range", rng, "is empty: the lower end must be below the upper"
                    if low == high else "lower > upper")
    scale = t.get("scale", "linear")
    if scale not in ("linear", "log"):
        raise _fail(path, f"{where}.scale", scale, "must be linear or log")
    if scale == "log" and low <= 0:
        raise _fail(path, f"{where}.range", rng, "a log scale needs a lower end > 0")
    return Input(name, tuple(keys), low, high, _text(path, f"{where}.unit", t.get("unit", "")), scale,
                 ledger=ledger, note=note)


def _sd(path: Path, where: str, raw: Any, output: str) -> float:
    """A tolerance: "5 %" (relative) for the log outputs, "0.25 h" for polarity."""
    want = "%" if output in LOG_OUTPUTS else "h"
    parts = raw.split() if isinstance(raw, str) else []
    try:
        number = float(parts[0]) if len(parts) == 2 and parts[1] == want else math.nan
    except ValueError:
        number = math.nan
    if not math.isfinite(number) or number < 0:
        example = "\"5 %\" (relative to the value)" if want == "%" else "\"0.25 h\""
        raise _fail(path, where, raw, f"give the standard deviation of a {output} as {example}")
    return number / 100.0 if want == "%" else number


def _target(path: Path, name: str, t: Any, experiments: dict[str, Experiment]) -> Target:
    where = f"targets.{name}"
    t = _keys(path, where, t, _TARGET)
    exp = t.get("experiment")
    if exp not in experiments:
        raise _fail(path, f"{where}.experiment", exp, f"not an experiment of [experiments] ({', '.join(experiments)})")
    output = t.get("output")
    if output not in OUTPUTS:
        raise _fail(path, f"{where}.output", output, f"must be one of {', '.join(OUTPUTS)}")
    value = _number(path, f"{where}.value", t.get("value"))
    for key in ("observation", "discrepancy"):
        if key not in t:
            raise CaseError(f"{path}: {where}.{key}: missing: a target needs its tolerance "
                            "(observation and discrepancy standard deviations)")
    return Target(name, exp, output, value, _sd(path, f"{where}.observation", t["observation"], output),
                  _sd(path, f"{where}.discrepancy", t["discrepancy"], output),
                  bool(experiments[exp].counterfactual), _text(path, f"{where}.note", t.get("note", "")))


def load_calibration(path: str | Path) -> Calibration:
    """Read a calibration file and check every input on every experiment's case."""
    path = Path(path)
    doc = read_toml(path)
    for table in set(doc) - _TABLES:
        raise _fail(path, table, doc[table], f"unknown table (a calibration file has {', '.join(sorted(_TABLES))})")
    head = _keys(path, "calibration", _table(path, doc, "calibration"), _HEAD)
    points = head.get("points")
    if isinstance(points, int) and not isinstance(points, bool):
        points = [points]
    if not isinstance(points, list) or not points:
        raise _fail(path, "calibration.points", points, "must be the design points of each wave, e.g. [32, 20]")
    raw_points = points
    points = tuple(_count(path, "calibration.points", p, low=4) for p in points)
    # bounded before anything is designed: a design of 1e9 points was drawn in compiled code that
    # neither ended nor heeded Ctrl-C
    if why := excess(sum(points), "design points", "LLP_MAX_DESIGN_POINTS", _DESIGN_WHY):
        raise _fail(path, "calibration.points", raw_points, why)
    seeds = head.get("replicate_seeds", [])
    if not isinstance(seeds, list) or not all(isinstance(s, int) and not isinstance(s, bool) and s > 0
                                              for s in seeds) or len(set(seeds)) < len(seeds):
        raise _fail(path, "calibration.replicate_seeds", seeds, "must list distinct seeds > 0 (seed 0 is the design's)")
    replicates = _count(path, "calibration.replicates", head.get("replicates", 0), low=0)
    if replicates > points[0]:
        raise _fail(path, "calibration.replicates", replicates, f"more than wave 1's {points[0]} points")
    if replicates and not seeds:
        if "replicate_seeds" not in head:
            raise CaseError(f"{path}: calibration.replicate_seeds: missing: replicates = {replicates} reruns wave 1's "
                            "first points at these seeds; list at least one, e.g. [1, 2]")
        raise _fail(path, "calibration.replicate_seeds", seeds, f"replicates = {replicates} reruns wave 1's first "
                    "points at these seeds: list at least one, e.g. [1, 2]")
    if seeds and not replicates:
        raise _fail(path, "calibration.replicate_seeds", seeds, "unused: no point is rerun (replicates = 0); "
                    "give replicates = N or leave the seeds out")
    holdout = _count(path, "calibration.holdout", head.get("holdout", 5), low=2)
    fidelity = doc.get("fidelity", {})
    if not isinstance(fidelity, dict):
        raise _fail(path, "fidelity", fidelity, "must be a table of overrides")
    experiments = {}
    for name, t in _table(path, doc, "experiments").items():
        t = _keys(path, f"experiments.{name}", t, _EXPERIMENT)
        case = t.get("case")
        if not isinstance(case, str) or not case:
            raise _fail(path, f"experiments.{name}.case", case, "must name a coupled case")
        found = _case_file(path, case)
        if not found.is_file():
            known = ", ".join(sorted(p.stem for p in KINDS["run"].glob("*.toml")))
            raise _fail(path, f"experiments.{name}.case", case, f"no such coupled case ({found}; known: {known})")
        hours = _number(path, f"experiments.{name}.hours", t.get("hours"))
        if not MIN_HOURS <= hours <= DAY_H:
            raise _fail(path, f"experiments.{name}.hours", t["hours"],
                        f"must be {MIN_HOURS:g}-{DAY_H:g} h: a run's day ({DAY_H:g} h, the targets') is extrapolated "
                        f"from its last simulated hour" if hours < MIN_HOURS else
                        f"must be {MIN_HOURS:g}-{DAY_H:g} h: the targets are of one day ({DAY_H:g} h)")
        experiments[name] = Experiment(name, case, hours,
                                       _text(path, f"experiments.{name}.counterfactual", t.get("counterfactual", "")))
    inputs = tuple(_input(path, name, t) for name, t in _table(path, doc, "inputs").items())
    for key in set(fidelity) & {k for i in inputs for k in i.keys}:
        raise _fail(path, f"fidelity.{key}", fidelity[key], "is an input too: give it in [fidelity] or [inputs]")
    setter: dict[str, str] = {}
    for inp in inputs:
        for key in inp.keys:
            if key in setter:
                # the later input's value would win: the other would enter the emulators and the
                # Sobol' indices while changing nothing
                raise _fail(path, f"inputs.{inp.name}.keys", list(inp.keys),
                            f"sets {key}, which inputs.{setter[key]} sets too" if setter[key] != inp.name
                            else f"lists {key} twice")
            setter[key] = inp.name
    targets = tuple(_target(path, name, t, experiments) for name, t in _table(path, doc, "targets").items())
    cal = Calibration(path.stem, path, _text(path, "calibration.description", head.get("description", "")),
                      _count(path, "calibration.seed", head.get("seed", 0), low=0), points, holdout,
                      _number(path, "calibration.cutoff", head.get("cutoff", 3.0)), replicates, tuple(seeds),
                      _count(path, "calibration.checks", head.get("checks", 0), low=0), dict(fidelity), tuple(experiments.values()), inputs, targets)
    _check_experiments(cal)
    _check_corners(cal)
    return cal


def _case_file(path: Path, case: str) -> Path:
    """The coupled case file an experiment names: a path beside the calibration file, or a case of cases/run."""
    return (path.parent / case) if case.endswith(".toml") else KINDS["run"] / f"{case}.toml"


def _check_experiments(cal: Calibration) -> None:
    """Build every experiment's case with the file's [fidelity], then over its hours, before any input is
    tried: a fault of either is named as the file spells it (it was blamed on the first input).  With
    ``checks``, the case's own duration is run too, whose day is extrapolated like the screening's."""
    for e in cal.experiments:
        where = f"experiments.{e.name} ({e.case})"
        base = _case_file(cal.source, e.case)
        raw = read_toml(base)
        try:
            case = load_run_case(base, data=with_overrides(raw, cal.fidelity))
        except CaseError as together:
            for key, value in cal.fidelity.items():
                try:
                    load_run_case(base, data=with_overrides(raw, {key: value}))
                except CaseError as err:
                    raise CaseError(f"{cal.source}: fidelity.{key} = {value!r} on {where}: {err}") from None
            raise CaseError(f"{cal.source}: [fidelity] on {where}: {together}") from None
        try:
            case.with_overrides(hours=e.hours)
        except CaseError as err:
            # the case's message names the command line's flag; here the hours are the file's
            why = str(err).removeprefix(f"--hours: {e.hours!r}: ")
            raise _fail(cal.source, f"experiments.{e.name}.hours", e.hours, f"case {e.case}: {why}") from None
        if cal.checks and case.duration < MIN_HOURS * 3600.0:
            raise _fail(cal.source, f"experiments.{e.name}.case", e.case,
                        f"its day of {case.duration / 3600.0:g} h is shorter than the hour a day is extrapolated "
                        f"from, and calibration.checks = {cal.checks} runs it whole")


def _corners(cal: Calibration, only: int | None = None) -> np.ndarray:
    """The design's low and high corners and, for each categorical input, each level (the others low);
    ``only``: the points that vary input ``only`` alone."""
    n = len(cal.inputs)
    points = []
    for i, inp in enumerate(cal.inputs):
        if only is not None and i != only:
            continue
        for u_i in ([(k + 0.5) / len(inp.levels) for k in range(len(inp.levels))] if inp.categorical
                    else [0.0, 1.0 - 1e-12]):
            u = np.zeros(n)
            u[i] = u_i
            points.append(u)
    return np.array(points)


def _check_corners(cal: Calibration) -> None:
    """Build every experiment at each input's ends and levels: a key a case lacks or a value it
    refuses fails here, before any run, naming the input, the experiment and the key; and an input
    whose ends and levels make the same case of every experiment (a range narrower than the six
    digits its value is written with, a key no case reads) changes nothing the runs could show."""
    corners = _corners(cal)
    owner = np.concatenate([np.full(len(_corners(cal, only=i)), i) for i in range(len(cal.inputs))])
    changes = np.zeros(len(cal.inputs), dtype=bool)
    for experiment in cal.experiments:
        try:
            runs = cal.sweep("check", experiment, corners).runs
        except CaseError:
            # the culprit: an input whose own ends fail with the other inputs at the case's own values
            # (with them at their low ends, one input's refused low end failed every input's points)
            for i, inp in enumerate(cal.inputs):
                alone = _corners(cal, only=i)
                try:
                    cal.sweep("check", experiment, alone, runs=[inp.override(float(u[i])) for u in alone])
                except CaseError as err:
                    raise CaseError(f"{cal.source}: inputs.{inp.name} on experiments.{experiment.name} "
                                    f"({experiment.case}): {err}") from None
            raise
        configs = [json.dumps({**run.case.resolved(), "name": ""}, sort_keys=True, default=str) for run in runs]
        for i in range(len(cal.inputs)):
            changes[i] |= len({c for c, o in zip(configs, owner) if o == i}) > 1
    for inp in (inp for inp, changed in zip(cal.inputs, changes) if not changed):
        key, value, where = (("levels", list(inp.levels), "at every level") if inp.categorical else
                             ("range", [inp.low, inp.high], "at both ends (its value is written with 6 digits)"))
        raise _fail(cal.source, f"inputs.{inp.name}.{key}", value, f"makes the same case of every experiment {where}: "
                    "the input would enter the emulators and the Sobol' indices while changing nothing")
