"""The gmsh mesh: resolves cells and front line, mirror-symmetric, cached."""

import numpy as np
import pytest

from llpmodel.coupling.llp.geometry import LLPLayout
from llpmodel.coupling.llp.mesh import LLPMesh, build_mesh, llp_mesh


def test_area_and_labels(layout: LLPLayout, coarse_mesh: LLPMesh) -> None:
    m = coarse_mesh
    assert np.all(m.areas > 0), "all triangles counter-clockwise"
    # polygonal boundary: the inscribed polygon loses O(h²) of the ellipse area
    assert abs(m.areas.sum() - layout.area) / layout.area < 1e-3
    assert set(np.unique(m.cell_id)) == set(range(-1, 106))
    # each triangle lies wholly on one side of px0: the front line is resolved
    x = m.points[m.triangles][:, :, 0]
    assert np.all(x[m.front].min(axis=1) >= layout.px0 - 1e-9)
    assert np.all(x[~m.front].max(axis=1) <= layout.px0 + 1e-9)
    # cell arcs resolved: every vertex of a cell's triangle lies in that (closed) disc
    cells = m.cell_id >= 0
    d = np.linalg.norm(m.points[m.triangles[cells]] - layout.centres[m.cell_id[cells]][:, None, :], axis=2)
    assert d.max() <= layout.rc + 1e-6
    # ECM triangles have no vertex strictly inside a disc
    ecm = m.points[np.unique(m.triangles[~cells])]
    dmin = np.min(np.linalg.norm(ecm[:, None, :] - layout.centres[None], axis=2), axis=1)
    assert dmin.min() >= layout.rc - 1e-6


def test_cell_areas_and_caps(layout: LLPLayout, coarse_mesh: LLPMesh) -> None:
    m = coarse_mesh
    a = m.areas
    inside = np.flatnonzero(layout.wholly_inside)
    cell_area = np.bincount(m.cell_id[m.cell_id >= 0], weights=a[m.cell_id >= 0], minlength=106)
    disc = np.pi * layout.rc**2
    assert np.all(np.abs(cell_area[inside] - disc) / disc < 0.06)   # inscribed polygon
    # a full cap beyond lf = 2 µm has area rc² acos(lf/rc) - lf sqrt(rc² - lf²) = 19.8 µm²
    cap = layout.rc**2 * np.arccos(0.4) - 2.0 * np.sqrt(21.0)
    for k in inside:
        front = a[(m.cell_id == k) & (m.cap == 1)].sum()
        rear = a[(m.cell_id == k) & (m.cap == -1)].sum()
        assert abs(front - cap) / cap < 0.12 and abs(rear - cap) / cap < 0.12
    assert abs(cap - 19.8) < 0.05


def test_mesh_is_mirror_symmetric(coarse_mesh: LLPMesh, layout: LLPLayout) -> None:
    m = coarse_mesh
    key = lambda p: {tuple(np.round(q, 9)) for q in p}  # noqa: E731
    assert key(m.points) == key(m.points * [1.0, -1.0])
    c = m.centroids
    lower = c[:, 1] < 0
    mirror_of = {tuple(np.round(q, 9)): k for k, q in enumerate(c)}
    partner = np.array([mirror_of[tuple(np.round(q * [1, -1], 9))] for q in c[lower]])
    cell = m.cell_id[lower]
    img = m.cell_id[partner]
    assert np.array_equal(cell >= 0, img >= 0)
    cy = layout.centres[:, 1]
    assert np.allclose(cy[cell[cell >= 0]], -cy[img[img >= 0]])
    assert np.array_equal(m.cap[lower], m.cap[partner])
    assert np.array_equal(m.front[lower], m.front[partner])


def test_mesh_size_controls_resolution_and_cache(layout: LLPLayout, tmp_path) -> None:
    coarse = llp_mesh(layout, 4.0, cache=tmp_path)
    fine = llp_mesh(layout, 2.0, cache=tmp_path)
    assert fine.n_triangles > 1.8 * coarse.n_triangles
    assert len(list(tmp_path.glob("*.npz"))) == 2
    again = llp_mesh(layout, 4.0, cache=tmp_path)
    assert np.array_equal(again.points, coarse.points)
    assert np.array_equal(again.triangles, coarse.triangles)
    assert np.array_equal(again.cell_id, coarse.cell_id)


def test_meshing_is_deterministic(layout: LLPLayout) -> None:
    a, b = build_mesh(layout, 5.0), build_mesh(layout, 5.0)
    assert np.array_equal(a.points, b.points) and np.array_equal(a.triangles, b.triangles)


def test_slivers_are_few_and_not_degenerate(coarse_mesh: LLPMesh) -> None:
    """Cell arcs and cap chords meeting the ellipse at shallow angles make slivers (ledger G2)."""
    assert coarse_mesh.min_angle_deg() > 0.05
    assert coarse_mesh.areas.min() > 1e-3


def test_bad_mesh_size(layout: LLPLayout) -> None:
    with pytest.raises(ValueError, match="mesh size"):
        llp_mesh(layout, -1.0)
