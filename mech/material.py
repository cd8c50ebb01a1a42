"""Constitutive laws at quadrature points, plane strain (Eqs 27-29).

Each law is written once, as a compiled point function (numba) that adds its
stress (and tangent) at element ``e`` into output arrays; the fused body
loop of :mod:`llpmodel.mech.body` calls these, and the array functions here
(``neo_hookean``, ``solid_stress``, ``maxwell_update``) wrap them for the
tests and for single-law use.  Deformation gradients F have shape
(..., 2, 2) (in-plane; F33 = 1).  Units: kPa.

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

ECM (ledger M3): Kelvin-Voigt, a neo-Hookean spring in parallel with the
viscous second Piola-Kirchhoff stress S = 2 mu_ecm dE/dt (a backward
difference), objective because the Green strain E ignores rigid motion.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit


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


@njit(cache=True, inline="always")
def add_neo_hookean(F, e, mu, lam, ax, weight, P, A, tangent):
    """Add weight * (neo-Hookean P of Fe = F diag(ax, 1)) diag(ax, 1) at element e; return (Je, weight psi).

    With ax = 1 / (1 + ea) and weight = 1 + ea this is the active solid
    (P = Ja Pe Fsa^-T, A_iJkL = Ja Ae_iJkL a_J a_L); with ax = weight = 1 the
    passive law.  Nothing is added when Je <= 0 (the caller refuses the state).
    """
    a0, a1 = ax, 1.0
    f00, f01, f10, f11 = F[e, 0, 0] * a0, F[e, 0, 1] * a1, F[e, 1, 0] * a0, F[e, 1, 1] * a1
    J = f00 * f11 - f01 * f10
    if J <= 0.0:
        return J, 0.0
    lnJ = np.log(J)
    # Fe^-T
    t00, t01, t10, t11 = f11 / J, -f10 / J, -f01 / J, f00 / J
    c = lam * lnJ
    P[e, 0, 0] += weight * a0 * (mu * (f00 - t00) + c * t00)
    P[e, 0, 1] += weight * a1 * (mu * (f01 - t01) + c * t01)
    P[e, 1, 0] += weight * a0 * (mu * (f10 - t10) + c * t10)
    P[e, 1, 1] += weight * a1 * (mu * (f11 - t11) + c * t11)
    psi = 0.5 * mu * (f00 * f00 + f01 * f01 + f10 * f10 + f11 * f11 - 2.0) - mu * lnJ + 0.5 * lam * lnJ * lnJ
    if tangent:
        T = ((t00, t01), (t10, t11))
        a = (a0, a1)
        m2 = mu - c
        # A_iJkL = mu d_ik d_JL + (mu - lam lnJ) Fe^-T_iL Fe^-T_kJ + lam Fe^-T_iJ Fe^-T_kL
        for i in range(2):
            for J_ in range(2):
                for k in range(2):
                    for L in range(2):
                        v = m2 * T[i][L] * T[k][J_] + lam * T[i][J_] * T[k][L]
                        if i == k and J_ == L:
                            v += mu
                        A[e, i, J_, k, L] += weight * a[J_] * a[L] * v
    return J, weight * psi


@njit(cache=True, inline="always")
def add_maxwell(F, e, Cv, s, G, K, relax, P, Cv_new):
    """Add the fluid branch's P at element e (state row s of Cv^-1) and write its new Cv^-1.

    ``relax`` = 1 / (1 + 2 G dt / mu_fv), the backward-Euler factor of the
    deviatoric logarithmic strain.  Returns det F (<= 0: nothing done).
    """
    f00, f01, f10, f11 = F[e, 0, 0], F[e, 0, 1], F[e, 1, 0], F[e, 1, 1]
    J = f00 * f11 - f01 * f10
    if J <= 0.0:
        return J
    c00, c01, c11 = Cv[s, 0, 0], Cv[s, 0, 1], Cv[s, 1, 1]
    # trial left metric be = F Cv^-1 F^T (in-plane block)
    g00, g01 = f00 * c00 + f01 * c01, f00 * c01 + f01 * c11
    g10, g11 = f10 * c00 + f11 * c01, f10 * c01 + f11 * c11
    b00 = g00 * f00 + g01 * f01
    b01 = g00 * f10 + g01 * f11
    b11 = g10 * f10 + g11 * f11
    mean = 0.5 * (b00 + b11)
    radius = np.hypot(0.5 * (b00 - b11), b01)
    # principal direction n at angle a: cos 2a and sin 2a straight from be (no trigonometry)
    c2, s2 = (0.5 * (b00 - b11) / radius, b01 / radius) if radius > 0.0 else (1.0, 0.0)
    e1 = 0.5 * np.log(mean + radius)        # principal log strains, along n and perpendicular to it
    e2 = 0.5 * np.log(mean - radius)
    e3 = 0.5 * np.log(Cv[s, 2, 2])
    vol = (e1 + e2 + e3) / 3.0
    d1, d2, d3 = (e1 - vol) * relax, (e2 - vol) * relax, (e3 - vol) * relax
    tau1, tau2 = 2.0 * G * d1 + 3.0 * K * vol, 2.0 * G * d2 + 3.0 * K * vol
    x1, x2 = np.exp(2.0 * (d1 + vol)), np.exp(2.0 * (d2 + vol))
    # tau and the new be from their principal values
    cc, ss, cx = 0.5 * (1.0 + c2), 0.5 * (1.0 - c2), 0.5 * s2        # n n^T
    s00, s01, s11 = tau1 * cc + tau2 * ss, (tau1 - tau2) * cx, tau1 * ss + tau2 * cc
    n00, n01, n11 = x1 * cc + x2 * ss, (x1 - x2) * cx, x1 * ss + x2 * cc
    # F^-1 and F^-T
    i00, i01, i10, i11 = f11 / J, -f01 / J, -f10 / J, f00 / J
    # P = tau F^-T: P_iJ = tau_ik Finv_Jk
    P[e, 0, 0] += s00 * i00 + s01 * i01
    P[e, 0, 1] += s00 * i10 + s01 * i11
    P[e, 1, 0] += s01 * i00 + s11 * i01
    P[e, 1, 1] += s01 * i10 + s11 * i11
    # Cv^-1 new = F^-1 be F^-T
    h00, h01 = i00 * n00 + i01 * n01, i00 * n01 + i01 * n11
    h10, h11 = i10 * n00 + i11 * n01, i10 * n01 + i11 * n11
    Cv_new[s, 0, 0] = h00 * i00 + h01 * i01
    Cv_new[s, 0, 1] = Cv_new[s, 1, 0] = h00 * i10 + h01 * i11
    Cv_new[s, 1, 1] = h10 * i10 + h11 * i11
    Cv_new[s, 0, 2] = Cv_new[s, 1, 2] = Cv_new[s, 2, 0] = Cv_new[s, 2, 1] = 0.0
    Cv_new[s, 2, 2] = np.exp(2.0 * (d3 + vol))
    return J


@njit(cache=True, inline="always")
def add_kelvin_voigt(F, e, E_ref, eta, P, A, E_new, tangent):
    """Add F S, S = 2 eta (E - E_ref), at element e; write E.

    With eta = mu_ecm / dt and E_ref = E_n this is backward Euler of
    S = 2 mu_ecm dE/dt; mech/body.py passes the BDF weights.
    """
    f00, f01, f10, f11 = F[e, 0, 0], F[e, 0, 1], F[e, 1, 0], F[e, 1, 1]
    E00 = 0.5 * (f00 * f00 + f10 * f10 - 1.0)
    E01 = 0.5 * (f00 * f01 + f10 * f11)
    E11 = 0.5 * (f01 * f01 + f11 * f11 - 1.0)
    E_new[e, 0, 0], E_new[e, 0, 1], E_new[e, 1, 0], E_new[e, 1, 1] = E00, E01, E01, E11
    S00 = 2.0 * eta * (E00 - E_ref[e, 0, 0])
    S01 = 2.0 * eta * (E01 - E_ref[e, 0, 1])
    S11 = 2.0 * eta * (E11 - E_ref[e, 1, 1])
    P[e, 0, 0] += f00 * S00 + f01 * S01
    P[e, 0, 1] += f00 * S01 + f01 * S11
    P[e, 1, 0] += f10 * S00 + f11 * S01
    P[e, 1, 1] += f10 * S01 + f11 * S11
    if tangent:
        Fm = ((f00, f01), (f10, f11))
        S = ((S00, S01), (S01, S11))
        # d(F S)/dF_kL = d_ik S_JL + eta (F_iL F_kJ + (F F^T)_ik d_JL)
        for i in range(2):
            for J_ in range(2):
                for k in range(2):
                    for L in range(2):
                        v = eta * Fm[i][L] * Fm[k][J_]
                        if i == k:
                            v += S[J_][L]
                        if J_ == L:
                            v += eta * (Fm[i][0] * Fm[k][0] + Fm[i][1] * Fm[k][1])
                        A[e, i, J_, k, L] += v


@njit(cache=True)
def _neo_hookean_all(F, mu, lam, ax, weight, P, A, psi, tangent):
    J_min = np.inf
    for e in range(F.shape[0]):
        J, psi[e] = add_neo_hookean(F, e, mu, lam, ax[e], weight[e], P, A, tangent)
        J_min = min(J_min, J)
    return J_min


@njit(cache=True)
def _maxwell_all(F, Cv, G, K, relax, P, Cv_new):
    J_min = np.inf
    for e in range(F.shape[0]):
        J_min = min(J_min, add_maxwell(F, e, Cv, e, G, K, relax, P, Cv_new))
    return J_min


def _flat(F: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(np.asarray(F, dtype=float).reshape(-1, 2, 2))


def _active(F: np.ndarray, ea: np.ndarray | None, m: Elastic, tangent: bool
            ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray]:
    shape = np.shape(F)[:-2]
    Ff = _flat(F)
    n = Ff.shape[0]
    if ea is None:
        ax = weight = np.ones(n)
    else:
        Ja = np.broadcast_to(np.asarray(ea, dtype=float), shape).reshape(-1) + 1.0
        if np.any(Ja <= 0):
            raise ValueError(f"active strain gives det Fsa = {Ja.min():.3g} <= 0 (ea <= -1)")
        ax, weight = 1.0 / Ja, Ja
    P = np.zeros((n, 2, 2))
    A = np.zeros((n if tangent else 1, 2, 2, 2, 2))
    psi = np.zeros(n)
    J_min = _neo_hookean_all(Ff, m.mu, m.lam, ax, weight, P, A, psi, tangent)
    if J_min <= 0:
        raise FloatingPointError(f"det Fe = {J_min:.3g} <= 0: the element is inverted")
    return P.reshape(shape + (2, 2)), A.reshape(shape + (2,) * 4) if tangent else None, psi.reshape(shape)


def neo_hookean(F: np.ndarray, m: Elastic, tangent: bool = True
                ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray]:
    """First Piola-Kirchhoff stress P, tangent A = dP/dF (..., 2, 2, 2, 2) and energy density.

    With ``tangent=False`` A is None (a Newton iteration that reuses an
    earlier factorisation needs only P).
    """
    return _active(F, None, m, tangent)


def solid_stress(F: np.ndarray, ea: np.ndarray, m: Elastic, tangent: bool = True
                 ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray]:
    """P, dP/dF (None without ``tangent``) and energy per reference volume of the active solid (Eq. 27)."""
    return _active(F, ea, m, tangent)


def maxwell_update(F: np.ndarray, Cv_inv: np.ndarray, dt: float, m: Elastic, mu_v: float
                   ) -> tuple[np.ndarray, np.ndarray]:
    """One exponential-map step of the fluid branch (Eqs 28-29).

    Returns the first Piola-Kirchhoff stress P (..., 2, 2) at the end of the
    step and the updated Cv^-1 (..., 3, 3).  ``mu_v`` in kPa·s.  In plane
    strain every tensor is block-diagonal (in-plane 2x2, out-of-plane 33).
    """
    shape = np.shape(F)[:-2]
    Ff = _flat(F)
    Cv = np.ascontiguousarray(np.asarray(Cv_inv, dtype=float).reshape(-1, 3, 3))
    P = np.zeros_like(Ff)
    Cv_new = np.zeros_like(Cv)
    if _maxwell_all(Ff, Cv, m.mu, m.bulk, 1.0 / (1.0 + 2.0 * m.mu * dt / mu_v), P, Cv_new) <= 0:
        raise FloatingPointError("det F <= 0: the element is inverted")
    return P.reshape(shape + (2, 2)), Cv_new.reshape(shape + (3, 3))


@njit(cache=True)
def _cauchy(F, P, sigma):
    for e in range(F.shape[0]):
        J = F[e, 0, 0] * F[e, 1, 1] - F[e, 0, 1] * F[e, 1, 0]
        for i in range(2):
            for k in range(2):
                sigma[e, i, k] = (P[e, i, 0] * F[e, k, 0] + P[e, i, 1] * F[e, k, 1]) / J


def cauchy(F: np.ndarray, P: np.ndarray) -> np.ndarray:
    """sigma = P F^T / J."""
    shape = np.broadcast_shapes(np.shape(F), np.shape(P))
    sigma = np.empty(shape).reshape(-1, 2, 2)
    _cauchy(np.ascontiguousarray(np.broadcast_to(F, shape)).reshape(-1, 2, 2),
            np.ascontiguousarray(np.broadcast_to(P, shape)).reshape(-1, 2, 2), sigma)
    return sigma.reshape(shape)


@njit(cache=True)
def _invariants(F, P, vm, trace):
    for e in range(F.shape[0]):
        J = F[e, 0, 0] * F[e, 1, 1] - F[e, 0, 1] * F[e, 1, 0]
        sxx = (P[e, 0, 0] * F[e, 0, 0] + P[e, 0, 1] * F[e, 0, 1]) / J
        syy = (P[e, 1, 0] * F[e, 1, 0] + P[e, 1, 1] * F[e, 1, 1]) / J
        sxy = (P[e, 0, 0] * F[e, 1, 0] + P[e, 0, 1] * F[e, 1, 1]) / J
        vm[e] = np.sqrt(sxx * sxx - sxx * syy + syy * syy + 3.0 * sxy * sxy)
        trace[e] = sxx + syy


def stress_invariants(F: np.ndarray, P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Von Mises stress and trace of sigma = P F^T / J per element, (n, 2, 2) each, in one pass:
    what a run reads at every step, where the rotated tensor itself is not needed."""
    F = np.ascontiguousarray(F, dtype=float).reshape(-1, 2, 2)
    P = np.ascontiguousarray(P, dtype=float).reshape(-1, 2, 2)
    vm, trace = np.empty(F.shape[0]), np.empty(F.shape[0])
    _invariants(F, P, vm, trace)
    return vm, trace


def von_mises(sigma: np.ndarray) -> np.ndarray:
    """In-plane von Mises stress sqrt(sxx² - sxx syy + syy² + 3 sxy²) (rotation invariant)."""
    sxx, syy, sxy = sigma[..., 0, 0], sigma[..., 1, 1], sigma[..., 0, 1]
    return np.sqrt(sxx**2 - sxx * syy + syy**2 + 3.0 * sxy**2)
