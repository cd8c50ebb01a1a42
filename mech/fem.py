"""P1 total-Lagrangian kinematics and assembly on a fixed sparsity pattern.

Linear triangles have one constant deformation gradient per element, so the
constitutive law is evaluated once per triangle (mech/body.py), the element
loops are compiled (numba), and matrices are assembled into a CSR pattern built
once by a gather: each entry sums its element contributions in element order, as
``np.bincount`` did (the same bits on any thread count), the entries in parallel
(1.4 against 2.5 ms at h = 1 µm).  The internal force stays a sequential scatter:
its gather, with scattered reads, was slower (0.31 against 0.23 ms).
DOF numbering: 2 * node + component.  Lengths in µm, stresses in kPa.
Imported as ``llpmodel.mech.fem``; numba caches the compiled loops in ``__pycache__``, keyed by
this file's stamp, and a cache made under another module name cannot be loaded.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from numba import njit, prange


@njit(cache=True, parallel=True)
def _gradient(u, triangles, dN, F):
    for e in prange(triangles.shape[0]):
        for i in range(2):
            for J in range(2):
                v = 1.0 if i == J else 0.0
                for a in range(3):
                    v += u[2 * triangles[e, a] + i] * dN[e, a, J]
                F[e, i, J] = v


@njit(cache=True)
def _scatter(P, triangles, dN, area, f):
    for e in range(triangles.shape[0]):
        for a in range(3):
            for i in range(2):
                f[2 * triangles[e, a] + i] += area[e] * (P[e, i, 0] * dN[e, a, 0] + P[e, i, 1] * dN[e, a, 1])


@njit(cache=True, parallel=True)
def _entry_gather(values, order, start, out):
    for k in prange(out.size):
        v = 0.0
        for j in range(start[k], start[k + 1]):
            v += values[order[j]]
        out[k] = v


def _grouped(keys: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Positions of ``keys`` grouped by key (stable: each group in increasing position) and the group starts."""
    return np.argsort(keys, kind="stable"), np.concatenate([[0], np.cumsum(np.bincount(keys, minlength=n))])


@njit(cache=True, parallel=True)
def _element_blocks(A, dN, area, ke):
    for e in prange(dN.shape[0]):
        for a in range(3):
            for i in range(2):
                for b in range(3):
                    for k in range(2):
                        v = 0.0
                        for J in range(2):
                            for L in range(2):
                                v += dN[e, a, J] * A[e, i, J, k, L] * dN[e, b, L]
                        ke[e, 6 * (2 * a + i) + 2 * b + k] = area[e] * v


class P1Body:
    """Reference geometry of a triangle mesh and its assembly maps."""

    def __init__(self, points: np.ndarray, triangles: np.ndarray) -> None:
        self.X = np.asarray(points, dtype=float)
        self.triangles = np.asarray(triangles, dtype=np.int64)
        p = self.X[self.triangles]                       # (ne, 3, 2)
        D = np.stack([p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]], axis=2)   # columns: edges
        det = D[:, 0, 0] * D[:, 1, 1] - D[:, 0, 1] * D[:, 1, 0]
        if np.any(det <= 0):
            raise ValueError("triangles must be counter-clockwise and non-degenerate")
        self.area = 0.5 * det
        Dinv = np.linalg.inv(D)                          # rows: d(xi_k)/dX
        ref = np.array([[-1.0, -1.0], [1.0, 0.0], [0.0, 1.0]])
        #: shape-function gradients dN_a/dX_J, (ne, 3, 2)
        self.dN = np.ascontiguousarray(np.einsum("ak,ekJ->eaJ", ref, Dinv))
        self.n_dofs = 2 * self.X.shape[0]
        self.element_dofs = (2 * self.triangles[:, :, None] + np.arange(2)).reshape(-1, 6)
        rows = np.repeat(self.element_dofs, 6, axis=1).ravel()
        cols = np.tile(self.element_dofs, (1, 6)).ravel()
        keys = rows * self.n_dofs + cols
        unique, self._slot = np.unique(keys, return_inverse=True)
        self._indices = (unique % self.n_dofs).astype(np.int32)
        indptr = np.searchsorted(unique // self.n_dofs, np.arange(self.n_dofs + 1))
        self._indptr = indptr.astype(np.int32)
        self._entry_order, self._entry_start = _grouped(self._slot, self._indices.size)

    def axis_tips(self) -> tuple[int, int]:
        """Nodes at the smallest and largest x, nearest y = 0 among ties (stern and bow tips)."""
        X = self.X
        return (int(np.lexsort((np.abs(X[:, 1]), X[:, 0]))[0]),
                int(np.lexsort((np.abs(X[:, 1]), -X[:, 0]))[0]))

    def deformation_gradient(self, u: np.ndarray) -> np.ndarray:
        """F = I + Grad u per element, (ne, 2, 2), for nodal displacements u (n_dofs,)."""
        F = np.empty((self.triangles.shape[0], 2, 2))
        _gradient(np.ascontiguousarray(u, dtype=float), self.triangles, self.dN, F)
        return F

    def internal_force(self, P: np.ndarray) -> np.ndarray:
        """f_(a i) = sum_e area P_iJ dN_aJ."""
        f = np.zeros(self.n_dofs)
        _scatter(np.ascontiguousarray(P, dtype=float), self.triangles, self.dN, self.area, f)
        return f

    def stiffness(self, A: np.ndarray) -> sp.csr_matrix:
        """K_(a i)(b k) = sum_e area A_iJkL dN_aJ dN_bL, on the fixed pattern."""
        ke = np.empty((self.triangles.shape[0], 36))
        _element_blocks(np.ascontiguousarray(A, dtype=float).reshape(-1, 2, 2, 2, 2), self.dN, self.area, ke)
        return self.matrix(ke)

    def matrix(self, element_blocks: np.ndarray) -> sp.csr_matrix:
        """Assemble (ne, 36) element blocks (row-major 6x6) into the CSR pattern."""
        data = np.empty(self._indices.size)
        _entry_gather(np.ascontiguousarray(element_blocks, dtype=float).ravel(), self._entry_order,
                      self._entry_start, data)
        return sp.csr_matrix((data, self._indices, self._indptr), shape=(self.n_dofs, self.n_dofs))

    def lumped_area(self, weight: np.ndarray) -> np.ndarray:
        """Nodal share (area / 3 per vertex) of ``weight`` per element, per DOF."""
        node = np.bincount(self.triangles.ravel(), weights=np.repeat(weight * self.area / 3.0, 3),
                           minlength=self.X.shape[0])
        return np.repeat(node, 2)
