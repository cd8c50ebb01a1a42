"""Runs that left equilibrium complete (issue 37), ``slow``: ``python -m pytest -m slow tests/test_hard_runs.py``.

Three of the calibration's runs (docs/calibration.md) that ended "the accepted state is far from
equilibrium", rebuilt with their exact inputs by benchmarks/failed_runs.py (tests/data/hard/): a
very soft ECM (116 Pa) with a weak contraction, a stiff one (8.76 kPa) with the strongest (4.96 µm),
a soft one (569 Pa) with a strong one (4.51 µm).  Each ran its 5 h at the calibration's screening
fidelity to a state Newton accepted on a correction below du_tol made with a reused tangent, of a
residual still 0.1-2.7 (docs/mechanics.md, "Accepted states").  With the residual checked they
complete, every audited state healthy.  30 s to 2 min each on one core.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from llpmodel.coupling import api as llp
from llpmodel.coupling.run.coupled import HEALTHY_RESIDUAL

HARD = Path(__file__).parent / "data" / "hard"


@pytest.mark.slow
@pytest.mark.parametrize("name", ["wave1-wt-00", "wave1-dkk1-12", "wave1-wt-11"])
def test_a_run_that_left_equilibrium_completes_healthy(name: str, tmp_path: Path) -> None:
    result = llp.run(llp.load(HARD / f"{name}.toml", kind="run"), out=tmp_path)
    summary = result.summary
    assert summary["status"] == "complete" and summary["t_s"][-1] == pytest.approx(5 * 3600)
    assert summary["newton"]["residual_max"] < HEALTHY_RESIDUAL
