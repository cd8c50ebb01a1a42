"""FiPy finite-volume mesh from a triangle list, keeping the triangle order.

FiPy cell k is triangle k, so per-triangle labels made elsewhere (cell id,
front/rear) index FiPy cell variables directly.
"""

from __future__ import annotations

import numpy as np
from fipy.meshes.mesh2D import Mesh2D


def fipy_mesh(points: np.ndarray, triangles: np.ndarray) -> Mesh2D:
    """A FiPy ``Mesh2D`` of the triangles (n, 3) over ``points`` (m, 2), in µm."""
    points = np.asarray(points, dtype=float)
    triangles = np.asarray(triangles, dtype=np.int64)
    edges = np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]])
    faces, inverse = np.unique(np.sort(edges, axis=1), axis=0, return_inverse=True)
    cell_faces = inverse.reshape(3, -1)
    return Mesh2D(vertexCoords=points.T.copy(), faceVertexIDs=faces.T.copy(), cellFaceIDs=cell_faces)
