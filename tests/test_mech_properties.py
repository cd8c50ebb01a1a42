"""Laws that must hold for every input (hypothesis): objectivity of each constitutive law
under any rotation, symmetry of the tangent, and a Maxwell step that never creates energy."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from llpmodel.mech.material import Elastic, cauchy, maxwell_update, solid_stress

from .test_mech_body import body_loop
from .test_mech_material import rotation
from .test_mech_quasistatic import PARAMS

SOLID, FLUID = PARAMS.solid, PARAMS.fluid
entries = st.floats(-0.3, 0.3, allow_nan=False)
angles = st.floats(-np.pi, np.pi, allow_nan=False)
PROPERTY = settings(max_examples=60, deadline=None)


def deformation(a: np.ndarray) -> np.ndarray:
    """A deformation gradient near I with det F > 0.3 (entries of ``a`` in [-0.3, 0.3])."""
    return (np.eye(2) + a.reshape(2, 2))[None]


def viscous_metric(a: np.ndarray) -> np.ndarray:
    """An inverse viscous metric Cv^-1 = exp(2 e_v) with a traceless, block-diagonal e_v (det 1)."""
    e = np.zeros((3, 3))
    e[0, 0], e[1, 1], e[0, 1] = a[0], a[1], a[2]
    e[1, 0] = e[0, 1]
    e[2, 2] = -(a[0] + a[1])
    w, v = np.linalg.eigh(e)
    return (v * np.exp(2 * w)) @ v.T


def ecm_state(F: np.ndarray, E_ref: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    P, A, _ = body_loop(F, np.array([-1]), dt=dt, E_ref=E_ref, tangent=True)
    return P, A


@PROPERTY
@given(arrays(float, 4, elements=entries), st.floats(-0.3, 0.3), angles)
def test_active_solid_is_objective(a, ea, theta) -> None:
    F, Q = deformation(a), rotation(theta)
    P, _, psi = solid_stress(F, np.array([ea]), SOLID)
    PQ, _, psiQ = solid_stress(Q @ F, np.array([ea]), SOLID)
    assert np.allclose(PQ, Q @ P, atol=1e-11)
    assert np.allclose(psiQ, psi, atol=1e-11)
    assert np.allclose(cauchy(Q @ F, PQ), Q @ cauchy(F, P) @ Q.T, atol=1e-11)


@PROPERTY
@given(arrays(float, 4, elements=entries), arrays(float, 3, elements=st.floats(-0.2, 0.2)), angles,
       st.floats(0.1, 1000.0))
def test_maxwell_branch_is_objective(a, v, theta, dt) -> None:
    F, Q, Cv = deformation(a), rotation(theta), viscous_metric(v)[None]
    P, Cv_new = maxwell_update(F, Cv, dt, FLUID, PARAMS.mu_fv)
    PQ, Cv_newQ = maxwell_update(Q @ F, Cv, dt, FLUID, PARAMS.mu_fv)
    assert np.allclose(PQ, Q @ P, atol=1e-12)
    assert np.allclose(Cv_newQ, Cv_new, atol=1e-10)      # the viscous state lives in the reference


@PROPERTY
@given(arrays(float, 4, elements=entries), arrays(float, 3, elements=st.floats(-0.1, 0.1)), angles)
def test_ecm_is_objective_and_its_tangent_symmetric(a, e, theta) -> None:
    F, Q = deformation(a), rotation(theta)
    E_ref = np.array([[[e[0], e[2]], [e[2], e[1]]]])
    P, A = ecm_state(F, E_ref, 3.0)
    PQ, _ = ecm_state(Q @ F, E_ref, 3.0)
    assert np.allclose(PQ, Q @ P, atol=1e-9 * max(1.0, np.abs(P).max()))
    assert np.allclose(A[0], np.einsum("iJkL->kLiJ", A[0]), atol=1e-9 * np.abs(A).max())


@PROPERTY
@given(arrays(float, 4, elements=entries), st.floats(-0.3, 0.3))
def test_solid_tangent_is_symmetric(a, ea) -> None:
    _, A, _ = solid_stress(deformation(a), np.array([ea]), SOLID)
    assert np.allclose(A[0], np.einsum("iJkL->kLiJ", A[0]), atol=1e-12 * np.abs(A).max())


def log_strain(F: np.ndarray, Cv: np.ndarray) -> np.ndarray:
    """Principal logarithmic elastic strains of be = F Cv^-1 F^T (plane strain: F33 = 1)."""
    F3 = np.eye(3)
    F3[:2, :2] = F
    return 0.5 * np.log(np.linalg.eigvalsh(F3 @ Cv @ F3.T))


@PROPERTY
@given(arrays(float, 4, elements=entries), arrays(float, 3, elements=st.floats(-0.2, 0.2)),
       st.floats(0.01, 1e5), st.floats(0.1, 1.0), st.floats(0.0, 0.45))
def test_a_maxwell_step_dissipates_and_keeps_the_volume(a, v, dt, E, nu) -> None:
    """At fixed F the viscous flow relaxes the elastic deviator: the stored energy
    psi = G |dev e|² + K/2 (tr e)² never grows, tr e is kept, and the stress is the
    Hencky stress of the new elastic strain (G, K from E and nu by hand)."""
    m = Elastic(E, nu)
    G, K = E / (2 * (1 + nu)), E / (3 * (1 - 2 * nu))
    F, Cv = deformation(a)[0], viscous_metric(v)
    P, Cv_new = maxwell_update(F[None], Cv[None], dt, m, PARAMS.mu_fv)

    def psi(e: np.ndarray) -> float:
        dev = e - e.mean()
        return G * float(dev @ dev) + 0.5 * K * float(e.sum()) ** 2

    e_trial, e_new = log_strain(F, Cv), log_strain(F, Cv_new[0])
    assert psi(e_new) <= psi(e_trial) * (1 + 1e-12) + 1e-15
    assert abs(e_new.sum() - e_trial.sum()) < 1e-10
    # Kirchhoff stress tau = J sigma in the plane: 2 G dev e + K tr e, in be's eigenbasis
    F3 = np.eye(3)
    F3[:2, :2] = F
    w, n = np.linalg.eigh((F3 @ Cv_new[0] @ F3.T)[:2, :2])
    e_plane = 0.5 * np.log(w)
    tau = np.linalg.det(F) * cauchy(F[None], P)[0]
    expected = (n * (2 * G * (e_plane - e_new.mean()) + K * e_new.sum())) @ n.T
    assert np.allclose(tau, expected, atol=1e-10 * max(E, 1.0))
