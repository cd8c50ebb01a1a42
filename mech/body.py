"""The body's constitutive loop: every triangle's stress in one compiled pass.

Cells carry the active solid (Eq. 27) in parallel with the Maxwell fluid
(Eqs 28-29); the ECM is Kelvin-Voigt (ledger M3).  The laws themselves are
the point functions of :mod:`llpmodel.mech.material`; this loop only picks them per
triangle, so the physics is written once.  Triangles are independent, so the
loop runs on all cores with results identical to the serial loop.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from llpmodel.mech.material import add_kelvin_voigt, add_maxwell, add_neo_hookean


@njit(cache=True, parallel=True)
def body_stress(F, ea, slot, Cv, E_ref, solid, fluid, ecm, dt, rate_weight, P, A, Cv_new, E_new, tangent):
    """Fill P (and A) per triangle, Cv_new per cell triangle and E_new; return the count of inverted ones.

    ``slot[e]`` is the row of triangle e in the fluid state Cv (-1: ECM).
    ``solid``, ``fluid``, ``ecm`` are (mu, lam, bulk, viscosity) rows
    (:func:`constants`).  The ECM strain rate is taken as
    dE/dt = rate_weight (E - E_ref) / dt: backward Euler with rate_weight = 1
    and E_ref = E_n, the BDF formulas with the weights of :meth:`QuasiStatic.ecm_rate`.
    """
    mu_s, lam_s = solid[0], solid[1]
    mu_f, lam_f, K_f, mu_fv = fluid[0], fluid[1], fluid[2], fluid[3]
    mu_e, lam_e, eta = ecm[0], ecm[1], ecm[3] * rate_weight / dt
    relax = 1.0 / (1.0 + 2.0 * mu_f * dt / mu_fv)
    scratch = np.zeros((F.shape[0] if tangent else 1, 2, 2))
    inverted = 0
    for e in prange(F.shape[0]):
        P[e] = 0.0
        if tangent:
            A[e] = 0.0
        s = slot[e]
        if s >= 0:
            Ja = 1.0 + ea[e]
            J, _ = add_neo_hookean(F, e, mu_s, lam_s, 1.0 / Ja, Ja, P, A, tangent)
            add_maxwell(F, e, Cv, s, mu_f, K_f, relax, P, Cv_new)
            if tangent:
                # the fluid branch is 1 % of the solid's stiffness: its elastic tangent suffices
                add_neo_hookean(F, e, mu_f, lam_f, 1.0, 1.0, scratch, A, True)
            E_new[e] = 0.0       # the ECM strain is kept for ECM triangles only
            if J <= 0.0:         # J = det F / (1 + ea) has the sign of det F, which the fluid branch checks
                inverted += 1
        else:
            J, _ = add_neo_hookean(F, e, mu_e, lam_e, 1.0, 1.0, P, A, tangent)
            add_kelvin_voigt(F, e, E_ref, eta, P, A, E_new, tangent)
            if J <= 0.0:
                inverted += 1
    return inverted


def constants(solid, fluid, mu_fv: float, ecm, mu_ecm: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The (mu, lam, bulk, viscosity) rows :func:`body_stress` takes, from Elastic constants."""
    return (np.array([solid.mu, solid.lam, solid.bulk, 0.0]),
            np.array([fluid.mu, fluid.lam, fluid.bulk, mu_fv]),
            np.array([ecm.mu, ecm.lam, ecm.bulk, mu_ecm]))
