"""What a dkk1 that polarised would do: a counterfactual beside the printed dkk1.

In the dkk1 mutant the paper reports that neither Wnt/β-catenin nor FGF
signalling is activated, yet cxcr4b and cxcr7b still split front from rear
and the LLP polarises at about 23 hpf (3 h into the run), then migrates
3170 µm in a day.  The printed dkk1 equations (Eqs 23-26) cannot do that
(docs/interpretation.md, C3): in the front F rises within minutes to
Pb/(Pb + Rb) = 0.138, above Sa/Ra = 0.0125, so Ra W F outgrows Sa W and W
dies everywhere; F then has neither source nor sink and freezes, and c4 and
c7 stay uniform.  No reading of the polarity switch (Eq. 30) ever holds, so
the printed dkk1 (cases/run/dkk1.toml) migrates uncoordinated all day,
349 µm (docs/reproduction.md).

cases/variants/dkk1_polarised.toml asks the counterfactual question instead
(docs/interpretation.md, X3): the same chemistry and mechanics, but the
polarity time fixed at 3 h by the case file, not computed.  Every output of
such a run says so (``summary["polarity"]["source"]`` is
``"counterfactual (case file)"``, and the chemistry's own latch, never, is
kept beside it).

What to look at: the two bows are one curve until the counterfactual
polarity time (the same chemistry, the same cells with the same random
amplitudes and periods), a slow uncoordinated drift of about 15 µm an
hour.  After it the coordinated wave carries the polarised LLP forward once
a cycle: 128.7 µm at 4 h against the printed dkk1's 60.4, about 83 µm in
the hour after the polarity against 14.  Its c4 is uniform and high (it
tends to 1 - F = 0.865 everywhere), so every cell pushes alike, which the
wild type's rear cells, low in c4, do not.

    python examples/dkk1_polarised.py     # writes dkk1_polarised.png here
"""

from __future__ import annotations

import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from matplotlib.figure import Figure

import llpmodel.coupling.api as llp
from llpmodel.coupling import ROOT

VARIANT = ROOT / "cases" / "variants" / "dkk1_polarised.toml"


def main(hours: float = 4.0, out: Path = Path("."), mesh_size: float | None = None,
         overrides: Mapping[str, Any] | None = None, polarity_time: str | None = None) -> dict[str, Any]:
    """Run the printed dkk1 (cases/run/dkk1.toml) and the counterfactual one polarised at 3 h
    (cases/variants/dkk1_polarised.toml) for ``hours``, and draw both bows into
    ``out/dkk1_polarised.png``.

    ``polarity_time`` (e.g. ``"2 min"``) moves the counterfactual polarity, which must lie within
    the run; ``mesh_size`` and ``overrides`` (dotted keys, applied to both runs) as in
    wild_type.py.  Returns each run's series and polarity: ``"printed"`` and ``"polarised"``.
    """
    polarised = {**(overrides or {}), **({} if polarity_time is None else {"coupling.polarity_time": polarity_time})}
    runs = {"printed": llp.run(llp.load("dkk1", overrides=overrides), hours=hours, mesh_size=mesh_size),
            "polarised": llp.run(llp.load(VARIANT, overrides=polarised), hours=hours, mesh_size=mesh_size)}

    fig = Figure(figsize=(7, 3.5), layout="constrained")
    ax = fig.subplots()
    for label, res in runs.items():
        ax.plot(res.t_h, res.bow_um - res.bow_um[0], lw=0.8,
                label=f"{label} dkk1: {res.summary['bow_displacement_um']:.1f} µm")
    counterfactual = runs["polarised"].polarity_h
    ax.axvline(counterfactual, color="k", ls="--", lw=0.8)
    ax.text(counterfactual, ax.get_ylim()[1], f" polarity fixed at {counterfactual:.2f} h (counterfactual)",
            va="top", fontsize=7)
    ax.legend(loc="center left", fontsize=8)
    ax.set_xlabel("time (h)")
    ax.set_ylabel("bow displacement (µm)")
    ax.set_title("dkk1 as printed (never polarises) and as if it polarised", fontsize=9)
    Path(out).mkdir(parents=True, exist_ok=True)
    figure = Path(out) / "dkk1_polarised.png"
    fig.savefig(figure, dpi=110)
    return {"t_h": runs["printed"].t_h, "figure": figure,
            **{label: {"bow_um": res.bow_um - res.bow_um[0], "polarity_h": res.polarity_h,
                       "polarity_source": res.summary["polarity"]["source"],
                       "chemistry_polarity_h": res.summary["polarity"]["chemistry_time_h"],
                       "bow_displacement_um": res.summary["bow_displacement_um"]}
               for label, res in runs.items()}}


if __name__ == "__main__":
    result = main(out=Path(sys.argv[1]) if len(sys.argv) > 1 else Path("."))
    print(f"printed dkk1 {result['printed']['bow_displacement_um']:.1f} µm, polarised at "
          f"{result['polarised']['polarity_h']:g} h {result['polarised']['bow_displacement_um']:.1f} µm "
          f"-> {result['figure']}")
