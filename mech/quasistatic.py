"""One quasi-static step of the cell/ECM body with switching adhesion (Eqs 5-7).

Inertia is dropped (MODEL.md §6: inertial force density 5.5e-6 against
friction 5.2 and elastic 2e8 N/m³ at amplitude 0.1).  Friction is then 1e-8
of the elastic forces, which has two consequences this solver is built on:

1. the deformation is the free-body equilibrium f_int(u) = 0 (friction
   changes it by about 1e-8): it is solved by Newton with three DOFs pinned,
   which removes the three rigid modes the stiffness matrix cannot hold;
2. the rigid-body motion is what the friction alone selects: the total
   friction force and torque must vanish (internal forces have none).  With
   friction -mu h_grip (x - x_n)/dt on the gripping caps (Eq. 6) this is a
   3x3 problem with a closed-form answer about the friction-weighted centroid.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse.linalg as spla

from mech.fem import P1Body
from mech.material import Elastic, maxwell_update, neo_hookean, solid_stress


@dataclass(frozen=True)
class MechParams:
    """Table 1 in internal units (kPa, kPa·s, kPa·s/µm)."""

    solid: Elastic
    fluid: Elastic
    mu_fv: float
    ecm: Elastic
    mu_ecm: float
    mu_front: float
    mu_rear: float


@dataclass
class StepInfo:
    iterations: int
    residual: float
    translation: np.ndarray
    rotation: float


class QuasiStatic:
    """Cells (solid + Maxwell fluid in parallel) in a Kelvin-Voigt ECM.

    ``cell_id`` per triangle (-1 = ECM), ``cap`` per triangle (+1 frontal,
    -1 rear, 0).  :meth:`step` takes per-cell active strain and grip flags.
    """

    def __init__(self, points: np.ndarray, triangles: np.ndarray, cell_id: np.ndarray,
                 cap: np.ndarray, params: MechParams, newton_tol: float = 1e-10,
                 max_iterations: int = 8) -> None:
        self.body = P1Body(points, triangles)
        self.cell_id = np.asarray(cell_id)
        self.cap = np.asarray(cap)
        self.params = params
        self.is_cell = self.cell_id >= 0
        self.newton_tol = newton_tol
        self.max_iterations = max_iterations
        ne = self.body.triangles.shape[0]
        self.u = np.zeros(self.body.n_dofs)
        self.Cv_inv = np.broadcast_to(np.eye(3), (ne, 3, 3)).copy()
        self.E_prev = np.zeros((ne, 2, 2))
        # Pin the stern-most node (x, y) and the bow-most node (y): on the LLP mesh both
        # lie on the symmetry axis, so the pinned solve keeps the mirror symmetry.
        X = self.body.X
        stern = int(np.lexsort((np.abs(X[:, 1]), X[:, 0]))[0])
        bow = int(np.lexsort((np.abs(X[:, 1]), -X[:, 0]))[0])
        pinned = np.array([2 * stern, 2 * stern + 1, 2 * bow + 1])
        self.free = np.setdiff1d(np.arange(self.body.n_dofs), pinned)

    @property
    def x(self) -> np.ndarray:
        """Current node positions (n, 2)."""
        return self.body.X + self.u.reshape(-1, 2)

    def stresses(self, u: np.ndarray, ea_element: np.ndarray, dt: float
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """P, tangent, the fluid branch's new Cv^-1 and Green strain, per element."""
        p = self.params
        F = self.body.deformation_gradient(u)
        P = np.empty_like(F)
        A = np.empty(F.shape + (2, 2))
        c, e = self.is_cell, ~self.is_cell
        Ps, As, _ = solid_stress(F[c], ea_element[c], p.solid)
        Pf, Cv_new = maxwell_update(F[c], self.Cv_inv[c], dt, p.fluid, p.mu_fv)
        # the fluid branch is 1 % of the solid's stiffness: its elastic tangent suffices
        _, Af, _ = neo_hookean(F[c], p.fluid)
        P[c], A[c] = Ps + Pf, As + Af
        E = 0.5 * (np.swapaxes(F, -1, -2) @ F - np.eye(2))
        Pe, Ae, _ = neo_hookean(F[e], p.ecm)
        # Kelvin-Voigt ECM: S_visc = 2 mu_ecm dE/dt, objective (E ignores rigid motion)
        S = 2.0 * p.mu_ecm / dt * (E[e] - self.E_prev[e])
        P[e] = Pe + F[e] @ S
        eye = np.eye(2)
        Fe = F[e]
        visc = np.einsum("ik,eJL->eiJkL", eye, S) + (p.mu_ecm / dt) * (
            np.einsum("eiL,ekJ->eiJkL", Fe, Fe) + np.einsum("eiM,ekM,JL->eiJkL", Fe, Fe, eye))
        A[e] = Ae + visc
        Cv_all = self.Cv_inv.copy()
        Cv_all[c] = Cv_new
        return P, A, Cv_all, E

    def step(self, dt: float, ea_cell: np.ndarray, grip_front: np.ndarray,
             grip_rear: np.ndarray) -> StepInfo:
        """Advance by ``dt`` (s) with per-cell active strain and grip flags (Eqs 6-7, 31)."""
        ea_element = np.where(self.is_cell, np.asarray(ea_cell)[np.maximum(self.cell_id, 0)], 0.0)
        u = self.u.copy()
        scale = self.params.solid.E * np.sqrt(self.body.area.sum())
        for iteration in range(1, self.max_iterations + 1):
            P, A, Cv_new, E = self.stresses(u, ea_element, dt)
            r = self.body.internal_force(P)[self.free]
            residual = float(np.abs(r).max()) / scale
            if residual < self.newton_tol:
                break
            K = self.body.stiffness(A)[self.free][:, self.free]
            u[self.free] -= spla.spsolve(K.tocsc(), r)
        else:
            P, A, Cv_new, E = self.stresses(u, ea_element, dt)
            residual = float(np.abs(self.body.internal_force(P)[self.free]).max()) / scale
        translation, rotation, u = self._rigid_step(u, grip_front, grip_rear)
        self.u, self.Cv_inv, self.E_prev = u, Cv_new, E
        return StepInfo(iteration, residual, translation, rotation)

    def _rigid_step(self, u: np.ndarray, grip_front: np.ndarray, grip_rear: np.ndarray
                    ) -> tuple[np.ndarray, float, np.ndarray]:
        """Rigid motion making total friction force and torque vanish (Eq. 6)."""
        p = self.params
        cid = np.maximum(self.cell_id, 0)
        weight = np.where(self.is_cell & (self.cap == 1) & np.asarray(grip_front)[cid], p.mu_front, 0.0)
        weight += np.where(self.is_cell & (self.cap == -1) & np.asarray(grip_rear)[cid], p.mu_rear, 0.0)
        m = self.body.lumped_area(weight)[::2]
        if m.sum() <= 0.0:
            return np.zeros(2), 0.0, u
        x_new = self.body.X + u.reshape(-1, 2)
        start = x_new.copy()
        total_theta = 0.0
        # Newton on (c, theta): the torque balance is linear in theta only to first
        # order; three passes leave an error of O(theta^4).
        for _ in range(3):
            d = x_new - self.x                           # motion since the last step
            centre = (m[:, None] * x_new).sum(axis=0) / m.sum()
            r = x_new - centre
            c = -(m[:, None] * d).sum(axis=0) / m.sum()
            theta = -float((m * (r[:, 0] * d[:, 1] - r[:, 1] * d[:, 0])).sum()
                           / (m * (r * r).sum(axis=1)).sum())
            R = np.array([[np.cos(theta), -np.sin(theta)], [np.sin(theta), np.cos(theta)]])
            x_new = centre + r @ R.T + c
            total_theta += theta
        translation = (m[:, None] * (x_new - start)).sum(axis=0) / m.sum()
        return translation, total_theta, (x_new - self.body.X).ravel()
