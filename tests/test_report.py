"""The reproduction report's tables and verdicts, from synthetic run summaries (coupling/figures/report.py)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from llpmodel.coupling.figures import report as figures_report
from llpmodel.coupling.run.output import complete_run
from llpmodel.coupling.studies.report import FIG4, FIG5, PAPER, plan

READINGS = ("per_cell", "llp_mean", "front_mean", "none")


def summary(distance: float, stress: float, polarity_h: float | None, hours: float = 24.0) -> dict:
    t = np.linspace(0.0, hours * 3600.0, 11)
    readings = {name: {"run_mean_pa": stress, "last_cycle_pa": stress, "end_pa": stress}
                for name in figures_report.STRESS}
    return {"t_s": t.tolist(), "bow_x_um": (90.0 + distance * t / t[-1]).tolist(),
            "bow_displacement_um": distance, "stress_readings": readings,
            "polarity": {"time_h": polarity_h}, "wall_s": 60.0}


def summaries(stress: dict[str, float]) -> dict[str, dict]:
    out = {"wt": summary(2400.0, stress["wt"], 1.75), "apc": summary(200.0, stress["apc"], None),
           "su5402": summary(400.0, stress["su5402"], None), "dkk1": summary(300.0, stress["dkk1"], None)}
    for k, name in enumerate(FIG5):
        out[name] = summary(100.0 * (k + 1), 500.0, 1.75)
    for reading in READINGS:
        for name in FIG4:
            out[f"{reading}/{name}"] = summary(out[name]["bow_displacement_um"] / 6, 500.0, None, hours=4.0)
    out["per_cell/wt"]["bow_x_um"] = out["wt"]["bow_x_um"][:len(out["per_cell/wt"]["bow_x_um"])]
    return out


def text(stress: dict[str, float]) -> str:
    return figures_report.markdown(summaries(stress), PAPER, FIG4, FIG5, READINGS, 4.0,
                                   {"ran": 1, "reused": 0, "total_s": 60.0}, None, Path("runs/report"),
                                   {"git_commit": "abc", "physics_code": "def"})


def test_the_paper_ordering_verdict_follows_the_numbers() -> None:
    paper_like = text({"wt": 500.0, "dkk1": 700.0, "apc": 1200.0, "su5402": 1000.0})
    opposite = text({"wt": 700.0, "dkk1": 300.0, "apc": 320.0, "su5402": 1000.0})
    row = "| von_mises_llp | run_mean | "
    assert next(line for line in paper_like.splitlines() if line.startswith(row)).endswith("| yes |")
    assert next(line for line in opposite.splitlines() if line.startswith(row)).endswith("| no |")
    assert "readings that give the paper's ordering: none" in opposite


def test_distances_ratios_and_findings() -> None:
    md = text({"wt": 500.0, "dkk1": 700.0, "apc": 1200.0, "su5402": 1000.0})
    assert "| wt | 1.75 h | about 2 h | 2400 | 2480 | 0.97 | 500 | 583 |" in md
    assert "| dkk1 | never | about 3 h | 300 | 3170 | 0.09 |" in md
    assert "**dkk1 never polarises**" in md and "**wt distance**" not in md     # 0.97 is within the band
    assert "**SU5402 distance** 400" not in md and "**apc distance**" not in md
    assert "| r18 / r1 | 100 | 500 | 5.00 |" in md
    assert "agree bit for bit." in md
    assert "commit `abc`" in md


def test_plan_and_reuse(tmp_path: Path) -> None:
    jobs = plan(tmp_path)
    names = [(case.name, parent.relative_to(tmp_path).as_posix()) for case, parent in jobs]
    assert len(jobs) == 12 + 3 * 4 + 1
    assert ("wt", ".") in names and ("wt", "c4_readings/per_cell") in names
    assert ("apc", "c4_readings/per_cell") not in names          # read off the day run
    assert all(not complete_run(case, parent) for case, parent in jobs)


def test_a_complete_run_made_from_another_checkout_is_reused(tmp_path: Path) -> None:
    """Reuse compares the configuration, not where the case files lay: a run made from another
    checkout (every ``source`` path differs) is complete; one parameter changed makes it not."""
    import json

    from llpmodel.coupling import ROOT
    from llpmodel.coupling.run.output import source_version

    case, parent = plan(tmp_path)[0]
    folder = parent / case.name
    folder.mkdir(parents=True)
    config = json.loads(json.dumps(case.resolved()))
    elsewhere = json.loads(json.dumps(config).replace(str(ROOT), "/elsewhere/checkout"))
    elsewhere["source"] = "/elsewhere/checkout/cases/run/wt.toml"
    assert elsewhere != config
    (folder / "config.json").write_text(json.dumps(elsewhere))
    (folder / "versions.json").write_text(json.dumps({"physics_code": source_version()}))
    (folder / "summary.json").write_text(json.dumps({"status": "complete"}))
    assert complete_run(case, parent)
    elsewhere["duration_s"] = config["duration_s"] + 1
    (folder / "config.json").write_text(json.dumps(elsewhere))
    assert not complete_run(case, parent)
