"""Constitutive laws at quadrature points, plane strain (Eqs 27-29).

All functions take arrays of deformation gradients F with shape (..., 2, 2)
(in-plane; F33 = 1) and are vectorised over the leading axes.  Units: kPa.

Solid branch (Eq. 27): F = Fse Fsa with Fsa = diag(1 + ea, 1) (Eq. 7, the
active strain along ix) and a compressible neo-Hookean law of Fse,

    psi(Fe) = mu/2 (tr Ce - 3) - mu ln Je + lam/2 (ln Je)²,
    P_e = mu (Fe - Fe^-T) + lam ln Je Fe^-T,

per unit intermediate volume; per unit reference volume the first
Piola-Kirchhoff stress is P = Ja P_e Fsa^-T (Ja = det Fsa).  The paper asks
for "an isotropic hyperelastic model of the Euler-Almansi strain"; this is
the simplest such law that is objective and exact at large strain (ledger M1).

Fluid branch (Eqs 28-29): F = Ffe Ffv, a Maxwell element: Hencky elasticity
of Ffe (shear modulus G, bulk modulus K) and the flow rule
d(e_fv)/dt = sigma_fv^D / mu_fv on the deviator, integrated by the
exponential map (backward Euler in logarithmic strain):
eps_e^D(n+1) = eps_trial^D / (1 + 2 G dt / mu_fv).  Under a held stretch the
deviatoric stress relaxes as exp(-2 G t / mu_fv).  The viscous state is the
3x3 inverse viscous metric Cv^-1 = Ffv^-1 Ffv^-T (the out-of-plane viscous
stretch evolves too, even in plane strain).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Elastic:
    """Isotropic elastic constants from Young's modulus (kPa) and Poisson ratio."""

    E: float
    nu: float

    def __post_init__(self) -> None:
        if not (self.E > 0 and -1.0 < self.nu < 0.5):
            raise ValueError(f"need E > 0 and -1 < nu < 0.5, got E = {self.E}, nu = {self.nu}")

    @property
    def mu(self) -> float:
        return self.E / (2.0 * (1.0 + self.nu))

    @property
    def lam(self) -> float:
        return self.E * self.nu / ((1.0 + self.nu) * (1.0 - 2.0 * self.nu))

    @property
    def bulk(self) -> float:
        return self.E / (3.0 * (1.0 - 2.0 * self.nu))


def inv_t(F: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """F^-T and det F of 2x2 matrices."""
    J = F[..., 0, 0] * F[..., 1, 1] - F[..., 0, 1] * F[..., 1, 0]
    out = np.empty_like(F)
    out[..., 0, 0] = F[..., 1, 1]
    out[..., 0, 1] = -F[..., 1, 0]
    out[..., 1, 0] = -F[..., 0, 1]
    out[..., 1, 1] = F[..., 0, 0]
    return out / J[..., None, None], J


_IDENTITY4 = np.einsum("ik,JL->iJkL", np.eye(2), np.eye(2))


def neo_hookean(F: np.ndarray, m: Elastic, tangent: bool = True
                ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray]:
    """First Piola-Kirchhoff stress P, tangent A = dP/dF (..., 2, 2, 2, 2) and energy density.

    With ``tangent=False`` A is None (a Newton iteration that reuses an
    earlier factorisation needs only P).
    """
    Finv_t, J = inv_t(F)
    if np.any(J <= 0):
        raise FloatingPointError(f"det F = {J.min():.3g} <= 0: the element is inverted")
    lnJ = np.log(J)
    P = m.mu * (F - Finv_t) + (m.lam * lnJ)[..., None, None] * Finv_t
    I1 = np.einsum("...iJ,...iJ->...", F, F) + 1.0
    psi = 0.5 * m.mu * (I1 - 3.0) - m.mu * lnJ + 0.5 * m.lam * lnJ**2
    if not tangent:
        return P, None, psi
    Finv = np.swapaxes(Finv_t, -1, -2)
    # A_iJkL = mu d_ik d_JL + (mu - lam lnJ) Finv_Li Finv_Jk + lam Finv_Ji Finv_Lk
    A = ((m.mu - m.lam * lnJ)[..., None, None, None, None]
         * Finv_t[..., :, None, None, :] * Finv[..., None, :, :, None]
         + m.lam * Finv_t[..., :, :, None, None] * Finv_t[..., None, None, :, :])
    A += m.mu * _IDENTITY4
    return P, A, psi


def solid_stress(F: np.ndarray, ea: np.ndarray, m: Elastic, tangent: bool = True
                 ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray]:
    """P, dP/dF (None without ``tangent``) and energy per reference volume of the active solid (Eq. 27)."""
    ea = np.asarray(ea, dtype=float)
    Ja = 1.0 + ea                                # det Fsa, Fsa = diag(1 + ea, 1)
    if np.any(Ja <= 0):
        raise ValueError(f"active strain gives det Fsa = {Ja.min():.3g} <= 0 (ea <= -1)")
    # Fsa is diagonal: Fe = F Fsa^-1 scales column x by a_x = 1/(1 + ea);
    # P_iJ = Ja Pe_iJ a_J and A_iJkL = Ja Ae_iJkL a_J a_L
    a = np.stack([1.0 / Ja, np.ones_like(Ja)], axis=-1)
    Fe = F * a[..., None, :]
    Pe, Ae, psi = neo_hookean(Fe, m, tangent)
    P = (Ja[..., None] * a)[..., None, :] * Pe
    if Ae is None:
        return P, None, Ja * psi
    aa = Ja[..., None, None] * a[..., :, None] * a[..., None, :]
    A = Ae * aa[..., None, :, None, :]
    return P, A, Ja * psi


def cauchy(F: np.ndarray, P: np.ndarray) -> np.ndarray:
    """sigma = P F^T / J."""
    _, J = inv_t(F)
    return P @ np.swapaxes(F, -1, -2) / J[..., None, None]


def _sym_eig2(b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvalues (..., 2) and unit eigenvectors (columns, ..., 2, 2) of symmetric 2x2 matrices."""
    a, c, d = b[..., 0, 0], b[..., 0, 1], b[..., 1, 1]
    mean = 0.5 * (a + d)
    radius = np.hypot(0.5 * (a - d), c)
    angle = 0.5 * np.arctan2(2.0 * c, a - d)
    cos, sin = np.cos(angle), np.sin(angle)
    vectors = np.stack([np.stack([cos, -sin], -1), np.stack([sin, cos], -1)], -2)
    return np.stack([mean + radius, mean - radius], -1), vectors


def maxwell_update(F: np.ndarray, Cv_inv: np.ndarray, dt: float, m: Elastic, mu_v: float
                   ) -> tuple[np.ndarray, np.ndarray]:
    """One exponential-map step of the fluid branch (Eqs 28-29).

    Returns the first Piola-Kirchhoff stress P (..., 2, 2) at the end of the
    step and the updated Cv^-1 (..., 3, 3).  ``mu_v`` in kPa·s.  In plane
    strain every tensor is block-diagonal (in-plane 2x2, out-of-plane 33).
    """
    Finv_t, _ = inv_t(F)
    Finv = np.swapaxes(Finv_t, -1, -2)
    be_trial = F @ Cv_inv[..., :2, :2] @ np.swapaxes(F, -1, -2)
    lam2, n = _sym_eig2(be_trial)
    eps = np.concatenate([0.5 * np.log(lam2), 0.5 * np.log(Cv_inv[..., 2:, 2])], axis=-1)
    vol = eps.sum(axis=-1, keepdims=True) / 3.0
    dev = (eps - vol) / (1.0 + 2.0 * m.mu * dt / mu_v)
    eps = dev + vol
    tau_principal = 2.0 * m.mu * dev + 3.0 * m.bulk * vol
    tau = (n * tau_principal[..., None, :2]) @ np.swapaxes(n, -1, -2)
    be = (n * np.exp(2.0 * eps[..., None, :2])) @ np.swapaxes(n, -1, -2)
    Cv_inv_new = np.zeros_like(Cv_inv)
    Cv_inv_new[..., :2, :2] = Finv @ be @ Finv_t
    Cv_inv_new[..., 2, 2] = np.exp(2.0 * eps[..., 2])
    return tau @ Finv_t, Cv_inv_new
