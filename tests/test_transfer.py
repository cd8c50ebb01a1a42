"""Fields between the chemistry and mechanics meshes (coupling/llp/transfer.py).

Expectations are geometric: a linear field's exact cell average is its value
at the triangle's centroid, integrals are areas times means, the cell means
of x are the polygonal cells' centroids.
"""

from __future__ import annotations

import numpy as np
import pytest

from llpmodel.coupling.llp.geometry import LLPLayout
from llpmodel.coupling.llp.mesh import llp_mesh
from llpmodel.coupling.llp.transfer import P0Transfer, cell_mean_matrix, triangle_areas


@pytest.fixture(scope="module")
def meshes(layout: LLPLayout):
    return {h: llp_mesh(layout, h) for h in (6.0, 4.0, 3.0, 2.0)}


def linear(p: np.ndarray) -> np.ndarray:
    return 0.3 + 0.01 * p[:, 0] - 0.02 * p[:, 1]


def test_two_unit_squares_by_hand() -> None:
    """Source: the unit square split along one diagonal; target: along the other. Each target
    triangle overlaps each source triangle over a quarter of the square."""
    pts = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    source = np.array([[0, 1, 2], [0, 2, 3]])
    target = np.array([[0, 1, 3], [1, 2, 3]])
    T = P0Transfer(pts, source, pts, target)
    assert np.allclose(T.matrix.toarray(), [[0.5, 0.5], [0.5, 0.5]])
    assert np.allclose(T([1.0, 3.0]), [2.0, 2.0])
    assert np.allclose(T.covered, 1.0)


def test_constants_are_kept_and_integrals_up_to_the_boundary_mismatch(meshes) -> None:
    src, dst = meshes[3.0], meshes[2.0]
    T = P0Transfer(src.points, src.triangles, dst.points, dst.triangles)
    assert np.allclose(T(np.full(src.n_triangles, 0.7)), 0.7, rtol=0, atol=1e-13)
    f = linear(src.centroids)
    moved = T(f)
    # both meshes approximate the ellipse by polygons: the areas differ by (measured) 1.4 µm² of 8480
    mismatch = abs(dst.areas.sum() - src.areas.sum()) / src.areas.sum()
    assert mismatch < 5e-4
    assert (moved @ dst.areas) == pytest.approx(f @ src.areas, rel=2 * mismatch + 1e-12)
    assert moved.min() >= f.min() - 1e-12 and moved.max() <= f.max() + 1e-12     # a convex average


def test_transfer_error_falls_at_first_order_in_the_source_size(meshes) -> None:
    """A P0 field carries an O(h) error per triangle; moved onto a fixed fine target, the mean
    error against the exact cell averages falls with the source size at about order 1."""
    target = meshes[2.0]
    exact = linear(target.centroids)
    hs, errors = [], []
    for h in (6.0, 4.0, 3.0):
        src = meshes[h]
        T = P0Transfer(src.points, src.triangles, target.points, target.triangles)
        err = np.abs(T(linear(src.centroids)) - exact) @ target.areas / target.areas.sum()
        hs.append(h)
        errors.append(err)
    order = np.polyfit(np.log(hs), np.log(errors), 1)[0]
    assert 0.7 < order < 1.5, (hs, errors, order)


def test_cell_means_are_area_means_and_agree_across_meshes(layout: LLPLayout, meshes) -> None:
    """The mean of x over a cell is its centroid: for a wholly inside cell its centre, up to the
    polygonal arcs; two meshes agree to that arc-resolution error."""
    means = {}
    for h in (3.0, 2.0):
        m = meshes[h]
        M = cell_mean_matrix(m.cell_id, m.areas, layout.n_cells)
        means[h] = M @ m.centroids[:, 0]
        assert np.allclose(M @ np.ones(m.n_triangles), 1.0)
    inside = layout.wholly_inside
    assert np.abs(means[2.0][inside] - layout.centres[inside, 0]).max() < 1e-6     # measured 1e-10
    assert np.abs(means[3.0] - means[2.0]).max() < 0.1                           # measured 0.055
    # the clipped cells' centroids move inward (toward x = 0) by up to 1.6 µm: the means see the clipping
    assert np.abs(means[2.0] - layout.centres[:, 0]).max() > 1.0


def test_cell_mean_matrix_by_hand_and_missing_cells() -> None:
    cell_id = np.array([0, 0, 1, -1])
    areas = np.array([1.0, 3.0, 2.0, 5.0])
    M = cell_mean_matrix(cell_id, areas, 2)
    assert np.allclose(M @ np.array([4.0, 8.0, 1.0, 100.0]), [7.0, 1.0])     # (4 + 24)/4; ECM ignored
    with pytest.raises(ValueError, match=r"cells without triangles: \[2\]"):
        cell_mean_matrix(cell_id, areas, 3)


def test_triangle_areas() -> None:
    pts = np.array([[0.0, 0.0], [2.0, 0.0], [0.0, 3.0]])
    assert triangle_areas(pts, np.array([[0, 1, 2], [0, 2, 1]])).tolist() == [3.0, 3.0]


def test_triangle_areas_away_from_the_origin() -> None:
    """Half the cross product of two edges from one vertex: (3, 1) x (1, 4) = 11 for the triangle
    (1, 2), (4, 3), (2, 6), whichever vertex comes first; its mirror image has the same area."""
    pts = np.array([[1.0, 2.0], [4.0, 3.0], [2.0, 6.0], [-1.0, 2.0], [-4.0, 3.0], [-2.0, 6.0]])
    tris = np.array([[0, 1, 2], [1, 2, 0], [2, 0, 1], [3, 4, 5]])
    assert triangle_areas(pts, tris).tolist() == [5.5, 5.5, 5.5, 5.5]


def test_cell_means_of_cells_smaller_than_a_unit_area() -> None:
    """A cell of 0.5 µm² is a cell: its mean is (0.2 x 2 + 0.3 x 4) / 0.5 = 3.2; only a cell
    with no triangle at all is refused, and named alone."""
    cell_id = np.array([0, 0, 1])
    areas = np.array([0.2, 0.3, 2.0])
    M = cell_mean_matrix(cell_id, areas, 2)
    assert np.allclose(M @ np.array([2.0, 4.0, 5.0]), [3.2, 5.0])
    with pytest.raises(ValueError, match=r"cells without triangles: \[2\]$"):
        cell_mean_matrix(cell_id, areas, 3)


def test_triangles_that_only_touch_take_no_entry() -> None:
    """The target is source triangle 0 itself: it touches triangle 1 along the diagonal (zero
    area), which gives no entry (on a mesh every triangle touches a dozen neighbours so)."""
    pts = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    T = P0Transfer(pts, np.array([[0, 1, 2], [0, 2, 3]]), pts, np.array([[0, 1, 2]]))
    assert T.matrix.nnz == 1 and T.matrix.toarray().tolist() == [[1.0, 0.0]]


def test_a_target_triangle_outside_the_source_takes_its_nearest_source_triangle() -> None:
    """Target 0 lies 2 units right of source triangle 0 (the nearest point of triangle 1 is
    sqrt(5) away): it takes triangle 0's value and is uncovered; target 1 is source triangle 1."""
    pts = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    far = np.array([[3.0, -1.0], [4.0, -1.0], [3.0, 0.0], [0.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    T = P0Transfer(pts, np.array([[0, 1, 2], [0, 2, 3]]), far, np.array([[0, 1, 2], [3, 4, 5]]))
    assert T.matrix.toarray().tolist() == [[1.0, 0.0], [0.0, 1.0]]
    assert T.covered.tolist() == [0.0, 1.0]
    assert T([5.0, 7.0]).tolist() == [5.0, 7.0]
