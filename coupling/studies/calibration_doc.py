"""docs/calibration.md: the question, the inputs and targets, the emulators' check, the Sobol' indices,
the waves of history matching and the answer in plain words, all from the study's runs."""

from __future__ import annotations

import datetime
import json
import platform
from pathlib import Path
import numpy as np

from llpmodel.coupling.cases.calibration import LOG_OUTPUTS, OUTPUTS, Calibration
from llpmodel.coupling.figures import calibration as figures
from llpmodel.coupling.run.output import replaced_together, source_version, versions
from llpmodel.coupling.studies import calibrate
from llpmodel.coupling.studies.calibrate import Study

#: an input "decides" an output when its total index is at least this
DECIDES = 0.1


def _fmt_value(output: str, value: float) -> str:
    return f"{value:.2f} h" if output == "polarity" else f"{value:.0f} {OUTPUTS[output]}"


def _emulated(name: str, value: float) -> float:
    return float(np.exp(value)) if name.split(".")[-1] in LOG_OUTPUTS else float(value)


def _inputs_table(cal: Calibration) -> list[str]:
    rows = ["| input | ledger | range | scale | case keys | note |", "|---|---|---|---|---|---|"]
    for i in cal.inputs:
        rng = ", ".join(i.levels) if i.categorical else f"{i.label(i.low)} .. {i.label(i.high)}"
        scale = f"categorical ({len(i.levels)} levels)" if i.categorical else i.scale
        rows.append(f"| {i.name} | {i.ledger} | {rng} | {scale} | {', '.join(f'`{k}`' for k in i.keys)} | {i.note} |")
    return rows


def _targets_table(cal: Calibration) -> list[str]:
    rows = ["| target | experiment | paper | observation sd | discrepancy sd | ruled out beyond (I > cut-off, no emulator error) |",
            "|---|---|---|---|---|---|"]
    for t in cal.targets:
        unit = OUTPUTS[t.output]
        sd = (lambda s: f"{s:.0%}") if t.log else (lambda s: f"{s:g} h")
        band = np.sqrt(t.variance) * cal.cutoff
        if t.log:
            span = f"{t.value * np.exp(-band):.0f} .. {t.value * np.exp(band):.0f} {unit}"
        else:
            span = f"{t.value - band:.2f} .. {t.value + band:.2f} h"
        star = " (counterfactual)" if t.counterfactual else ""
        rows.append(f"| {t.name} | {t.experiment}{star} | {_fmt_value(t.output, t.value)} | {sd(t.observation)} | "
                    f"{sd(t.discrepancy)} | {span} |")
    return rows


def _walls(study: Study) -> list[float]:
    out = []
    for wave in study.match.waves:
        for e in study.cal.experiments:
            for run in study.cal.sweep(f"wave{wave.number}", e, wave.design).runs:
                path = study.runs.folder(wave.number) / run.name / "summary.json"
                if path.exists():
                    out.append(float(json.loads(path.read_text()).get("wall_s", 0.0)))
    return out


def _deciders(study: Study, output: str) -> str:
    ix = study.sobol.get(output)
    if ix is None:
        return "not emulated"
    order = np.argsort(-ix.total)
    named = [f"{ix.names[k]} (ST {ix.total[k]:.2f})" for k in order if ix.total[k] >= DECIDES]
    return ", ".join(named) if named else f"no input has ST >= {DECIDES:g}"


def _pair_table(study: Study) -> list[str]:
    """Which targets can hold together: each target alone (diagonal) and each pair, as the share of
    the space it leaves and, where it leaves none, the least largest implausibility (how far from 3)."""
    names = [t.name for t in study.cal.targets]

    def cell(share: float, least: float) -> str:
        return "n/a" if not np.isfinite(share) else f"{share:.1%}" if share > 0 else f"none ({least:.1f})"

    lines = ["Each target alone (diagonal) and each pair of targets together, on the final wave's emulators: the "
             "share of the input space not ruled out, or, where none is left, the least largest implausibility "
             "over the space (cut-off 3; the further above it, the further apart):", "",
             "| | " + " | ".join(names) + " |", "|---|" + "---|" * len(names)]
    for i, a in enumerate(names):
        row = []
        for j, b in enumerate(names):
            if j < i:
                row.append("")
            elif j == i:
                row.append(f"**{cell(study.alone[a], study.alone_min[a])}**")
            else:
                key = (a, b) if (a, b) in study.pairs else (b, a)
                row.append(cell(study.pairs[key], study.pair_min[key]))
        lines.append(f"| {a} | " + " | ".join(row) + " |")
    return lines


def _ratios(study: Study) -> list[str]:
    """Two experiments' targets of the same output whose ratio in the paper no run gives: the ratio at
    the same inputs over every run of every wave where both ran, against the paper's."""
    y, out = study.match.y, []
    logged = [t for t in study.cal.targets if t.log]
    for i, a in enumerate(logged):
        for b in logged[i + 1:]:
            ya, yb = y.get(f"{a.experiment}.{a.output}"), y.get(f"{b.experiment}.{b.output}")
            if a.output != b.output or ya is None or yb is None:
                continue
            both = np.isfinite(ya) & np.isfinite(yb)
            if both.sum() < 2:
                continue
            ratio, paper = np.exp(yb[both] - ya[both]), b.value / a.value
            if not ratio.min() <= paper <= ratio.max():
                label = " (counterfactual)" if a.counterfactual or b.counterfactual else ""
                out.append(f"{b.experiment} / {a.experiment} {a.output}{label} {ratio.min():.2f}-{ratio.max():.2f} "
                           f"over {both.sum()} points (paper {paper:.2f})")
    if not out:
        return []
    return ["- **Ratios the runs never give** (two experiments at the same inputs, every run of every wave where "
            "both ran): " + "; ".join(out) + "."]


def answer(study: Study) -> list[str]:
    """The answer in plain words, from the numbers."""
    cal, match = study.cal, study.match
    final = match.waves[-1]
    lines = []
    if not final.complete:
        made, needed = study.runs.made[final.number]
        lines.append(f"- **Provisional**: wave {final.number} has {made} of its {needed} runs so far; what follows "
                     "is from the runs that exist, and changes as the rest are made (`llp calibrate` resumes).")
    printed = [t for t in cal.targets if not t.counterfactual]
    if final.fraction > 0:
        lines.append(f"- **The printed model's targets can hold together**: after wave {final.number}, "
                     f"{final.fraction:.3%} of the input space is not ruled out by any of the "
                     f"{len(printed)} targets of the printed experiments.")
    else:
        lines.append(f"- **No setting of the inputs within their ranges meets the printed model's targets "
                     f"together**: after wave {final.number} every point of the space is ruled out by at least one "
                     f"of the {len(printed)} targets of the printed experiments (cut-off {match.cutoff:g}). The least "
                     f"implausible point still has a largest implausibility of "
                     f"{study.best['printed']['max_implausibility']:.1f}.")
    if len(printed) < len(cal.targets):
        share = study.with_counterfactual[-1]
        lines.append(f"- With the counterfactual targets too ({', '.join(t.name for t in cal.targets if t.counterfactual)}):"
                     f" {share:.3%} of the space is not ruled out; the least implausible point has a largest "
                     f"implausibility of {study.best['every']['max_implausibility']:.1f}.")
    never = [n for n, f in study.alone.items() if f == 0]
    if never:
        lines.append("- **Targets no setting meets even alone** (least implausibility of the target by itself): "
                     + "; ".join(f"{n} ({study.alone_min[n]:.1f})" for n in never) + ".")
    conflicts = sorted(((m, a, b) for (a, b), m in study.pair_min.items()
                        if study.pairs[a, b] == 0 and study.alone[a] > 0 and study.alone[b] > 0), reverse=True)
    if conflicts:
        lines.append("- **Targets each met somewhere but never together** (least max(I_a, I_b) over the space: how far "
                     "apart they are): " + "; ".join(f"{a} with {b} ({m:.1f})" for m, a, b in conflicts) + ".")
    elif not never:
        lines.append("- Every target is met somewhere, and every pair of targets together.")
    lines += _ratios(study)
    lines.append("- **What the tolerances change** (ledger K1): with every discrepancy sd scaled, the share of the "
                 "space the printed targets leave, on the final wave's emulators alone: "
                 + ", ".join(f"x{k:g}: {v:.3%}" for k, v in study.discrepancy_scaled.items()) + ".")
    lines.append("- **Which inputs decide them** (total Sobol' index at least "
                 f"{DECIDES:g}, on the final emulators):")
    seen = set()
    for t in cal.targets:
        out = f"{t.experiment}.{t.output}"
        if out not in seen:
            seen.add(out)
            lines.append(f"  - {out}: {_deciders(study, out)}")
    return lines


def _best_table(study: Study, label: str) -> list[str]:
    cal, best = study.cal, study.best[label]
    rows = [", ".join(f"{i.name} = {i.label(best['inputs'][i.name])}" for i in cal.inputs), "",
            "| target | paper | emulated there | implausibility |", "|---|---|---|---|"]
    for t in cal.targets:
        out = f"{t.experiment}.{t.output}"
        value = best["means"].get(out)
        there = "n/a" if value is None else _fmt_value(t.output, _emulated(out, value))
        rows.append(f"| {t.name} | {_fmt_value(t.output, t.value)} | {there} | {best['implausibility'][t.name]:.2f} |")
    return rows


def _checks(study: Study) -> list[str]:
    """The screening against full-fidelity days at points of the final region (ledger K5)."""
    cal = study.cal
    head = ["**The screening inside the region** (ledger K5): "]
    if not study.checks:
        return [head[0] + (f"measured once the last wave is complete, at {cal.checks} of its points "
                           "(every experiment at full fidelity over its whole day beside its screening run); "
                           "not measured yet." if cal.checks else "not measured (the file's `checks` is 0)."), ""]
    made = [m for row in study.checks for e in cal.experiments for m in row[e.name]["made"]]
    so_far = "" if all(made) else f" ({sum(made)} of their {len(made)} runs made so far; `llp calibrate` makes the rest)"
    lines = [head[0] + f"every experiment at {len(study.checks)} points of the final region (the least implausible "
             f"first), at the file's screening fidelity and at the case's own over the whole day (one snapshot){so_far}:",
             "",
             "| point | experiment | distance, screening (µm) | full (µm) | full / screening | stress, screening (Pa) "
             "| full (Pa) | full / screening |", "|---|---|---|---|---|---|---|---|"]
    for k, row in enumerate(study.checks, 1):
        for e in cal.experiments:
            s, f = row[e.name]["screening"], row[e.name]["full"]
            if s is None or f is None:
                cell = [f"{x[0]:.0f}" if x is not None else f"failed at {at[0]:.2f} h ({at[1]:.0f} µm)" if ran
                        else "not made yet" for x, ran, at in zip((s, f), row[e.name]["made"], row[e.name]["reached"])]
                lines.append(f"| {k} | {e.name} | {cell[0]} | {cell[1]} | n/a | | | |")
                continue
            lines.append(f"| {k} | {e.name} | {s[0]:.0f} | {f[0]:.0f} | {f[0] / s[0]:.3f} | {s[1]:.0f} | {f[1]:.0f} | "
                         f"{f[1] / s[1]:.3f} |")
    lines += ["", *_check_account(study), ""]
    for k, row in enumerate(study.checks, 1):
        lines.append(f"Point {k}: " + ", ".join(f"{i.name} = {i.label(row['inputs'][i.name])}" for i in cal.inputs) + ".")
    return lines + [""]


def _check_account(study: Study) -> list[str]:
    """The check table in words: the ratios where both days exist, and the full days that failed where
    their screening run did not."""
    both = [(row[e.name]["screening"], row[e.name]["full"]) for row in study.checks for e in study.cal.experiments
            if row[e.name]["screening"] is not None and row[e.name]["full"] is not None]
    lines = []
    if both:
        d = [f[0] / s[0] for s, f in both]
        st = [f[1] / s[1] for s, f in both]
        lines.append(f"Where both days exist ({len(both)} pairs), full / screening is {min(d):.2f}-{max(d):.2f} in "
                     f"distance and {min(st):.2f}-{max(st):.2f} in stress.")
    lost = [(k, e.name, row[e.name]["reached"][1]) for k, row in enumerate(study.checks, 1) for e in study.cal.experiments
            if row[e.name]["screening"] is not None and row[e.name]["full"] is None and row[e.name]["made"][1]]
    if lost:
        lines.append(f"{len(lost)} full day{'s' if len(lost) > 1 else ''} failed where the screening run of the same point did not ("
                     + "; ".join(f"point {k} {name} at {t:.2f} h, {bow:.0f} µm" for k, name, (t, bow) in lost)
                     + "): there the screening's numbers are of runs the full-fidelity model cannot make.")
    return lines


def _variant(study: Study) -> list[str]:
    """The twelve experiments under the calibrated variant, beside the paper; the conclusions."""
    from llpmodel.coupling.studies.report import PAPER

    v = study.variant
    if not v:
        final = study.match.waves[-1]
        why = ("no region survives the printed targets" if final.fraction == 0 else
               "the waves are not all complete yet")
        return ["## A calibrated variant", "", f"None: {why}, so no setting is proposed and nothing is run under one.", ""]
    lines = ["## The calibrated variant: the twelve experiments under it", "",
             f"`{v['path'].name}` (a sweep file of the twelve experiments at full fidelity, in cases/variants; a "
             "labelled variant, never the default): " + ", ".join(
                 f"{i.name} = {i.label(v['inputs'][i.name])}" for i in study.cal.inputs) + ". The Fig. 5 leader "
             "and reversed runs are **blind predictions**: the paper's leader distances are not in our copy and "
             "were not sought.", "",
             "| experiment | day distance (µm) | paper | mean stress (Pa) | paper | polarity (h) |", "|---|---|---|---|---|---|"]
    for name, e in v["estimates"].items():
        paper = PAPER.get(name)
        d = "n/a" if e.distance is None else f"{e.distance:.0f}"
        st = "n/a" if e.stress is None else f"{e.stress:.0f}"
        pol = "never" if e.polarity_h is None else f"{e.polarity_h:.2f}"
        lines.append(f"| {name} | {d} | {paper[0]:.0f} | {st} | {paper[1]:.0f} | {pol} |" if paper else
                     f"| {name} | {d} (prediction) | withheld | {st} | | {pol} |")
    lines += ["", "The paper's five conclusions under it, by the robustness map's criteria (coupling/studies/conclusions.py):", ""]
    lines += [f"- {title}: **{verdict.word}**: {verdict.numbers}" for title, verdict in v["verdicts"].items()]
    return lines + [""]


def markdown(study: Study, out: Path, figs: dict[str, str]) -> str:
    cal, match = study.cal, study.match
    v = versions()
    today = datetime.date.today().isoformat()
    walls = _walls(study)
    lines = [
        "# What would it take? History matching the printed model to the paper's Sec. 3.2",
        "",
        f"Made by `llp calibrate {cal.source.name}` on {today} ({platform.machine()}) from the runs in "
        f"`{out / cal.name}`, at git commit `{v.get('git_commit')}` (physics code `{source_version()}`). "
        f"The calibration file: `cases/calibration/{cal.source.name}`. Nothing here changes the ledger's "
        "default (docs/interpretation.md); a setting found here would be a labelled variant.",
        "",
        "## The question",
        "",
        "Is there one setting of the free parameter and of the paper's open readings, the same for every "
        "experiment, under which the paper's Sec. 3.2 numbers hold together? If not, which targets conflict "
        "with which, and which inputs decide them? The method is history matching (Craig et al. 1997; "
        "Vernon et al. 2010; Andrianakis et al. 2015): Gaussian-process emulators of each output, fitted to "
        "designed runs, rule out the inputs whose implausibility exceeds the cut-off, in waves that each "
        "design their runs in the region not yet ruled out (coupling/stats/history.py).",
        "",
        "## Inputs, experiments, targets",
        "",
        *_inputs_table(cal),
        "",
        "A categorical input is a coordinate of the design's unit cube read as one of its k levels (equal "
        "shares); the emulators take it as k indicator columns (ledger K4).",
        "",
        "| experiment | case | simulated hours | note |",
        "|---|---|---|---|",
        *[f"| {e.name} | `{e.case}` | {e.hours:g} | {e.counterfactual or ('outputs only, never a target' if not any(t.experiment == e.name for t in cal.targets) else '')} |"
          for e in cal.experiments],
        "",
        *_targets_table(cal),
        "",
        "The paper prints one number per target and no error bar: the tolerances are the file's choice and "
        "the ledger's (K1). Distances and stresses are emulated and matched in log, so their standard "
        "deviations are relative. Targets marked counterfactual belong to an experiment that is not the "
        "printed model (dkk1 cannot polarise as printed, ledger C3; its targets are reached only through "
        "the fixed polarity of X3): the waves are refocused on the printed targets alone, and the answer "
        "is given with and without the counterfactual ones.",
        "",
        "**Fidelity: screening.** Every run here is at the file's fidelity "
        f"({', '.join(f'`{k}` = {val}' for k, val in cal.fidelity.items())}), the experiment's hours as above, "
        "the day extrapolated from the last simulated hour (the robustness map's estimate, "
        "coupling/studies/robustness.py). Its error against full-fidelity days was measured at the ledger's "
        "default in docs/robustness.md (the wild type +25 %, the unpolarised mutants +1-3 %).",
        "",
    ]
    if match.noise:
        lines += ["**The seed spread** (simulator variance, ledger K2): at wave 1's first "
                  f"{cal.replicates} points, seeds {', '.join(map(str, (0, *cal.replicate_seeds[:-1])))} and {cal.replicate_seeds[-1]}; "
                  "the standard deviation over seeds, per output: "
                  + ", ".join(f"{k} {np.sqrt(val):.1%}" if k.split('.')[-1] in LOG_OUTPUTS else f"{k} {np.sqrt(val):.2f} h"
                              for k, val in sorted(match.noise.items())) + ".", ""]
    lines += _checks(study)
    lines += ["## The waves", "",
              "| wave | design points | designed in | runs failed | not ruled out (printed targets) | "
              "with the counterfactual targets |", "|---|---|---|---|---|---|"]
    for wave, share in zip(match.waves, study.with_counterfactual):
        failed = study.runs.failed.get(wave.number, [])
        made, needed = study.runs.made.get(wave.number, (0, 0))
        state = "" if wave.complete else f" ({made} of {needed} runs made so far)"
        lines.append(f"| {wave.number} | {len(wave.design)}{state} | {wave.focus} | {len(failed)} | "
                     f"{wave.fraction:.3%} | {share:.3%} |")
    lines.append("")
    if match.exhausted:
        lines += [f"The waves stop after wave {match.waves[-1].number}: nothing was left after a wave designed in the "
                  "least implausible part of the space either, and a point ruled out stays ruled out, so no later "
                  "wave could leave one.", ""]
    for wave in match.waves:
        if study.runs.failed.get(wave.number):
            lines += [f"Failed runs of wave {wave.number} (outputs left out of the emulators): "
                      + "; ".join(study.runs.failed[wave.number][:8])
                      + (" ..." if len(study.runs.failed[wave.number]) > 8 else ""), ""]
        if wave.unemulated:
            lines += [f"Not emulated in wave {wave.number} (too few finite outputs): {', '.join(wave.unemulated)}.", ""]
    lines += ["The share of the space not ruled out is measured on a fixed scrambled Sobol' sample of "
              f"{len(match.sample)} points of the input cube. Per wave, the minimum-implausibility projections "
              "(below the diagonal: the least implausibility over every other input, in each cell of a pair's "
              "grid; above it: the share of the cell not ruled out; on the diagonal: along one input):", ""]
    for wave in match.waves:
        lines += [f"![wave {wave.number}]({figs[f'wave{wave.number}']})", ""]
    lines += ["## The emulators, checked on held-out runs", "",
              f"Each wave holds out every {cal.holdout}th point of its design, fits the emulators to the other "
              "runs (all waves so far), and predicts the held-out runs: the standardised error is (run - mean) / "
              "sd, with the emulator's and the fitted scatter's variance; about 95 % of them should lie within "
              "±1.96. Then the emulators are refitted on every run.", "",
              "| wave | output | runs fitted | held out | within ±1.96 | largest abs. error |", "|---|---|---|---|---|---|"]
    for wave in match.waves:
        for name, val in wave.validation.items():
            lines.append(f"| {wave.number} | {name} | {val.n_train} | {val.n_test} | {val.coverage:.0%} | {val.largest:.2f} |")
    lines += ["", f"![emulator validation]({figs['validation']})", ""]
    lines += ["## Which inputs the results depend on: Sobol' indices", "",
              "First-order (S1: the input alone) and total (ST: with all its interactions) indices of every "
              "emulated output and of each conclusion's deciding number (coupling/studies/conclusions.py), "
              f"on the final wave's emulator means over the whole input space (Saltelli's design, 2^{calibrate.SOBOL_M} base "
              "points; SALib), with 95 % bootstrap intervals. Distances and stresses are in log.", "",
              f"![Sobol' indices]({figs['sobol']})", "",
              "| output | leading inputs: ST ± 95 % (S1 ± 95 %) |", "|---|---|"]
    for name, ix in study.sobol.items():
        order = np.argsort(-ix.total)[:3]
        lines.append(f"| {name} | " + "; ".join(
            f"{ix.names[k]} {ix.total[k]:.2f} ± {ix.total_conf[k]:.2f} ({ix.first[k]:.2f} ± {ix.first_conf[k]:.2f})"
            for k in order) + " |")
    lines += ["", "## The answer", "", *answer(study), "", *_pair_table(study), "",
              "The least implausible point of the printed targets (on the final wave's emulators):", "",
              *_best_table(study, "printed"), ""]
    if any(t.counterfactual for t in cal.targets):
        lines += ["The least implausible point with the counterfactual targets too:", "",
                  *_best_table(study, "every"), ""]
    lines += _variant(study)
    lines += ["## Cost", "",
              f"{len(walls)} runs of the waves on disk; " + (
                  f"mean wall time a run {np.mean(walls):.0f} s, longest {np.max(walls):.0f} s, "
                  f"{sum(walls) / 3600:.2f} core-hours in all (each run on one thread, two workers sharing "
                  "this machine's 2 cores, so these are upper bounds)." if walls else "none yet.")
              + f" This call took {study.wall_s / 60:.1f} min.", ""]
    if walls:
        per_wave = [len(w.design) * len(cal.experiments) for w in match.waves]
        lines += ["A wave's runs are independent, so on N workers it takes about max(runs x mean / N, longest); "
                  "wave 1 adds its seed replicates "
                  f"({cal.replicates * len(cal.replicate_seeds) * len(cal.experiments)} runs):", "",
                  "| workers | " + " | ".join(f"wave {w.number} ({n} runs), h" for w, n in zip(match.waves, per_wave)) + " |",
                  "|---|" + "---|" * len(per_wave)]
        for n in (2, 8, 32, 128):
            extra = [cal.replicates * len(cal.replicate_seeds) * len(cal.experiments)] + [0] * (len(per_wave) - 1)
            hours = [max((r + x) * np.mean(walls) / n, np.max(walls)) / 3600 for r, x in zip(per_wave, extra)]
            lines.append(f"| {n} | " + " | ".join(f"{h:.2f}" for h in hours) + " |")
        lines.append("")
    return "\n".join(lines) + "\n"


def write(study: Study, docs: Path, out: Path) -> Path:
    """docs/calibration.md and its figures, replaced together."""
    cal, match = study.cal, study.match
    names = {f"wave{w.number}": f"calibration_wave{w.number}.png" for w in match.waves}
    names |= {"sobol": "calibration_sobol.png", "validation": "calibration_validation.png"}
    targets = [docs / "calibration.md", *(docs / n for n in names.values())]
    with replaced_together(*targets) as tmps:
        md, *pngs = tmps
        paths = dict(zip(names, pngs))
        ticks = [i.levels if i.categorical else (i.label(i.low), i.label(i.high)) for i in cal.inputs]
        for wave in match.waves:
            figures.projections_png(paths[f"wave{wave.number}"], match.sample, wave.score, match.space.names,
                                    match.space.levels, ticks, match.cutoff,
                                    f"{cal.name}, wave {wave.number}: printed targets ({wave.fraction:.3%} not ruled out)")
        outputs = list(study.sobol)
        figures.sobol_png(paths["sobol"], outputs, match.space.names,
                          np.array([study.sobol[o].first for o in outputs]),
                          np.array([study.sobol[o].total for o in outputs]), f"{cal.name}: Sobol' indices")
        errors: dict[str, np.ndarray] = {}
        for wave in match.waves:
            for name, val in wave.validation.items():
                errors[name] = np.concatenate([errors.get(name, np.empty(0)), val.errors])
        figures.validation_png(paths["validation"], errors, f"{cal.name}: held-out runs, every wave")
        md.write_text(markdown(study, out, names))
    return docs / "calibration.md"

