"""A straightforward reference for the benchmark: scikit-fem forms holding the
constitutive law, friction in the global system, scipy's sparse direct solve,
full Newton (new tangent every iteration).

It solves the monolithic step  f_int(u) + (mu/dt) M_grip (u - u_n) = 0  for the
active neo-Hookean cells and a neo-Hookean ECM (the fluid branch and the ECM
viscosity, 1 % of the cost here, are left out, so the measured speed ratio
against :class:`llpmodel.mech.quasistatic.QuasiStatic` is a lower bound).  Not used by
any run: it exists to be timed (benchmarks/mech_llp.py).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse.linalg as spla
from skfem import Basis, BilinearForm, ElementTriP1, ElementVector, LinearForm, MeshTri
from skfem.helpers import ddot, grad

from llpmodel.mech.material import Elastic


def _kinematics(w):
    G = grad(w["u_k"])                                 # (2, 2, ne, nq)
    F = G + np.eye(2)[:, :, None, None]
    scale = np.stack([1.0 / (1.0 + w["ea"]), np.ones_like(w["ea"])])   # Fsa^-1 diagonal
    Fe = F * scale[None, :]
    Je = Fe[0, 0] * Fe[1, 1] - Fe[0, 1] * Fe[1, 0]
    Finv_t = np.array([[Fe[1, 1], -Fe[1, 0]], [-Fe[0, 1], Fe[0, 0]]]) / Je
    return Fe, Je, Finv_t, scale


@LinearForm
def residual(v, w):
    Fe, Je, Finv_t, scale = _kinematics(w)
    Pe = w["mu"] * (Fe - Finv_t) + w["lam"] * np.log(Je) * Finv_t
    P = (1.0 + w["ea"]) * Pe * scale[None, :]
    return ddot(P, grad(v))


@BilinearForm
def tangent(du, v, w):
    Fe, Je, Finv_t, scale = _kinematics(w)
    dFe = grad(du) * scale[None, :]
    # dPe = mu dFe + (mu - lam ln Je) Fe^-T dFe^T Fe^-T + lam (Fe^-T : dFe) Fe^-T
    turned = np.einsum("ij...,kj...,kl...->il...", Finv_t, dFe, Finv_t)
    dPe = (w["mu"] * dFe + (w["mu"] - w["lam"] * np.log(Je)) * turned
           + w["lam"] * np.einsum("ij...,ij...->...", Finv_t, dFe) * Finv_t)
    return (1.0 + w["ea"]) * ddot(dPe, grad(v) * scale[None, :])


@BilinearForm
def friction(du, v, w):
    return w["weight"] * (du[0] * v[0] + du[1] * v[1])


class Reference:
    def __init__(self, points: np.ndarray, triangles: np.ndarray, cell_id: np.ndarray,
                 cap: np.ndarray, solid: Elastic, ecm: Elastic, mu_front: float, mu_rear: float) -> None:
        self.mesh = MeshTri(points.T.copy(), triangles.T.copy())
        self.basis = Basis(self.mesh, ElementVector(ElementTriP1()), intorder=1)
        self.cell_id, self.cap = np.asarray(cell_id), np.asarray(cap)
        cells = self.cell_id >= 0
        nq = self.basis.X.shape[1]
        self.mu = np.repeat(np.where(cells, solid.mu, ecm.mu)[:, None], nq, axis=1)
        self.lam = np.repeat(np.where(cells, solid.lam, ecm.lam)[:, None], nq, axis=1)
        self.mu_front, self.mu_rear = mu_front, mu_rear
        self.u = np.zeros(self.basis.N)
        self.iterations = 0

    def step(self, dt: float, ea_cell: np.ndarray, ea_rate: np.ndarray, tol: float = 1e-8,
             max_iterations: int = 10) -> int:
        nq = self.basis.X.shape[1]
        cid = np.maximum(self.cell_id, 0)
        cells = self.cell_id >= 0
        ea = np.repeat(np.where(cells, np.asarray(ea_cell)[cid], 0.0)[:, None], nq, axis=1)
        rate = np.asarray(ea_rate)[cid]
        weight = (np.where(cells & (self.cap == 1) & (rate < 0), self.mu_front, 0.0)
                  + np.where(cells & (self.cap == -1) & (rate > 0), self.mu_rear, 0.0)) / dt
        weight = np.repeat(weight[:, None], nq, axis=1)
        M = friction.assemble(self.basis, weight=weight)
        u_n = self.u.copy()
        u = u_n.copy()
        for k in range(1, max_iterations + 1):
            u_k = self.basis.interpolate(u)
            r = residual.assemble(self.basis, u_k=u_k, ea=ea, mu=self.mu, lam=self.lam) + M @ (u - u_n)
            K = tangent.assemble(self.basis, u_k=u_k, ea=ea, mu=self.mu, lam=self.lam) + M
            du = spla.spsolve(K.tocsc(), r)
            u -= du
            self.iterations += 1
            if np.abs(du).max() < tol:
                break
        self.u = u
        return k
