"""Same case, same numbers, bit for bit."""

import numpy as np

from llpmodel.coupling.cases.case import load_case
from llpmodel.coupling.run.chemrun import run_chem

from .conftest import CASES


def test_same_case_twice_gives_identical_numbers() -> None:
    case = load_case(CASES / "wt.toml").with_overrides(mesh_size=4.0, hours=0.25)
    a = run_chem(case, None, progress=False)
    b = run_chem(case, None, progress=False)
    assert a.summary["region_means"] == b.summary["region_means"]
    for s in a.state:
        assert np.array_equal(a.state[s], b.state[s])
