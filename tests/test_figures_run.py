"""The movie's outlines (coupling/figures/run.py): each cell and the whole LLP drawn as one polygon."""

import numpy as np
import pytest

from llpmodel.coupling.figures.run import outline
from llpmodel.coupling.llp.mesh import LLPMesh


def _shoelace(points: np.ndarray) -> float:
    x, y = points[:, 0], points[:, 1]
    return 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


def test_each_outline_encloses_exactly_its_triangles(coarse_mesh: LLPMesh) -> None:
    m = coarse_mesh
    for region in [np.ones(len(m.triangles), bool)] + [m.cell_id == k for k in range(m.cell_id.max() + 1)]:
        loop = outline(m.triangles[region])
        assert len(set(loop.tolist())) == len(loop)
        assert _shoelace(m.points[loop]) == pytest.approx(m.areas[region].sum(), rel=1e-12)


def test_a_region_with_holes_is_refused(coarse_mesh: LLPMesh) -> None:
    with pytest.raises(ValueError, match="one simple loop"):
        outline(coarse_mesh.triangles[coarse_mesh.cell_id < 0])      # the ECM: the cells are its holes
