"""Quasi-static steps (mech/quasistatic.py): stress-free active patch, the
single-cell inchworm, and no drift under mirror-symmetric activation."""

from __future__ import annotations

import numpy as np
import pytest

from llpmodel.coupling.llp.mesh import LLPMesh, single_cell_mesh
from llpmodel.mech.material import Elastic, cauchy, solid_stress
from llpmodel.mech.quasistatic import MechParams, QuasiStatic, _balance_parts, bdf_weights

PARAMS = MechParams(solid=Elastic(10.0, 0.3), fluid=Elastic(0.1, 0.4), mu_fv=300.0,
                    ecm=Elastic(1.0, 0.3), mu_ecm=300.0, mu_front=0.1, mu_rear=0.1)


@pytest.fixture(scope="module")
def cell() -> LLPMesh:
    return single_cell_mesh(5.0, 2.0, 2.0, 1.0)


def cap_centroid_distance(m: LLPMesh) -> float:
    a, c = m.areas, m.centroids[:, 0]
    return float(np.dot(a[m.cap == 1], c[m.cap == 1]) / a[m.cap == 1].sum()
                 - np.dot(a[m.cap == -1], c[m.cap == -1]) / a[m.cap == -1].sum())


def cycle(qs: QuasiStatic, amplitude: float, steps: int, period: float = 60.0, cells: int = 1) -> None:
    for k in range(steps):
        e0 = amplitude * np.sin(2 * np.pi * k / steps)
        e1 = amplitude * np.sin(2 * np.pi * (k + 1) / steps)
        qs.step(period / steps, np.full(cells, e1), np.full(cells, (e1 - e0) * steps / period))


def test_uniform_active_strain_in_a_free_cell_is_stress_free(cell: LLPMesh) -> None:
    """Solid branch alone: the cell takes F = R Fsa and carries no stress.

    (The fluid branch relaxes only its deviator, Eq. 29, so its bulk part keeps
    resisting the volume change of Fsa; see the next test.)
    """
    from dataclasses import replace

    solid_only = replace(PARAMS, fluid=Elastic(1e-12, 0.4))
    qs = QuasiStatic(cell.points, cell.triangles, cell.cell_id, cell.cap, solid_only, du_tol=1e-12)
    qs.step(1.0, np.array([0.15]), np.array([0.0]))
    F = qs.body.deformation_gradient(qs.u)
    C = np.swapaxes(F, 1, 2) @ F                 # rotation-free: the pins may turn the cell
    assert np.allclose(C, np.diag([1.15**2, 1.0]), atol=1e-9)
    P, _, _ = solid_stress(F, np.full(len(F), 0.15), PARAMS.solid)
    assert np.abs(cauchy(F, P)).max() < 1e-8 * PARAMS.solid.E
    assert np.abs(qs.body.internal_force(P)).max() < 1e-8


def test_with_the_fluid_branch_unrelaxed_the_cell_falls_short_of_fsa(cell: LLPMesh) -> None:
    """Solid (10 kPa) and fluid (0.1 kPa) in parallel: the stretch falls short by about E_f/E_s."""
    qs = QuasiStatic(cell.points, cell.triangles, cell.cell_id, cell.cap, PARAMS)
    qs.step(1.0, np.array([0.15]), np.array([0.0]))
    F = qs.body.deformation_gradient(qs.u)
    stretch = np.sqrt((np.swapaxes(F, 1, 2) @ F)[:, 0, 0])
    assert np.ptp(stretch) < 1e-9
    shortfall = (1.15 - stretch[0]) / 0.15
    assert 0.005 < shortfall < 0.02


@pytest.mark.parametrize("steps", [20, 40])
def test_single_cell_moves_two_amplitudes_times_cap_distance_per_cycle(cell: LLPMesh, steps: int) -> None:
    qs = QuasiStatic(cell.points, cell.triangles, cell.cell_id, cell.cap, PARAMS)
    x0 = qs.x.mean(axis=0)
    cycle(qs, 0.1, steps)
    moved = qs.x.mean(axis=0) - x0
    expected = 2 * 0.1 * cap_centroid_distance(cell)
    # exact only for small amplitude: each phase scales lengths by (1 + a)/(1 - a), not 1 + 2a
    assert moved[0] == pytest.approx(expected, rel=0.02)
    assert abs(moved[1]) < 1e-4


def test_motion_is_converged_in_time_steps(cell: LLPMesh) -> None:
    runs = []
    for steps in (20, 80):
        qs = QuasiStatic(cell.points, cell.triangles, cell.cell_id, cell.cap, PARAMS)
        x0 = qs.x.mean(axis=0)
        cycle(qs, 0.1, steps)
        runs.append(qs.x.mean(axis=0)[0] - x0[0])
    assert abs(runs[0] - runs[1]) < 1e-3 * abs(runs[1])


def test_mirror_symmetric_activation_gives_no_rotation_or_drift(coarse_mesh: LLPMesh) -> None:
    m = coarse_mesh
    qs = QuasiStatic(m.points, m.triangles, m.cell_id, m.cap, PARAMS)
    x0 = qs.x.copy()
    rotation = 0.0
    for k in range(10):
        e0, e1 = 0.1 * np.sin(2 * np.pi * k / 10), 0.1 * np.sin(2 * np.pi * (k + 1) / 10)
        rotation += qs.step(6.0, np.full(106, e1), np.full(106, (e1 - e0) / 6.0)).rotation
    moved = qs.x.mean(axis=0) - x0.mean(axis=0)
    # all rows in phase: 0.2213 µm per cycle at the converged mesh (h = 1 µm, 20 steps,
    # docs/benchmarks.md); this coarse mesh (h = 4) at 10 steps gives 0.213 (-3.7 %)
    assert moved[0] == pytest.approx(0.2213, rel=0.08)
    assert abs(moved[1]) < 1e-9 * abs(moved[0]) + 1e-12
    assert abs(rotation) < 1e-12


@pytest.mark.parametrize("mu", [1e-9, 1e-7, 1e-5])
def test_split_solver_matches_the_monolithic_reference_over_four_decades_of_friction(
        cell: LLPMesh, mu: float) -> None:
    """Friction inside the global Newton system (mech/reference.py) against the split solver.

    The paper's friction (1e-7 kPa s/µm², ledger M4) is 3e-9 of the stiffness;
    the monolithic solve moves the cell by the same 2 a d per cycle from
    1e-9 to 1e-5 (a 4-decade span around it), so friction selects only the
    rigid motion, which is what the split solver assumes.
    """
    from dataclasses import replace

    from llpmodel.mech.reference import Reference

    ref = Reference(cell.points, cell.triangles, cell.cell_id, cell.cap, PARAMS.solid,
                    PARAMS.ecm, mu, mu)
    for k in range(20):
        e0, e1 = 0.1 * np.sin(2 * np.pi * k / 20), 0.1 * np.sin(2 * np.pi * (k + 1) / 20)
        ref.step(3.0, np.array([e1]), np.array([e1 - e0]))
    moved_ref = ref.u[ref.basis.nodal_dofs[0]].mean()
    solid_only = replace(PARAMS, fluid=Elastic(1e-12, 0.4), mu_front=mu, mu_rear=mu)
    qs = QuasiStatic(cell.points, cell.triangles, cell.cell_id, cell.cap, solid_only, du_tol=1e-10)
    x0 = qs.x.mean(axis=0)
    cycle(qs, 0.1, 20)
    moved = qs.x.mean(axis=0)[0] - x0[0]
    assert moved_ref == pytest.approx(moved, rel=1e-6)
    # with the elastic solid alone the inchworm is exact: 2 a d
    assert moved == pytest.approx(2 * 0.1 * cap_centroid_distance(cell), rel=1e-6)


def test_tangent_is_symmetric_so_a_symmetric_factorisation_applies(coarse_mesh: LLPMesh) -> None:
    m = coarse_mesh
    qs = QuasiStatic(m.points, m.triangles, m.cell_id, m.cap, PARAMS)
    cycle(qs, 0.1, 5, cells=106)                      # a deformed state with ECM strain rates
    ea = np.where(m.cell_id >= 0, 0.05, 0.0)
    K = qs.body.stiffness(qs.stresses(qs.u + 0.01, ea, 3.0)[1])
    assert abs(K - K.T).max() < 1e-12 * abs(K).max()


def test_a_newton_loop_that_stalls_is_redone_by_full_newton(cell: LLPMesh) -> None:
    """A stale tangent kept too long (never refreshed) fails on a large jump of ea; the
    step is redone from the last state with a fresh tangent and lands on the same state."""
    states = []
    for ratio in (1e9, 0.3):
        qs = QuasiStatic(cell.points, cell.triangles, cell.cell_id, cell.cap, PARAMS, du_tol=1e-6,
                         refresh_ratio=ratio, max_iterations=6)
        qs.step(1.0, np.array([0.01]), np.array([0.01]))
        qs.step(1.0, np.array([0.4]), np.array([0.3]))
        states.append((qs.retries, qs.u))
    assert states[0][0] == 1 and states[1][0] == 0
    assert np.abs(states[0][1] - states[1][1]).max() < 1e-5


def test_friction_balance_leaves_no_net_force_or_torque_at_a_finite_rotation() -> None:
    """One part, straight path: after the rigid map the weighted friction of the
    gripping nodes (half of them, random weights) has no force or torque, even at a
    rotation of 0.3 rad, where a linearised torque balance would be off at O(theta²)."""
    rng = np.random.default_rng(3)
    X = rng.uniform(-40.0, 40.0, (300, 2))
    theta = 0.3
    R = np.array([[np.cos(theta), -np.sin(theta)], [np.sin(theta), np.cos(theta)]])
    u_n = rng.normal(0.0, 0.5, 600)
    u_e = (((X + u_n.reshape(-1, 2)) @ R.T) + [3.0, -1.0] + rng.normal(0.0, 0.3, (300, 2)) - X).ravel()
    w = rng.uniform(0.0, 1.0, (1, 300)) * (rng.uniform(size=(1, 300)) < 0.5)
    R_map, shift = _balance_parts(X, u_n, u_n, u_e, 0.0, np.arange(300), np.array([0.0, 1.0]), w)
    start, end = X + u_n.reshape(-1, 2), (X + u_e.reshape(-1, 2)) @ R_map.T + shift
    d, arm = end - start, end - (w[0] @ end) / w[0].sum()
    force = w[0] @ d
    torque = w[0] @ (arm[:, 0] * d[:, 1] - arm[:, 1] * d[:, 0])
    scale = w[0].sum() * np.abs(d).max()
    assert np.abs(force).max() < 1e-12 * scale
    assert abs(torque) < 1e-12 * scale * 40.0


@pytest.mark.parametrize("period", [None, 60.0])
def test_the_predictor_extrapolates_what_it_is_built_for_exactly(cell: LLPMesh, period: float | None) -> None:
    """Newton's start from the last three states: without a period it continues any quadratic in
    time exactly (a = 3); with a period T it continues any constant plus sinusoid of period T
    (a = 1 + 2 cos(2 pi dt / T)); the plain quadratic rule misses that sinusoid by dt³ omega³ A."""
    qs = QuasiStatic(cell.points, cell.triangles, cell.cell_id, cell.cap, PARAMS, period=period)
    rng = np.random.default_rng(3)
    c, A, B = (rng.standard_normal(qs.body.n_dofs) for _ in range(3))
    dt, omega = 3.75, 2 * np.pi / 60.0
    if period is None:
        state = lambda t: c + A * t + B * t**2                                      # noqa: E731
    else:
        state = lambda t: c + A * np.sin(omega * t) + B * np.cos(omega * t)         # noqa: E731
    qs.u_prev2, qs.u_prev, qs.u, qs.steps = state(0.0), state(dt), state(2 * dt), 3
    assert np.allclose(qs.predictor(dt), state(3 * dt), rtol=0, atol=1e-12)
    if period is not None:
        quadratic = 3.0 * (qs.u - qs.u_prev) + qs.u_prev2
        assert np.abs(quadratic - state(3 * dt)).max() > 1e-3


def test_a_single_precision_factor_reaches_the_same_equilibrium(cell: LLPMesh) -> None:
    """The tangent factorised in float32 only steers Newton: the residual is formed in double,
    so a cycle of the inchworm ends within Newton's tolerance of the double-precision run."""
    runs = {}
    for single in (False, True):
        qs = QuasiStatic(cell.points, cell.triangles, cell.cell_id, cell.cap, PARAMS, du_tol=1e-6,
                         single_factor=single)
        cycle(qs, 0.1, 16)
        runs[single] = qs
    assert runs[True].linear._dtype == np.float32 and runs[False].linear._dtype == np.float64
    assert np.abs(runs[True].u - runs[False].u).max() < 1e-5
    assert np.abs(runs[True].x[:, 0].mean() - runs[False].x[:, 0].mean()) < 1e-6 * 2.0


@pytest.mark.parametrize("order", range(1, 7))
def test_the_bdf_weights_differentiate_polynomials_of_their_order_exactly(order: int) -> None:
    """dE/dt = sum_j w_j E_n+1-j on uneven steps is the derivative at t_n+1 of the polynomial through
    the order + 1 states: exact for every polynomial of degree <= order, not for degree order + 1."""
    gaps = np.random.default_rng(order).uniform(0.5, 1.5, order)
    t = -np.concatenate([[0.0], np.cumsum(gaps)])           # t_n+1 = 0, t_n, t_n-1, ...
    w = bdf_weights(tuple(gaps))
    for degree in range(order + 1):
        assert w @ t**degree == pytest.approx(1.0 if degree == 1 else 0.0, abs=1e-10)
    assert abs(w @ t ** (order + 1)) > 1e-3


@pytest.mark.parametrize("order", range(1, 7))
def test_the_ecm_rate_converges_at_its_bdf_order(cell: LLPMesh, order: int) -> None:
    """Observed order of the ECM's strain rate as the solver forms it (its ring of past strains and
    of the steps' lengths): along E(t) = sin(omega t) M the rate's largest error over a cycle, once
    the history allows the full order, falls as dt^order.  (The variable-step weights are exact
    on polynomials: the test above.)"""
    M = np.array([[1.0, 0.3], [0.3, -0.5]])
    omega = 2 * np.pi / 60.0

    def error(steps: int) -> float:
        qs = QuasiStatic(cell.points, cell.triangles, cell.cell_id, cell.cap, PARAMS, ecm_order=order)
        ne = qs.body.triangles.shape[0]
        dt, worst = 60.0 / steps, 0.0
        for n in range(steps + order):
            if n >= order:
                weight, E_ref = qs.ecm_rate(dt)
                rate = weight * (np.sin(omega * (n + 1) * dt) * M - E_ref) / dt
                worst = max(worst, float(np.abs(rate - omega * np.cos(omega * (n + 1) * dt) * M).max()))
            qs._record_ecm(np.broadcast_to(np.sin(omega * (n + 1) * dt) * M, (ne, 2, 2)).copy(), dt)
            qs.steps += 1
        return worst

    errors = np.array([error(n) for n in (16, 32, 64)])
    observed = np.log2(errors[:-1] / errors[1:])
    assert np.all(np.abs(observed - order) < 0.3), observed


def test_the_cycle_prediction_continues_a_periodic_state_with_drift_exactly(cell: LLPMesh) -> None:
    """u_n+1 = u_n+1-N + (u_n - u_n-N) is exact for any T-periodic state (harmonics included) plus
    a linear drift, where the wave's extrapolation is exact for the fundamental only; with too short
    a history, or a step that does not divide the period, there is none."""
    T, N = 60.0, 10
    dt = T / N
    qs = QuasiStatic(cell.points, cell.triangles, cell.cell_id, cell.cap, PARAMS, period=T,
                     cycle_predictor=True)
    rng = np.random.default_rng(5)
    c, A, B, D = (rng.standard_normal(qs.body.n_dofs) for _ in range(4))
    w = 2 * np.pi / T
    state = lambda t: c + A * np.sin(w * t) + B * np.cos(3 * w * t) + D * t / T    # noqa: E731
    for k in range(N):
        qs._remember(state(k * dt), dt)
    assert qs.cycle_prediction(dt) is None
    qs._remember(state(N * dt), dt)
    assert np.allclose(qs.cycle_prediction(dt), state((N + 1) * dt), rtol=0, atol=1e-12)
    assert qs.cycle_prediction(7.0) is None
    qs.u_prev2, qs.u_prev, qs.u, qs.steps = state((N - 2) * dt), state((N - 1) * dt), state(N * dt), N + 1
    assert np.abs(qs.predictor(dt) - state((N + 1) * dt)).max() > 1e-2


def test_the_cycle_predictor_reaches_the_wave_predictors_equilibrium(cell: LLPMesh) -> None:
    """Only Newton's start differs: three cycles of the inchworm end within Newton's tolerance of
    each other, and on this periodic motion the last cycle's state is the start Newton takes."""
    runs = {}
    for cycle_predictor in (False, True):
        qs = QuasiStatic(cell.points, cell.triangles, cell.cell_id, cell.cap, PARAMS, du_tol=1e-6,
                         period=60.0, cycle_predictor=cycle_predictor)
        for _ in range(3):
            cycle(qs, 0.1, 10)
        runs[cycle_predictor] = qs
    assert runs[True]._prefer_cycle
    assert np.abs(runs[True].u - runs[False].u).max() < 1e-5


@pytest.mark.parametrize("tol", [None, 1e-3])
def test_a_small_correction_of_a_large_residual_on_a_reused_tangent_is_no_equilibrium(cell: LLPMesh, tol) -> None:
    """A reused tangent far stiffer than the body's now (as a soft ECM's is once it folds) makes every
    correction small: below du_tol at once, Newton ended with the residual it corrected still large.
    With ``residual_tol`` that residual is checked, the tangent refactorised and Newton goes on."""
    qs = QuasiStatic(cell.points, cell.triangles, cell.cell_id, cell.cap, PARAMS, du_tol=0.01,
                     audit_every=1, residual_tol=tol)
    qs.step(1.0, np.array([0.01]), np.array([0.01]))
    qs.linear.factorise(qs._K * 1000.0)                 # the tangent the next step reuses, 1000 times stiff
    before = qs.factorisations
    info = qs.step(1.0, np.array([0.1]), np.array([0.09]))
    if tol is None:
        assert info.iterations == 1 and info.audited > 1e-2 and qs.factorisations == before
    else:
        assert info.audited < tol and qs.factorisations == before + 1
