"""The compiled body loop (mech/body.py) and the linear solvers (mech/linear.py):
the fused loop gives exactly the per-law stresses, both solver backends give
the same Newton iterates, an indefinite tangent falls back to LU, and a
mechanics run repeats bit for bit."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from llpmodel.coupling.llp.mesh import LLPMesh
from llpmodel.mech.body import body_stress, constants
from llpmodel.mech.linear import SymmetricSolver, available_backends
from llpmodel.mech.material import maxwell_update, neo_hookean, solid_stress
from llpmodel.mech.quasistatic import QuasiStatic

from .test_mech_quasistatic import PARAMS, cycle

RNG = np.random.default_rng(11)


def test_fused_loop_equals_the_laws_one_by_one() -> None:
    n = 40
    F = np.eye(2) + 0.25 * RNG.uniform(-1, 1, (n, 2, 2))
    F[:, 0, 0] += 0.3                                 # keep det F > 0
    ea = RNG.uniform(-0.2, 0.2, n)
    cell = np.arange(n) % 3 != 0
    row = np.where(cell, np.cumsum(cell) - 1, -1)
    Cv = np.broadcast_to(np.eye(3), (cell.sum(), 3, 3)) + 0.05 * np.diag([1.0, -1.0, 0.5])
    E_prev = 0.02 * RNG.uniform(-1, 1, (n, 2, 2))
    E_prev = 0.5 * (E_prev + np.swapaxes(E_prev, 1, 2))
    dt, p = 3.0, PARAMS
    P, A = np.empty((n, 2, 2)), np.empty((n, 2, 2, 2, 2))
    # NaN-filled: every entry of the new fluid state (the off-plane zeros too) must be written
    Cv_new, E = np.full_like(Cv, np.nan), np.zeros((n, 2, 2))
    assert body_stress(F, ea, row, Cv, E_prev, *constants(p.solid, p.fluid, p.mu_fv, p.ecm, p.mu_ecm),
                       dt, 1.0, P, A, Cv_new, E, True) == 0
    Ps, As, _ = solid_stress(F[cell], ea[cell], p.solid)
    Pf, Cf = maxwell_update(F[cell], Cv, dt, p.fluid, p.mu_fv)
    assert np.allclose(P[cell], Ps + Pf, rtol=1e-13, atol=1e-14)
    assert np.allclose(A[cell], As + neo_hookean(F[cell], p.fluid)[1], rtol=1e-13, atol=1e-14)
    assert np.allclose(Cv_new, Cf, rtol=1e-13, atol=1e-15)
    Fe = F[~cell]
    Ee = 0.5 * (np.swapaxes(Fe, 1, 2) @ Fe - np.eye(2))
    S = 2.0 * p.mu_ecm / dt * (Ee - E_prev[~cell])
    assert np.allclose(P[~cell], neo_hookean(Fe, p.ecm)[0] + Fe @ S, rtol=1e-13, atol=1e-14)
    assert np.allclose(E[~cell], Ee, rtol=1e-13, atol=1e-15)
    # the ECM tangent is the derivative of its stress (the viscous part included)
    h = 1e-6
    for i in range(2):
        for J in range(2):
            dF = np.zeros((2, 2))
            dF[i, J] = h
            out = []
            for sign in (1, -1):
                Pq = np.empty((n, 2, 2))
                body_stress(F + sign * dF, ea, row, Cv, E_prev,
                            *constants(p.solid, p.fluid, p.mu_fv, p.ecm, p.mu_ecm), dt, 1.0, Pq,
                            np.empty((1, 2, 2, 2, 2)), np.empty_like(Cv), np.zeros((n, 2, 2)), False)
                out.append(Pq[~cell])
            assert np.allclose((out[0] - out[1]) / (2 * h), A[~cell][:, :, :, i, J], rtol=1e-6, atol=1e-7)


def body_loop(F: np.ndarray, slots: np.ndarray, params=PARAMS, dt: float = 1.0, rate_weight: float = 1.0,
              E_ref: np.ndarray | None = None, tangent: bool = False
              ) -> tuple[np.ndarray, np.ndarray, int]:
    """body_stress on triangles from rest (fluid state I): P, A and the count of inverted triangles."""
    n, cells = F.shape[0], max(int((slots >= 0).sum()), 1)
    P, A = np.empty((n, 2, 2)), np.empty((n if tangent else 1, 2, 2, 2, 2))
    Cv = np.broadcast_to(np.eye(3), (cells, 3, 3)).copy()
    E_ref = np.zeros((n, 2, 2)) if E_ref is None else E_ref
    p = params
    inverted = body_stress(F, np.zeros(n), slots, Cv, E_ref, *constants(p.solid, p.fluid, p.mu_fv, p.ecm, p.mu_ecm),
                           dt, rate_weight, P, A, np.empty_like(Cv), np.zeros((n, 2, 2)), tangent)
    return P, A, inverted


def test_inverted_triangles_are_counted() -> None:
    F = np.array([[[-1.0, 0.0], [0.0, 1.0]], [[1.0, 0.0], [0.0, 1.0]]])
    assert body_loop(F, np.array([0, -1]))[2] == 1
    # det F = 0 exactly (a triangle collapsed onto a line) is inverted too, in a cell and in the ECM
    flat = np.broadcast_to(np.ones((2, 2)), (4, 2, 2)).copy()
    assert body_loop(flat, np.array([0, 1, -1, -1]))[2] == 4


def spd_matrix(n: int = 60) -> sp.csr_matrix:
    M = sp.random(n, n, density=0.08, random_state=np.random.RandomState(4))
    return sp.csr_matrix(M @ M.T + sp.eye(n) * 2.0)


@pytest.mark.parametrize("backend", available_backends())
def test_backends_solve_spd_systems(backend: str) -> None:
    K = spd_matrix()
    K.sort_indices()
    solver = SymmetricSolver(K, backend)
    b = RNG.standard_normal(K.shape[0])
    for scale in (1.0, 3.0):               # a second numeric factorisation on the same pattern
        solver.factorise(K * scale)
        assert np.abs((K * scale) @ solver.solve(b) - b).max() < 1e-10
    assert solver.indefinite == 0


@pytest.mark.parametrize("backend", available_backends())
def test_a_single_precision_factor_solves_to_float32_accuracy(backend: str) -> None:
    """The factor in float32: a solve in float64 whose residual is float32's (about 1e-7 of b),
    not float64's."""
    K = spd_matrix()
    K.sort_indices()
    b = RNG.standard_normal(K.shape[0])
    single, double = SymmetricSolver(K, backend, single=True), SymmetricSolver(K, backend)
    single.factorise(K)
    double.factorise(K)
    x = single.solve(b)
    assert x.dtype == np.float64
    error = np.abs(K @ x - b).max() / np.abs(b).max()
    assert 1e-12 < error < 1e-5
    assert np.abs(K @ double.solve(b) - b).max() / np.abs(b).max() < 1e-12


@pytest.mark.skipif("pardiso" not in available_backends(), reason="no MKL on this platform")
def test_pardiso_hands_an_indefinite_matrix_to_lu() -> None:
    K = spd_matrix()
    K = sp.csr_matrix(K - sp.eye(K.shape[0]) * 0.5 * abs(K).max())
    K.sort_indices()
    solver = SymmetricSolver(K, "pardiso")
    solver.factorise(K)
    b = RNG.standard_normal(K.shape[0])
    assert solver.indefinite == 1
    assert np.abs(K @ solver.solve(b) - b).max() < 1e-9


def test_unknown_backend_is_refused() -> None:
    with pytest.raises(ValueError, match="not available"):
        SymmetricSolver(spd_matrix(), "cholmod")


def run_steps(m: LLPMesh, backend: str = "auto", threads: int = 1) -> QuasiStatic:
    qs = QuasiStatic(m.points, m.triangles, m.cell_id, m.cap, PARAMS, solver=backend, threads=threads)
    cycle(qs, 0.1, 6, cells=106)
    return qs


def test_backends_agree_on_the_llp(coarse_mesh: LLPMesh) -> None:
    runs = [run_steps(coarse_mesh, b) for b in available_backends()]
    for other in runs[1:]:
        assert np.abs(other.u - runs[0].u).max() < 1e-8


@pytest.mark.parametrize("threads", [1, 2])
def test_mechanics_repeats_bit_for_bit(coarse_mesh: LLPMesh, threads: int) -> None:
    """Also with the linear solver on two threads, whose sums must not depend on which
    thread finishes first."""
    a, b = run_steps(coarse_mesh, threads=threads), run_steps(coarse_mesh, threads=threads)
    assert a.linear.threads == threads
    assert np.array_equal(a.u, b.u) and np.array_equal(a.sigma, b.sigma)
    assert np.array_equal(a.Cv_inv, b.Cv_inv)


@pytest.mark.skipif("pardiso" not in available_backends(), reason="no MKL on this platform")
def test_two_threads_solve_what_one_does() -> None:
    """A 2D Laplacian large enough for PARDISO to split its elimination tree: the same
    solution to double-precision rounding, bit-identical over repeated factorisations."""
    n = 120
    T = sp.diags([-1.0, 2.0, -1.0], [-1, 0, 1], shape=(n, n))
    K = sp.csr_matrix(sp.kron(T, sp.eye(n)) + sp.kron(sp.eye(n), T) + sp.eye(n * n) * 1e-3)
    K.sort_indices()
    b = RNG.standard_normal(n * n)
    one, two = SymmetricSolver(K, "pardiso"), SymmetricSolver(K, "pardiso", threads=2)
    one.factorise(K)
    x1 = one.solve(b)
    solutions = []
    for _ in range(3):
        two.factorise(K)
        solutions.append(two.solve(b))
    assert all(np.array_equal(solutions[0], x) for x in solutions[1:])
    assert np.abs(solutions[0] - x1).max() < 1e-10 * np.abs(x1).max()
