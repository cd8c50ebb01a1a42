"""Each embryo's pattern after one day on a coarse mesh (Sec. 3.1; docs/interpretation.md, patterns at 24 h).

Expected values are derived here from the equations (fixed points, closed
forms), not copied from the paper.
"""

from __future__ import annotations

import numpy as np
import pytest

from llpmodel.coupling.cases.case import load_case
from llpmodel.coupling.run.chemrun import ChemResult, run_chem
from llpmodel.coupling.llp.polarity import READINGS

from .conftest import CASES


@pytest.fixture(scope="module")
def day() -> dict[str, ChemResult]:
    return {name: run_chem(load_case(CASES / f"{name}.toml").with_overrides(mesh_size=4.0), None,
                           progress=False)
            for name in ("wt", "apc", "su5402", "dkk1")}


def means(result: ChemResult) -> dict[str, float]:
    return result.summary["final_region_means"]


def test_wild_type_is_polarised(day: dict[str, ChemResult]) -> None:
    m = means(day["wt"])
    assert m["W_front"] > 0.9 and m["W_rear"] < 0.15          # Wnt in the front
    assert m["F_rear"] - m["F_front"] > 0.4                    # FGF in the rear
    assert m["c4_front"] - m["c4_rear"] > 0.4                  # cxcr4b in the front
    assert m["c7_rear"] - m["c7_front"] > 0.6                  # cxcr7b in the rear
    # c4 -> 1 - (Rc/Pc) F and c7 -> 1 - (Rd/Pd) W pointwise, Rc/Pc = Rd/Pd = 1 (slow for c7)
    s = day["wt"].state
    assert np.abs(s["c4"] - (1 - s["F"])).max() < 0.05
    t_h = day["wt"].summary["polarity"]["time_h"]
    assert t_h is not None and 1.0 < t_h < 3.0


def test_apc_is_uniform_at_the_fixed_point(day: dict[str, ChemResult]) -> None:
    r = day["apc"]
    c = r.case.coefficients
    F = c.Pb / (c.Pb + c.Rb)                 # Pb W (1 - F) = Rb F W
    W = 1 - c.Ra * F / c.Sa                  # Sa (1 - W) = Ra F
    c4 = 1 - c.Rc * F / c.Pc
    alpha = c.Pd - c.Rd * W                  # c7' = c7 (alpha - Pd c7), c7(0) = 1
    t = r.case.run.duration
    c7 = alpha / (c.Pd + (alpha - c.Pd) * np.exp(-alpha * t))
    for name, expected in {"W": W, "F": F, "c4": c4, "c7": c7}.items():
        v = r.state[name]
        assert np.ptp(v) < 1e-3, name
        assert abs(v.mean() - expected) < 5e-3, (name, v.mean(), expected)
    assert r.summary["polarity"]["time_h"] is None


def test_su5402_wnt_everywhere_no_fgf(day: dict[str, ChemResult]) -> None:
    r = day["su5402"]
    t = r.case.run.duration
    assert r.state["W"].min() > 0.999 and r.state["F"].max() < 1e-6
    assert r.state["c4"].min() > 0.999
    assert np.abs(r.state["c7"] - 1 / (1 + r.case.coefficients.Pd * t)).max() < 1e-3
    assert r.summary["polarity"]["time_h"] is None


def test_dkk1_as_printed_reaches_no_polarity(day: dict[str, ChemResult]) -> None:
    """docs/interpretation.md C3: W dies wherever F > Sa/Ra, F freezes, c4/c7 end uniform."""
    r = day["dkk1"]
    assert r.state["W"].max() < 1e-6
    for name in ("F", "c4", "c7"):
        assert np.ptp(r.state[name]) < 2e-3, name
    assert all(t is None for t in r.summary["polarity_by_reading"].values())


def test_literal_readings_never_hold_and_the_table_is_complete(day: dict[str, ChemResult]) -> None:
    for r in day.values():
        by = r.summary["polarity_by_reading"]
        assert set(by) == set(READINGS)
        assert by["pointwise"] is None and by["mean"] is None
