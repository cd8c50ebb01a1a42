"""Shared fixtures: the paper's layout, cached meshes in a per-session folder."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from hypothesis import settings

from llpmodel.coupling.llp.geometry import LLPLayout
from llpmodel.coupling.llp.mesh import LLPMesh, llp_mesh

CASES = Path(__file__).resolve().parent.parent / "cases"

# Property tests draw the same examples on every run (reproducible CI); HYPOTHESIS_PROFILE=explore
# draws new ones each time.
settings.register_profile("default", derandomize=True, database=None)
settings.register_profile("explore", derandomize=False)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "default"))


@pytest.fixture(scope="session", autouse=True)
def _mesh_cache(tmp_path_factory: pytest.TempPathFactory) -> None:
    mp = pytest.MonkeyPatch()
    mp.setenv("LLP_CACHE_DIR", str(tmp_path_factory.mktemp("mesh-cache")))
    yield
    mp.undo()


@pytest.fixture(scope="session")
def layout() -> LLPLayout:
    return LLPLayout(L=90.0, l=30.0, rc=5.0, lf=2.0, lr=2.0, n_front_rows=5)


@pytest.fixture(scope="session")
def coarse_mesh(layout: LLPLayout) -> LLPMesh:
    return llp_mesh(layout, 4.0)


@pytest.fixture(autouse=True)
def _numpy_errors() -> None:
    with np.errstate(all="raise", under="ignore"):
        yield
