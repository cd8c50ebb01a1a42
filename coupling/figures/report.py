"""The reproduction report's figures and its markdown (docs/reproduction.md)."""

from __future__ import annotations

import platform
from datetime import date
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

STRESS = ("von_mises_llp", "von_mises_cells", "von_mises_ecm", "pressure_llp")
WHEN = ("run_mean_pa", "last_cycle_pa", "end_pa")
LABEL = {"wt": "wt", "apc": "apc", "su5402": "SU5402", "dkk1": "dkk1"}


def _bow_at(s: dict[str, Any], hours: float) -> float:
    t = np.asarray(s["t_s"])
    bow = np.asarray(s["bow_x_um"])
    return float(np.interp(hours * 3600.0, t, bow) - bow[0])


def _same_start(summaries: dict[str, dict[str, Any]], hours: float) -> bool:
    """The wild type's short per_cell run against the first hours of its day run."""
    if "per_cell/wt" not in summaries:
        return False
    short, day = summaries["per_cell/wt"], summaries["wt"]
    n = len(short["bow_x_um"])
    return short is not day and short["bow_x_um"] == day["bow_x_um"][:n]


def _h(value: float | None) -> str:
    return "never" if value is None else f"{value:.2f} h"


def fig4_png(path: Path, summaries: dict[str, dict[str, Any]], paper: dict[str, tuple[float, float]]) -> None:
    """Bow displacement against time for the four embryos, and distance and stress beside the paper's."""
    fig, (a1, a2, a3) = plt.subplots(1, 3, figsize=(13, 3.8), constrained_layout=True)
    names = list(paper)
    for name in names:
        s = summaries[name]
        t = np.asarray(s["t_s"]) / 3600.0
        a1.plot(t, np.asarray(s["bow_x_um"]) - s["bow_x_um"][0], lw=1, label=LABEL[name])
    a1.set_xlabel("time (h)")
    a1.set_ylabel("bow displacement (µm)")
    a1.legend(fontsize=8)
    a1.set_title("ours, coupled", fontsize=9)
    x = np.arange(len(names))
    a2.bar(x - 0.2, [paper[n][0] for n in names], 0.4, label="paper", color="0.6")
    a2.bar(x + 0.2, [summaries[n]["bow_displacement_um"] for n in names], 0.4, label="ours")
    a2.set_xticks(x, [LABEL[n] for n in names])
    a2.set_ylabel("bow displacement after 1 day (µm)")
    a2.legend(fontsize=8)
    a3.bar(x - 0.2, [paper[n][1] for n in names], 0.4, label="paper", color="0.6")
    a3.bar(x + 0.2, [summaries[n]["stress_readings"]["von_mises_llp"]["run_mean_pa"] for n in names], 0.4,
           label="ours (S1: area-mean von Mises, day mean)")
    a3.set_xticks(x, [LABEL[n] for n in names])
    a3.set_ylabel("mean stress (Pa)")
    a3.legend(fontsize=7)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def fig5_png(path: Path, summaries: dict[str, dict[str, Any]], fig5: tuple[str, ...],
             hours: float | None = None) -> None:
    """Distance against the number of coordinated leader rows, normal and reversed polarity.

    ``hours``: the leader runs' length when shorter than a day; the references are then read at it.
    """
    fig, ax = plt.subplots(figsize=(6, 3.8), constrained_layout=True)
    normal = [n for n in fig5 if n.startswith("leaders")]
    rev = [n for n in fig5 if n.startswith("reversed")]
    rows = {"leaders_r18": 1, "leaders_r17_r18": 2, "leaders_r16_r18": 3, "leaders_front": 5,
            "reversed_r1": 1, "reversed_r1_r2": 2, "reversed_r1_r3": 3, "reversed_r1_r5": 5}
    for group, label, marker in ((normal, "normal (leaders at the bow)", "o"),
                                 (rev, "reversed (leaders at the stern)", "s")):
        ax.plot([rows[n] for n in group], [summaries[n]["bow_displacement_um"] for n in group],
                marker=marker, label=label)
    for ref, style in (("wt", "--"), ("apc", ":")):
        if ref in summaries:
            at = _bow_at(summaries[ref], hours) if hours else summaries[ref]["bow_displacement_um"]
            ax.axhline(at, color="k", ls=style, lw=0.8,
                       label="wt (all rows coordinated)" if ref == "wt" else "apc (never coordinated)")
    ax.set_xlabel("coordinated rows")
    ax.set_ylabel(f"bow displacement after {hours:g} h (µm)" if hours else "bow displacement after 1 day (µm)")
    ax.legend(fontsize=7)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def markdown(summaries: dict[str, dict[str, Any]], paper: dict[str, tuple[float, float]],
             fig4: tuple[str, ...], fig5: tuple[str, ...], readings: tuple[str, ...], c4_hours: float,
             timing: dict[str, Any], hours: float | None, runs: Path, versions: dict[str, Any],
             leader_hours: float | None = None) -> str:
    day = hours or 24.0
    out = [
        "# Reproduction report: the coupled model against Allena & Maini (2014)",
        "",
        f"Made by `llp report --runs {runs}` on {date.today().isoformat()} ({platform.machine()}, "
        f"{timing['ran']} runs made, {timing['reused']} reused, {timing['total_s'] / 60:.0f} min of wall time; "
        f"simulated time {day:g} h per run). Every number on our side is computed by the runs named; the "
        "paper's are as printed in its Sec. 3.2 (the leader-row distances of Sec. 3.3 are not in our copy of "
        "the paper and are not quoted). Choices behind the numbers: docs/interpretation.md. The runs were made "
        f"at git commit `{versions.get('git_commit')}` (physics code `{versions.get('physics_code')}`).",
        "",
        "## Fig. 4: the four embryos",
        "",
        "| case | polarity (ours) | paper | bow displacement (µm) | paper | ours / paper | mean stress (Pa), S1 | paper |",
        "|---|---|---|---|---|---|---|---|",
    ]
    paper_polarity = {"wt": "about 2 h", "apc": "never", "su5402": "never", "dkk1": "about 3 h"}
    for name in fig4:
        s = summaries[name]
        d, st = s["bow_displacement_um"], s["stress_readings"]["von_mises_llp"]["run_mean_pa"]
        out.append(f"| {LABEL[name]} | {_h(s['polarity']['time_h'])} | {paper_polarity[name]} | {d:.0f} | "
                   f"{paper[name][0]:.0f} | {d / paper[name][0]:.2f} | {st:.0f} | {paper[name][1]:.0f} |")
    out += ["", "![Fig. 4](reproduction_fig4.png)", "",
            "## Fig. 5: leader rows (wild-type chemistry)", "",
            *([f"**Screening fidelity: these runs are {leader_hours:g} h long, not a day** (`--leader-hours`); "
               f"the distances are after {leader_hours:g} h and the all-rows row is the wild type's bow at "
               f"{leader_hours:g} h. Compare them with each other, not with a day.", ""] if leader_hours else []),
            "| coordinated rows | normal: bow displacement (µm) | reversed | reversed / normal |",
            "|---|---|---|---|"]
    pairs = (("r18 / r1", "leaders_r18", "reversed_r1"), ("r17-r18 / r1-r2", "leaders_r17_r18", "reversed_r1_r2"),
             ("r16-r18 / r1-r3", "leaders_r16_r18", "reversed_r1_r3"),
             ("r14-r18 / r1-r5", "leaders_front", "reversed_r1_r5"))
    for label, a, b in pairs:
        da, db = summaries[a]["bow_displacement_um"], summaries[b]["bow_displacement_um"]
        out.append(f"| {label} | {da:.0f} | {db:.0f} | {db / da:.2f} |")
    wt_at = _bow_at(summaries["wt"], leader_hours) if leader_hours else summaries["wt"]["bow_displacement_um"]
    out.append(f"| all (wt) | {wt_at:.0f} | | |")
    out += ["", "![Fig. 5](reproduction_fig5.png)", "",
            f"## The c4 reading of Eq. 31 (ledger A5): bow displacement after {c4_hours:g} h (µm)", "",
            f"Each Fig. 4 case under each reading, {c4_hours:g}-hour runs (a screening fidelity). The "
            f"default reading's column is read off the day runs at {c4_hours:g} h; for the wild type a "
            f"{c4_hours:g}-hour run was made as well, and the two agree "
            + ("bit for bit." if _same_start(summaries, c4_hours) else "**not** bit for bit, or the check run "
               "was not made (see the runs)."), "",
            "| case | " + " | ".join(readings) + " |", "|---|" + "---|" * len(readings)]
    for name in fig4:
        cells = [f"{_bow_at(summaries[f'{r}/{name}'], c4_hours):.0f}" if f"{r}/{name}" in summaries
                 else "not run" for r in readings]
        out.append(f"| {LABEL[name]} | " + " | ".join(cells) + " |")
    out += ["", "## What \"average stress\" means (ledger S1): every reading, every Fig. 4 case (Pa)", "",
            "The paper: coordinated migration at low stress (wt 583, dkk1 781 Pa), uncoordinated at high "
            "(apc 1236, SU5402 1068 Pa). The last column says whether a reading orders the cases as the paper "
            "does: max(wt, dkk1) < min(apc, SU5402) (a dkk1 that never polarises is uncoordinated here).", "",
            "| reading | when | " + " | ".join(LABEL[n] for n in fig4) + " | paper's ordering |",
            "|---|---|" + "---|" * len(fig4) + "---|"]
    orderings = {}
    for reading in STRESS:
        for when in WHEN:
            v = {n: summaries[n]["stress_readings"][reading][when] for n in fig4}
            holds = max(v["wt"], v["dkk1"]) < min(v["apc"], v["su5402"])
            orderings[(reading, when)] = holds
            out.append(f"| {reading} | {when.removesuffix('_pa')} | " + " | ".join(f"{v[n]:.0f}" for n in fig4)
                       + f" | {'yes' if holds else 'no'} |")
    out += ["", "## What does not reproduce, and why", ""]
    out += _findings(summaries, paper, orderings)
    out += ["", "## Wall time", "", "Each run's own `wall_s` (runs made two at a time on 2 cores, so each "
            "shared the machine with another).", "", "| run | wall (min) |", "|---|---|"]
    for name, s in summaries.items():
        if name.startswith("per_cell/") and name != "per_cell/wt":
            continue           # the day run itself
        out.append(f"| {name} | {s['wall_s'] / 60:.1f} |")
    return "\n".join(out) + "\n"


def _findings(summaries, paper, orderings) -> list[str]:
    out = []
    wt, dk = summaries["wt"], summaries["dkk1"]
    if dk["polarity"]["time_h"] is None:
        out.append(f"- **dkk1 never polarises**, so it migrates uncoordinated: {dk['bow_displacement_um']:.0f} µm "
                   f"against the paper's 3170. The printed dkk1 equations (Eqs 23-26) kill W within minutes "
                   "and leave c4 and c7 uniform (ledger C3); `cases/variants/dkk1_polarised.toml` asks what a "
                   "dkk1 polarised at 3 h would do (a counterfactual, labelled as such in its outputs).")
    for name in paper:
        d = summaries[name]["bow_displacement_um"]
        ratio = d / paper[name][0]
        if not 0.75 <= ratio <= 1.33 and not (name == "dkk1" and dk["polarity"]["time_h"] is None):
            s = summaries[name]
            why = ""
            if s["polarity"]["time_h"] is not None:
                steady = float(np.mean(s["per_cycle_bow_um"][-60:]))
                why = (f" The wave runs at {steady:.2f} µm per cycle at the end, with the c4 that scales the "
                       f"cells averaging {s['per_cycle']['c4_mean'][-1]:.2f}: each cell's own c4 (ledger A5) "
                       "slows the rear, where c4 falls to about 0.3; the c4-reading table says what the other "
                       "readings do.")
            else:
                why = (" It moves uncoordinated all day: each cell's random amplitude in [0, 0.1] strain and "
                       "period in [60, 120] s (ledger A1) set this; its spread over seeds is not measured yet.")
            out.append(f"- **{LABEL[name]} distance** {d:.0f} µm against the paper's {paper[name][0]:.0f} "
                       f"(ratio {ratio:.2f}).{why}")
    default = orderings[("von_mises_llp", "run_mean_pa")]
    holding = [f"{r} ({w.removesuffix('_pa')})" for (r, w), ok in orderings.items() if ok]
    if not default:
        out.append("- **Stress ordering**: under S1 (area-mean von Mises, day mean) the coordinated wild type "
                   f"carries {wt['stress_readings']['von_mises_llp']['run_mean_pa']:.0f} Pa, not less than the "
                   "uncoordinated apc and SU5402 (table above); readings that give the paper's ordering: "
                   + (", ".join(holding) if holding else "none") + ". The model was not changed to force it.")
    ratios = [summaries[b]["bow_displacement_um"] / summaries[a]["bow_displacement_um"]
              for a, b in (("leaders_r18", "reversed_r1"), ("leaders_r17_r18", "reversed_r1_r2"),
                           ("leaders_r16_r18", "reversed_r1_r3"), ("leaders_front", "reversed_r1_r5"))]
    if min(ratios) < 0.9:
        out.append(f"- **Reversed polarity** moves {min(ratios):.2f}-{max(ratios):.2f} of the normal "
                   "configuration with the same number of leader rows (paper: about as efficient); the "
                   "gap widens with the number of leader rows.")
    pol = wt["polarity"]["time_h"]
    if pol is not None:
        out.append(f"- Wild-type polarity at {pol:.2f} h (paper: about 2 h) under the `contrast` reading; "
                   "Eq. 30's printed thresholds are never met (ledger P1, P2).")
    return out
