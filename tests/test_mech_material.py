"""Constitutive laws (mech/material.py): derivatives, zero stress at the active
state, objectivity, small-strain limit, Maxwell relaxation."""

import numpy as np
import pytest

from llpmodel.mech.material import Elastic, cauchy, maxwell_update, neo_hookean, solid_stress, von_mises

SOLID = Elastic(E=10.0, nu=0.3)      # Table 1, kPa
FLUID = Elastic(E=0.1, nu=0.4)
RNG = np.random.default_rng(3)


def random_F(n: int, scale: float = 0.3) -> np.ndarray:
    F = np.eye(2) + scale * RNG.uniform(-1, 1, (n, 2, 2))
    return F[np.linalg.det(F) > 0.3]


def rotation(theta: float) -> np.ndarray:
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s], [s, c]])


def test_stress_and_tangent_are_derivatives_of_the_energy() -> None:
    F = random_F(20)
    ea = RNG.uniform(-0.3, 0.3, F.shape[0])
    P, A, psi = solid_stress(F, ea, SOLID)
    h = 1e-6
    for i in range(2):
        for J in range(2):
            dF = np.zeros((2, 2))
            dF[i, J] = h
            Pp, _, psip = solid_stress(F + dF, ea, SOLID)
            Pm, _, psim = solid_stress(F - dF, ea, SOLID)
            assert np.allclose((psip - psim) / (2 * h), P[:, i, J], rtol=1e-6, atol=1e-8)
            assert np.allclose((Pp - Pm) / (2 * h), A[:, :, :, i, J], rtol=1e-5, atol=1e-7)


def test_active_state_is_stress_free() -> None:
    ea = np.array([-0.2, 0.0, 0.1, 0.17])
    F = np.zeros((4, 2, 2))
    F[:, 0, 0] = 1 + ea
    F[:, 1, 1] = 1.0
    P, _, psi = solid_stress(F, ea, SOLID)
    assert np.abs(P).max() < 1e-14 and np.abs(psi).max() < 1e-14


def test_objectivity_and_rigid_rotation() -> None:
    F = random_F(10)
    ea = RNG.uniform(-0.2, 0.2, F.shape[0])
    Q = rotation(0.7)
    P, _, psi = solid_stress(F, ea, SOLID)
    PQ, _, psiQ = solid_stress(Q @ F, ea, SOLID)
    assert np.allclose(PQ, Q @ P, atol=1e-12)
    assert np.allclose(psiQ, psi, atol=1e-12)
    assert np.allclose(cauchy(Q @ F, PQ), Q @ cauchy(F, P) @ Q.T, atol=1e-12)
    P0, _, psi0 = neo_hookean(np.broadcast_to(Q, (1, 2, 2)).copy(), SOLID)
    assert np.abs(P0).max() < 1e-14 and abs(psi0[0]) < 1e-14


def test_small_strain_limit_is_plane_strain_hooke() -> None:
    eps = 1e-6 * np.array([[1.0, 0.4], [0.4, -0.7]])
    P, _, _ = neo_hookean((np.eye(2) + eps)[None], SOLID)
    hooke = SOLID.lam * np.trace(eps) * np.eye(2) + 2 * SOLID.mu * eps
    assert np.allclose(P[0], hooke, rtol=1e-5, atol=1e-12)


def test_inverted_and_impossible_states_are_refused() -> None:
    with pytest.raises(FloatingPointError):
        neo_hookean(np.array([[[-1.0, 0.0], [0.0, 1.0]]]), SOLID)
    with pytest.raises(ValueError, match="det Fsa"):
        solid_stress(np.eye(2)[None], np.array([-1.5]), SOLID)


def test_maxwell_relaxation_under_held_stretch() -> None:
    """Deviatoric stress decays as exp(-2 G t / mu_v); the viscous flow keeps volume."""
    mu_v = 300.0          # 3e5 Pa s in kPa s
    F = np.array([[[1.05, 0.0], [0.0, 1.0]]])
    t_end = 2 * mu_v / (2 * FLUID.mu)    # two relaxation times
    errors = []
    for n in (50, 100, 200, 400):
        dt = t_end / n
        Cv_inv = np.eye(3)[None].copy()
        P0, _ = maxwell_update(F, Cv_inv, 0.0, FLUID, mu_v)
        for _ in range(n):
            P, Cv_inv = maxwell_update(F, Cv_inv, dt, FLUID, mu_v)
        s0, s = cauchy(F, P0)[0], cauchy(F, P)[0]
        dev0 = s0[0, 0] - s0[1, 1]
        errors.append(abs((s[0, 0] - s[1, 1]) / dev0 - np.exp(-2.0)))
        # backward Euler in log strain: exactly (1 + 2 G dt / mu_v)^-n on the deviator
        assert (s[0, 0] - s[1, 1]) / dev0 == pytest.approx((1 + 2 * FLUID.mu * dt / mu_v) ** -n, rel=1e-9)
        # the viscous flow is isochoric: det Cv^-1 stays 1 (pressure is not relaxed)
        assert np.linalg.det(Cv_inv[0]) == pytest.approx(1.0, abs=1e-12)
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(np.abs(orders - 1.0) < 0.05)


def test_homogeneous_stretch_gives_the_closed_form_stress() -> None:
    """F = diag(s, 1) (plane strain): P11 = mu (s - 1/s) + lam ln(s)/s, P22 = lam ln s, sigma = P F^T / s."""
    s = np.array([0.8, 1.1, 1.5])
    F = np.zeros((3, 2, 2))
    F[:, 0, 0], F[:, 1, 1] = s, 1.0
    P, _, _ = neo_hookean(F, SOLID)
    mu, lam = SOLID.mu, SOLID.lam
    assert np.allclose(P[:, 0, 0], mu * (s - 1 / s) + lam * np.log(s) / s, rtol=1e-13)
    assert np.allclose(P[:, 1, 1], lam * np.log(s), rtol=1e-13)
    assert np.allclose(P[:, 0, 1], 0) and np.allclose(P[:, 1, 0], 0)
    sigma = cauchy(F, P)
    assert np.allclose(sigma[:, 0, 0], (mu * (s * s - 1) + lam * np.log(s)) / s, rtol=1e-13)
    # and through the active split: F = diag(s (1 + ea), 1) with Fsa = diag(1 + ea, 1) gives
    # the same stress as the passive stretch s, scaled by Ja = 1 + ea per reference volume
    ea = np.full(3, 0.2)
    Pa, _, _ = solid_stress(F * np.array([1.2, 1.0])[None, None, :], ea, SOLID)
    assert np.allclose(cauchy(F * np.array([1.2, 1.0])[None, None, :], Pa), sigma, rtol=1e-12)


def test_von_mises_of_hand_computed_states() -> None:
    """In-plane von Mises sqrt(sxx² - sxx syy + syy² + 3 sxy²) on states worked out by hand: uniaxial
    2 -> 2, pure shear 3 -> 3 sqrt(3), and (1, -2, 3) -> sqrt(1 + 2 + 4 + 27) = sqrt(34)."""
    states = np.array([[[2.0, 0.0], [0.0, 0.0]], [[0.0, 3.0], [3.0, 0.0]], [[1.0, 3.0], [3.0, -2.0]]])
    assert von_mises(states) == pytest.approx([2.0, 3.0 * np.sqrt(3.0), np.sqrt(34.0)], rel=1e-14)


SOLID = Elastic(10.0, 0.3)


def test_a_state_at_exactly_zero_determinant_is_refused() -> None:
    """det <= 0 is refused, not only det < 0: a cell whose active strain is -1 (Fsa singular),
    and an elastic or viscous branch with F of determinant exactly 0."""
    F = np.eye(2)[None]
    with pytest.raises(ValueError, match="det Fsa"):
        solid_stress(F, np.array([-1.0]), SOLID)
    flat = np.array([[[1.0, 0.0], [0.0, 0.0]]])
    with pytest.raises(FloatingPointError, match="inverted"):
        neo_hookean(flat, SOLID)
    with pytest.raises(FloatingPointError):
        maxwell_update(flat, np.eye(3)[None], 1.0, Elastic(0.1, 0.4), 300.0)


def test_the_cauchy_kernel_stays_inside_its_arrays() -> None:
    """numba does not check bounds: compiled again with the check, the kernel must run on a batch
    and give what the production kernel gives."""
    import numba

    from llpmodel.mech import material

    rng = np.random.default_rng(3)
    F = np.eye(2) + 0.2 * rng.standard_normal((5, 2, 2))
    P = rng.standard_normal((5, 2, 2))
    checked = numba.njit(boundscheck=True)(material._cauchy.py_func)
    sigma = np.empty((5, 2, 2))
    checked(F, P, sigma)
    assert np.array_equal(sigma, cauchy(F, P))
