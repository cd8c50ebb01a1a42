"""Fields between the chemistry's and the mechanics' triangulations of the LLP.

Both meshes are built by :func:`llpmodel.coupling.llp.mesh.llp_mesh` from one layout at
different sizes (chemistry h = 3 µm, mechanics h = 1 µm); both resolve every
cell arc, so each triangle lies wholly in one cell or in the ECM.

- :func:`cell_mean_matrix`: the per-cell area mean of a P0 field, the c4 that
  Eq. 31 scales each cell's active strain by.
- :class:`P0Transfer`: a conservative P0 -> P0 map from one triangulation to
  the other by exact polygon intersection (shapely/GEOS): target value =
  sum over source triangles of value x |T ∩ S| / |T ∩ (union of S)|.
  Constants are kept exactly; integrals are kept up to the part of the
  domain that only one of the two meshes covers (their polygonal ellipse
  boundaries differ by O(h²) in area).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import shapely


def triangle_areas(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    p = points[triangles]
    d1, d2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    return 0.5 * np.abs(d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0])


def cell_mean_matrix(cell_id: np.ndarray, areas: np.ndarray, n_cells: int) -> sp.csr_matrix:
    """(n_cells x n_triangles) matrix M with (M u)_k = area mean of u over the triangles of cell k.

    ECM triangles (cell_id -1) take no part.  A cell with no triangle is an error.
    """
    cell_id = np.asarray(cell_id)
    inside = np.flatnonzero(cell_id >= 0)
    M = sp.csr_matrix((areas[inside], (cell_id[inside], inside)), shape=(n_cells, cell_id.size))
    total = np.asarray(M.sum(axis=1)).ravel()
    if np.any(total <= 0):
        raise ValueError(f"cells without triangles: {np.flatnonzero(total <= 0).tolist()}")
    return sp.diags(1.0 / total) @ M


def _polygons(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    ring = points[np.column_stack([triangles, triangles[:, :1]])]
    return shapely.polygons(ring)


class P0Transfer:
    """Conservative transfer of cell-wise constant fields from ``source`` to ``target`` triangles.

    ``matrix`` is (n_target x n_source); :meth:`__call__` applies it.  Rows
    sum to one; a target triangle that the source mesh does not cover at all
    (none on the LLP meshes; possible where boundaries differ) takes its
    nearest source triangle's value.  ``covered`` is each target triangle's
    area fraction covered by the source.
    """

    def __init__(self, source_points: np.ndarray, source_triangles: np.ndarray,
                 target_points: np.ndarray, target_triangles: np.ndarray) -> None:
        src = _polygons(np.asarray(source_points, float), np.asarray(source_triangles))
        dst = _polygons(np.asarray(target_points, float), np.asarray(target_triangles))
        tree = shapely.STRtree(src)
        i_dst, i_src = tree.query(dst, predicate="intersects")
        overlap = shapely.area(shapely.intersection(dst[i_dst], src[i_src]))
        keep = overlap > 0.0
        i_dst, i_src, overlap = i_dst[keep], i_src[keep], overlap[keep]
        n_dst, n_src = len(dst), len(src)
        A = sp.csr_matrix((overlap, (i_dst, i_src)), shape=(n_dst, n_src))
        covered_area = np.asarray(A.sum(axis=1)).ravel()
        self.covered = covered_area / shapely.area(dst)
        bare = np.flatnonzero(covered_area == 0.0)
        if bare.size:       # a sliver outside the other mesh's boundary: its nearest source triangle
            A = A.tolil()
            A[bare, tree.nearest(dst[bare])] = 1.0
            A = A.tocsr()
            covered_area = np.asarray(A.sum(axis=1)).ravel()
        self.matrix: sp.csr_matrix = (sp.diags(1.0 / covered_area) @ A).tocsr()

    def __call__(self, values: np.ndarray) -> np.ndarray:
        return self.matrix @ np.asarray(values, dtype=float)
