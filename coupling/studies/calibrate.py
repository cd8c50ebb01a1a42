"""``llp calibrate SPEC``: designed runs, emulators, Sobol' indices and history matching (docs/calibration.md).

The calibration file (coupling/cases/calibration.py) names the experiments,
the inputs with their ranges and the targets with their tolerances.  Each wave
is a design of points on the inputs' unit cube; at each point every experiment
is one coupled run at the file's fidelity, made by the sweep machinery
(``llp sweep``'s tasks on dask.distributed, complete runs reused, unfinished
ones resumed), into ``OUT/<calibration>/wave<k>/``.  A run's outputs are its
day estimates (the robustness map's extrapolation of the last simulated hour,
coupling/studies/robustness.py: :func:`day_estimate`): the distance and the S1
mean stress, both in log, and the polarity time.

History matching (coupling/stats/history.py) uses the targets of the printed
model and of the labelled counterfactuals alike except where a target's
experiment is a counterfactual: the waves are refocused on the region the
printed model's targets leave, and the counterfactual targets are then
matched within it as well, so the page gives the answer with and without them.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from llpmodel.coupling.cases.calibration import Calibration, Experiment, Target
from llpmodel.coupling.cases.case import CaseError
from llpmodel.coupling.cases.sweepspec import SweepRun
from llpmodel.coupling.run.output import replaced_together, same_numbers
from llpmodel.coupling.stats.design import Space, maximin
from llpmodel.coupling.stats.history import POOL, Match, Observation, history_match, implausibility, worst
from llpmodel.coupling.stats.sensitivity import Indices, sobol_indices
from llpmodel.coupling.studies.robustness import day_estimate

#: the factors of the targets' discrepancy sds whose effect the page reports (ledger K1)
DISCREPANCY_FACTORS = (0.5, 1.0, 2.0, 4.0)
#: base-2 logarithm of the Sobol' base sample on the emulators (2**m (d + 2) emulator evaluations)
SOBOL_M = 12
#: base-2 logarithm of the cube sample on which the shares not ruled out are measured
SAMPLE_M = 14


def space_of(cal: Calibration) -> Space:
    return Space(tuple(i.name for i in cal.inputs), tuple(len(i.levels) for i in cal.inputs))


def outputs_of(cal: Calibration) -> list[str]:
    """The emulated outputs: every experiment's distance and stress, and the polarity time of every
    experiment a target asks it of."""
    names = [f"{e.name}.{o}" for e in cal.experiments for o in ("distance", "stress")]
    return names + [f"{t.experiment}.polarity" for t in cal.targets if t.output == "polarity"]


def observations(targets: tuple[Target, ...]) -> tuple[Observation, ...]:
    return tuple(Observation(t.name, f"{t.experiment}.{t.output}", t.z, t.variance) for t in targets)


def printed(cal: Calibration) -> tuple[Target, ...]:
    """The targets of the printed model's experiments (no counterfactual)."""
    return tuple(t for t in cal.targets if not t.counterfactual)


def run_outputs(summary: dict[str, Any] | None) -> dict[str, float]:
    """A run's outputs on the emulated scale: log day distance (µm), log S1 mean stress (Pa), polarity
    time (h); NaN for what the run does not give (failed, or never polarised)."""
    nan = float("nan")
    if summary is None or summary.get("status") != "complete":
        return {"distance": nan, "stress": nan, "polarity": nan}
    day = day_estimate(summary)
    polarity = summary.get("polarity", {}).get("time_h")
    return {"distance": float(np.log(day["distance_um"])) if day["distance_um"] > 0 else nan,
            "stress": float(np.log(day["von_mises_llp"])),
            "polarity": nan if polarity is None else float(polarity)}


def _summary(run: SweepRun, parent: Path) -> tuple[dict[str, Any] | None, bool]:
    """The run's summary (None if it has none of this configuration and code) and whether it ran
    (complete, or failed with this configuration and code)."""
    if same_numbers(run.case, parent / run.name, ignore=(), statuses=("complete", "failed")):
        return json.loads((parent / run.name / "summary.json").read_text()), True
    return None, False


def _failed(run: SweepRun, parent: Path) -> bool:
    """Whether the run failed before with this configuration and code."""
    return same_numbers(run.case, parent / run.name, ignore=(), statuses=("failed",))


def to_make(runs: list[SweepRun], parent: Path) -> list[SweepRun]:
    """The runs to hand to the sweep machinery: all but those that failed with this configuration and
    code, which would fail again (runs are bit-for-bit reproducible) and are kept as they are."""
    return [r for r in runs if not _failed(r, parent)]


class Runs:
    """The simulator of the history match: a wave's design run as coupled runs (on ``client``; None:
    only what is on disk is read)."""

    def __init__(self, cal: Calibration, out: Path, client, log: Callable[[str], None]) -> None:
        self.cal, self.out, self.client, self.log = cal, out, client, log
        self.replicate_u: np.ndarray | None = None
        self.failed: dict[int, list[str]] = {}
        #: per wave, the runs that exist (complete or failed) of those it needs, replicates included
        self.made: dict[int, tuple[int, int]] = {}

    def folder(self, wave: int | str) -> Path:
        """The parent of a wave's run folders (or of the folders of ``label``, such as "check")."""
        return self.out / self.cal.name / (f"wave{wave}" if isinstance(wave, int) else wave)

    def _runs(self, label: str, u: np.ndarray, seeds: tuple[int, ...] = (0,)) -> dict[Experiment, list[SweepRun]]:
        return {e: list(self.cal.sweep(label, e, u, seeds).runs) for e in self.cal.experiments}

    def _make(self, wave: int | str, runs: list[SweepRun]) -> None:
        from llpmodel.coupling.studies.sweep import run_all

        if self.client is not None:
            run_all("run", to_make(runs, self.folder(wave)), self.folder(wave), self.client, self.log, self.folder(wave).name)

    def __call__(self, wave: int, u: np.ndarray) -> tuple[dict[str, np.ndarray], bool]:
        by_experiment = self._runs(f"wave{wave}", u)
        everything = [r for runs in by_experiment.values() for r in runs]
        if wave == 1 and self.cal.replicates:
            self.replicate_u = u[:self.cal.replicates]
            everything += [r for runs in self._replicates().values() for r in runs]
        self._make(wave, everything)
        out: dict[str, np.ndarray] = {}
        complete, failed, made = True, [], 0
        for e, runs in by_experiment.items():
            values = []
            for point, run in zip(u, runs):
                summary, ran = _summary(run, self.folder(wave))
                complete &= ran
                made += ran
                if ran and (summary is None or summary.get("status") != "complete"):
                    where = ", ".join(f"{i.name} = {i.label(i.value(float(x)))}" for i, x in zip(self.cal.inputs, point))
                    error = (summary or {}).get("error", "failed").split(" (t = ")[0]
                    failed.append(f"{run.name} ({where}): {error}")
                values.append(run_outputs(summary))
            for o in ("distance", "stress", "polarity"):
                out[f"{e.name}.{o}"] = np.array([v[o] for v in values])
        self.failed[wave] = failed
        replicates = everything[len(u) * len(by_experiment):]
        made += sum(_summary(r, self.folder(wave))[1] for r in replicates)
        self.made[wave] = (made, len(everything))
        return {k: out[k] for k in outputs_of(self.cal)}, complete

    def _replicates(self) -> dict[Experiment, list[SweepRun]]:
        return self._runs("replicates", self.replicate_u, self.cal.replicate_seeds)

    def noise(self) -> dict[str, float]:
        """The simulator's variance per output: the mean over the replicated points of the variance
        over their seeds (the design's seed-0 run and the replicates)."""
        if self.replicate_u is None:
            return {}
        design = self._runs("wave1", self.replicate_u)
        out = {}
        for e, runs in self._replicates().items():
            seeds = len(self.cal.replicate_seeds)
            for o in ("distance", "stress", "polarity"):
                per_point = []
                for i, base in enumerate(design[e]):
                    values = [run_outputs(_summary(base, self.folder(1))[0])[o]]
                    values += [run_outputs(_summary(r, self.folder(1))[0])[o] for r in runs[i * seeds:(i + 1) * seeds]]
                    values = [v for v in values if np.isfinite(v)]
                    if len(values) >= 2:
                        per_point.append(np.var(values, ddof=1))
                if per_point:
                    out[f"{e.name}.{o}"] = float(np.mean(per_point))
        return out

    def check(self, points: np.ndarray) -> list[dict[str, Any]]:
        """Every experiment at ``points`` at the file's fidelity and at full fidelity over its whole
        day (ledger K5): per point its inputs and, per experiment, the two days' distance (µm) and
        mean stress (Pa), None where a run is missing or failed, whether each was made ("made":
        screening, full; a run made and None failed) and, for a failed one, the hour and the bow (µm)
        it reached ("reached")."""
        label = "check"
        screen = {e: list(self.cal.sweep(f"{label}-screen", e, points).runs) for e in self.cal.experiments}
        full = {e: list(self.cal.sweep(f"{label}-full", e, points, full=True).runs) for e in self.cal.experiments}
        self._make(label, [r for runs in (*screen.values(), *full.values()) for r in runs])
        out = []
        for i, u in enumerate(points):
            row: dict[str, Any] = {"u": u, "inputs": {inp.name: inp.value(float(x)) for inp, x in zip(self.cal.inputs, u)}}
            for e in self.cal.experiments:
                pair, made, reached = [], [], []
                for run in (screen[e][i], full[e][i]):
                    summary, ran = _summary(run, self.folder(label))
                    o = run_outputs(summary)
                    pair.append(None if not np.isfinite(o["distance"]) else
                                (float(np.exp(o["distance"])), float(np.exp(o["stress"]))))
                    made.append(ran)
                    reached.append((summary["t_s"][-1] / 3600.0, float(summary["bow_displacement_um"]))
                                   if ran and pair[-1] is None else None)
                row[e.name] = {"screening": pair[0], "full": pair[1], "made": tuple(made), "reached": tuple(reached)}
            out.append(row)
        return out


def check_points(match: Match, n: int) -> np.ndarray:
    """``n`` points of the final region, spread out, the least implausible first (where nothing is left:
    of the least implausible sample points)."""
    score = match.waves[-1].score
    kept = np.flatnonzero(score < match.cutoff)
    pool = kept if len(kept) >= POOL * n else np.argsort(score, kind="stable")[:POOL * n]
    first = int(np.argmin(score[pool]))
    return match.space.snapped(match.sample[pool[maximin(match.sample[pool], n, first=first)]])


def least_implausible(match: Match, targets: tuple[Target, ...]) -> tuple[int, float]:
    """The sample point whose largest implausibility of ``targets`` on the final wave's emulators is
    least, among the points the waves leave if they leave any; and that implausibility."""
    final = match.waves[-1]
    most = worst(implausibility(final.emulators, observations(targets), match.noise, match.sample))
    if final.kept.any():
        most = np.where(final.kept, most, np.inf)
    i = int(np.argmin(most))
    return i, float(most[i])


def variant_text(cal: Calibration, u: np.ndarray, max_implausibility: float, wave: int) -> str:
    """The calibrated variant as a sweep file: the paper's twelve experiments at full fidelity with the
    overrides of the least implausible point ``u`` (a labelled variant, never the default)."""
    from llpmodel.coupling.studies.robustness import EXPERIMENTS

    def toml(v: Any) -> str:
        return json.dumps(v) if isinstance(v, str) else repr(float(v))

    overrides = cal.overrides(u)
    lines = [f"# Calibrated variant of {cal.source.name} (llp calibrate; docs/calibration.md): NOT the ledger's default.",
             f"# The least implausible point of the region the printed targets leave after wave {wave} (largest",
             f"# implausibility {max_implausibility:.2f}), written by llp calibrate; run: llp sweep <this file>.",
             "[sweep]",
             f"description = {toml(f'Calibrated variant ({cal.name}): the twelve experiments at the least implausible point')}",
             'ledger = "K1-K6"',
             f"note = {toml('A labelled variant: one setting for all experiments, history-matched to Sec. 3.2; the Fig. 5 runs are blind predictions')}",
             "base = [" + ", ".join(toml(e) for e in EXPERIMENTS) + "]",
             'kind = "run"', "seeds = 1", "", "[set]", '"run.snapshots" = 1']
    lines += [f"{toml(k)} = {toml(v)}" for k, v in overrides.items()]
    return "\n".join(lines + ["", "[[runs]]", ""])


def run_variant(cal: Calibration, match: Match, runs: Runs, variants: Path) -> dict[str, Any]:
    """If the printed targets leave a region: write its least implausible point as a variant in
    ``variants``, run the twelve experiments under it (or read what exists) and test the conclusions."""
    from llpmodel.coupling.cases.sweepspec import load_sweep
    from llpmodel.coupling.studies.robustness import estimates, verdicts
    from llpmodel.coupling.studies.sweep import run_sweep

    final = match.waves[-1]
    if not final.fraction:
        return {}
    i, most = least_implausible(match, printed(cal))
    u = match.space.snapped(match.sample[[i]])[0]
    path = variants / f"calibrated_{cal.name}.toml"
    text = variant_text(cal, u, most, final.number)
    if not path.exists() or path.read_text() != text:
        with replaced_together(path) as (tmp,):
            tmp.write_text(text)
    sweep = load_sweep(path)
    parent = runs.out / cal.name
    if runs.client is not None:
        run_sweep(sweep, parent, runs.client, runs.log)
    e = estimates(sweep, parent, {})
    return {"path": path, "u": u, "estimates": e, "verdicts": verdicts(e),
            "inputs": {inp.name: inp.value(float(x)) for inp, x in zip(cal.inputs, u)}}


@dataclass
class Study:
    cal: Calibration
    match: Match
    runs: Runs
    #: per wave, the share of the cube not ruled out with every target (counterfactual ones too)
    with_counterfactual: list[float]
    sobol: dict[str, Indices]
    #: per target, the share of the cube it alone leaves (final emulators), and per pair
    alone: dict[str, float]
    #: per target, its least implausibility alone over the sample
    alone_min: dict[str, float]
    pairs: dict[tuple[str, str], float]
    #: per pair, the least max(I_a, I_b) over the sample: how far apart two targets are
    pair_min: dict[tuple[str, str], float]
    best: dict[str, Any]
    #: per factor of the discrepancy sds, the share the printed targets leave (final emulators)
    discrepancy_scaled: dict[float, float]
    wall_s: float
    #: the screening against full-fidelity days at points of the final region (:meth:`Runs.check`)
    checks: list[dict[str, Any]]
    #: the calibrated variant, if a region survives (:func:`run_variant`); else empty
    variant: dict[str, Any]


def conclusion_ratios(cal: Calibration, means: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Each conclusion's deciding number (coupling/studies/conclusions.py) from emulated outputs, where
    the calibration has the experiments it needs."""
    d = {k[:-len(".distance")]: np.exp(v) for k, v in means.items() if k.endswith(".distance")}
    s = {k[:-len(".stress")]: np.exp(v) for k, v in means.items() if k.endswith(".stress")}
    out = {}
    if {"wt", "dkk1", "apc", "su5402"} <= set(d):
        out["C1: min(wt, dkk1) / max(apc, SU5402) distance"] = (
            np.minimum(d["wt"], d["dkk1"]) / np.maximum(d["apc"], d["su5402"]))
        out["C2: min(apc, SU5402) / max(wt, dkk1) stress"] = (
            np.minimum(s["apc"], s["su5402"]) / np.maximum(s["wt"], s["dkk1"]))
    if {"wt", "leaders_r18", "leaders_front"} <= set(d):
        out["C3: r18 / wt distance"] = d["leaders_r18"] / d["wt"]
        out["C3: r14-r18 / wt distance"] = d["leaders_front"] / d["wt"]
    if {"leaders_front", "reversed_r1_r5"} <= set(d):
        out["C4: reversed r1-r5 / r14-r18 distance"] = d["reversed_r1_r5"] / d["leaders_front"]
    if "wt.polarity" in means:
        out["C5: wt polarity (h)"] = means["wt.polarity"]
    return out


def analyse(cal: Calibration, match: Match, runs: Runs, wall_s: float, checks: list[dict[str, Any]],
            variant: dict[str, Any]) -> Study:
    """Sobol' indices, the targets' shares alone and in pairs, and the least implausible point, on the
    final wave's emulators."""
    final = match.waves[-1]
    every = observations(cal.targets)
    score = np.zeros(len(match.sample))
    shares = []
    for wave in match.waves:
        score = np.maximum(score, worst(implausibility(wave.emulators, every, match.noise, match.sample)))
        shares.append(float((score < match.cutoff).mean()))

    def f(x: np.ndarray) -> dict[str, np.ndarray]:
        means = {name: em.predict(x)[0] for name, em in final.emulators.items()}
        return {**means, **conclusion_ratios(cal, means)}

    sobol = sobol_indices(f, match.space.names, SOBOL_M, cal.seed)
    last = implausibility(final.emulators, every, match.noise, match.sample)
    names = [o.name for o in every]
    alone = {n: float((last[:, j] < match.cutoff).mean()) if np.isfinite(last[:, j]).all() else float("nan")
             for j, n in enumerate(names)}
    alone_min = {n: float(np.nanmin(last[:, j])) if np.isfinite(last[:, j]).any() else float("nan")
                 for j, n in enumerate(names)}
    pairs, pair_min = {}, {}
    for a in range(len(names)):
        for b in range(a + 1, len(names)):
            both = np.maximum(last[:, a], last[:, b])
            pairs[names[a], names[b]] = float((both < match.cutoff).mean())
            pair_min[names[a], names[b]] = float(both.min())
    # what the tolerances (ledger K1) change: the printed targets' region with their discrepancy
    # sds scaled, on the final emulators
    scaled = {}
    for factor in DISCREPANCY_FACTORS:
        obs = observations(tuple(replace(t, discrepancy=t.discrepancy * factor) for t in printed(cal)))
        scaled[factor] = float((worst(implausibility(final.emulators, obs, match.noise, match.sample))
                                < match.cutoff).mean())
    best = {}
    for label, targets in (("printed", printed(cal)), ("every", cal.targets)):
        i, most = least_implausible(match, targets)
        u = match.space.snapped(match.sample[[i]])[0]
        means = {name: float(em.predict(u[None])[0][0]) for name, em in final.emulators.items()}
        best[label] = {"u": u, "max_implausibility": most,
                       "implausibility": dict(zip(names, map(float, last[i]))),
                       "inputs": {inp.name: inp.value(float(x)) for inp, x in zip(cal.inputs, u)},
                       "means": means}
    return Study(cal, match, runs, shares, sobol, alone, alone_min, pairs, pair_min, best, scaled, wall_s, checks,
                 variant)


def calibrate(cal: Calibration, out: Path, waves: int, client=None, log: Callable[[str], None] = print,
              variants: Path | None = None) -> Study:
    """Run (``client``; None: read what exists) and analyse ``waves`` waves of ``cal``; with ``variants``,
    a surviving region's best point is written there as a variant and the twelve experiments run
    under it."""
    cal.check_waves(waves)
    start = time.perf_counter()
    runs = Runs(cal, out, client, log)
    match = history_match(runs, space_of(cal), observations(printed(cal)), cal.points_of, waves, cal.cutoff,
                          cal.seed, cal.holdout, SAMPLE_M, noise=runs.noise, log=log)
    if not match.waves[0].emulators:
        raise CaseError(f"--out {out}: holds no complete run of {cal.source}'s wave 1 "
                        f"({runs.folder(1)}); nothing written (run llp calibrate without --no-run)")
    done = (len(match.waves) == waves or match.exhausted) and match.waves[-1].complete
    checks = runs.check(check_points(match, cal.checks)) if done and cal.checks else []
    variant = run_variant(cal, match, runs, variants) if done and variants is not None else {}
    return analyse(cal, match, runs, time.perf_counter() - start, checks, variant)
