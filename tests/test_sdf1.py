"""The fifth species S (chem/sdf1.py, Eq. D1 of docs/model.md): convergence, closed forms, mass balance, bounds."""

from __future__ import annotations

import numpy as np
import pytest
from fipy import Grid1D, Grid2D

from llpmodel.chem.sdf1 import SDF1, SDF1Coefficients

COEFFS = SDF1Coefficients(D=1.0, supply=2.8e-5, k7=2.8e-4, k4=2.8e-5)
#: a step long enough that backward Euler's one step is the steady state
STEADY = 1e12


def _observed_order(h: list[float], err: list[float]) -> np.ndarray:
    return np.diff(np.log(err)) / np.diff(np.log(h))


def _manufactured_error(n: int) -> tuple[float, float]:
    """Steady S = 1 - phi/2 on a 60 x 40 µm box (S = 1 on its boundary), phi = sin(pi x / 60) sin(pi y / 40),
    with v = (0.05, 0.01) µm/s and receptors varying in space; the largest error at the cell centres."""
    Lx, Ly = 60.0, 40.0
    mesh = Grid2D(dx=Lx / n, dy=Ly / n, nx=n, ny=n)
    x, y = (np.asarray(c) for c in mesh.cellCenters)
    kx, ky = np.pi / Lx, np.pi / Ly
    phi = np.sin(kx * x) * np.sin(ky * y)
    exact = 1.0 - 0.5 * phi
    grad = -0.5 * np.array([kx * np.cos(kx * x) * np.sin(ky * y), ky * np.sin(kx * x) * np.cos(ky * y)])
    lap = 0.5 * (kx ** 2 + ky ** 2) * phi
    c4, c7 = 0.5 * (1 + np.cos(kx * x)), 0.5 * (1 + np.sin(ky * y))
    v = np.array([0.05, 0.01])
    uptake = COEFFS.k7 * c7 + COEFFS.k4 * c4
    forcing = -COEFFS.D * lap - v @ grad - COEFFS.supply * (1 - exact) + uptake * exact
    s = SDF1(mesh, COEFFS, initial=1.0, source=forcing)
    s.expose(c4, c7, tuple(v))
    s.step(STEADY)
    return Lx / n, float(np.abs(np.asarray(s.S.value) - exact).max())


def test_manufactured_solution_converges_at_second_order_in_space() -> None:
    h, err = zip(*(_manufactured_error(n) for n in (10, 20, 40)))
    order = _observed_order(list(h), list(err))
    assert err[-1] < 2e-3
    assert np.all(order > 1.85), order


def test_backward_euler_converges_at_first_order_in_time_to_the_exact_decay() -> None:
    """Closed domain, uniform receptors: S(t) = S_inf + (S0 - S_inf) exp(-kappa t) exactly."""
    mesh = Grid2D(dx=5.0, dy=5.0, nx=4, ny=3)
    kappa = COEFFS.supply + COEFFS.k7 + COEFFS.k4
    s_inf = COEFFS.supply / kappa
    T = 3600.0
    errors, steps = [], (4, 8, 16, 32)
    for n in steps:
        s = SDF1(mesh, COEFFS, initial=1.0, held=False)
        s.expose(np.ones(mesh.numberOfCells), np.ones(mesh.numberOfCells), (0.0, 0.0))
        for _ in range(n):
            s.step(T / n)
        exact = s_inf + (1.0 - s_inf) * np.exp(-kappa * T)
        errors.append(float(np.abs(np.asarray(s.S.value) - exact).max()))
    order = _observed_order([T / n for n in steps], errors)
    assert np.all(np.abs(order - 1.0) < 0.1), order


def _strip(v: float, n: int, W: float = 400.0) -> tuple[np.ndarray, np.ndarray]:
    """The steady S on a strip [0, W] held at 1 at both ends, uniform c4 = c7 = 1, and its closed form."""
    mesh = Grid1D(dx=W / n, nx=n)
    s = SDF1(mesh, COEFFS, initial=1.0)
    s.expose(np.ones(n), np.ones(n), (v,))
    s.step(STEADY)
    kappa = COEFFS.supply + COEFFS.k7 + COEFFS.k4
    s_inf = COEFFS.supply / kappa
    # D S'' + v S' - kappa S + supply = 0: S = S_inf + A exp(r1 x) + B exp(r2 x), S(0) = S(W) = 1
    disc = np.sqrt(v * v + 4.0 * COEFFS.D * kappa)
    r1, r2 = (-v + disc) / (2 * COEFFS.D), (-v - disc) / (2 * COEFFS.D)
    x = np.asarray(mesh.cellCenters[0])
    # in terms of exp(r1 (x - W)) and exp(r2 x), which stay bounded
    M = np.array([[np.exp(-r1 * W), 1.0], [1.0, np.exp(r2 * W)]])
    a, b = np.linalg.solve(M, np.full(2, 1.0 - s_inf))
    exact = s_inf + a * np.exp(r1 * (x - W)) + b * np.exp(r2 * x)
    return np.asarray(s.S.value), exact


@pytest.mark.parametrize("v", [0.0, 0.03, -0.03])
def test_the_steady_strip_matches_its_closed_form_within_the_mesh_error(v: float) -> None:
    """v = 0: S_inf + (1 - S_inf) cosh((x - W/2) / lambda) / cosh(W / 2 lambda), lambda the decay length;
    with v the two exponentials of D r^2 + v r - kappa = 0, steeper downstream (the stripe moves at -v)."""
    errors = []
    for n in (100, 200, 400):
        S, exact = _strip(v, n)
        errors.append(float(np.abs(S - exact).max()))
    assert errors[-1] < 1e-4
    assert np.all(_observed_order([4.0, 2.0, 1.0], errors) > 1.8), errors
    lam = COEFFS.decay_length(1.0, 1.0)
    assert lam == pytest.approx(np.sqrt(1.0 / 3.36e-4))


def test_the_gradient_runs_downstream_of_the_llp_in_its_frame() -> None:
    """With the LLP moving at +v, the stripe comes in at +x: S is higher at the front of a sink than behind it."""
    S, _ = _strip(0.03, 400)
    assert S[300] > S[100] + 0.05


def _random_problem(held, seed: int = 3) -> tuple[SDF1, Grid2D]:
    rng = np.random.default_rng(seed)
    mesh = Grid2D(dx=3.0, dy=3.0, nx=30, ny=12)
    if held == "ends":              # a stripe: its ends held, its long edges closed
        held = np.asarray(mesh.facesLeft | mesh.facesRight, bool)
    s = SDF1(mesh, COEFFS, initial=rng.uniform(0.0, 1.0, mesh.numberOfCells), held=held)
    s.expose(rng.uniform(0, 1, mesh.numberOfCells), rng.uniform(0, 1, mesh.numberOfCells), (0.04, -0.01))
    return s, mesh


@pytest.mark.parametrize("held", [False, True, "ends"])
def test_mass_balance_closes_to_solver_tolerance(held) -> None:
    """d/dt of the integral of S = supply - uptake + boundary inflow, each at the new S (backward Euler);
    closed (zero flux) the inflow is 0 and the transport conserves S exactly."""
    s, _ = _random_problem(held)
    dt = 300.0
    for _ in range(5):
        before = s.mass()
        s.step(dt)
        r = s.rates()
        change = (s.mass() - before) / dt
        scale = max(abs(r["supply"]), abs(r["uptake"]), abs(r["inflow"]))
        assert change == pytest.approx(r["supply"] - r["uptake"] + r["inflow"], abs=1e-10 * scale)
        if held is False:
            assert abs(r["inflow"]) < 1e-12 * scale
        else:
            assert r["inflow"] > 0.01 * scale


def test_s_stays_in_the_unit_interval_for_any_step_and_peclet_number() -> None:
    rng = np.random.default_rng(11)
    mesh = Grid2D(dx=2.0, dy=2.0, nx=40, ny=10)
    strong = SDF1Coefficients(D=0.1, supply=1e-3, k7=1.0, k4=0.3)
    s = SDF1(mesh, strong, initial=rng.uniform(0.0, 1.0, mesh.numberOfCells))
    for dt in (1.0, 60.0, 1e4, 1e8):
        # cell Péclet number v h / D up to 100
        s.expose(rng.uniform(0, 1, mesh.numberOfCells), rng.uniform(0, 1, mesh.numberOfCells),
                 tuple(rng.uniform(-5.0, 5.0, 2)))
        assert s.step(dt) == 0.0
        S = np.asarray(s.S.value)
        assert S.min() >= 0.0 and S.max() <= 1.0


@pytest.mark.parametrize("bad", [{"D": 0.0}, {"supply": -1e-5}, {"k7": float("nan")}, {"k4": float("inf")}])
def test_bad_coefficients_are_refused(bad: dict[str, float]) -> None:
    values = {"D": 1.0, "supply": 1e-5, "k7": 1e-4, "k4": 1e-5} | bad
    with pytest.raises(ValueError, match="SDF-1 coefficient"):
        SDF1Coefficients(**values)


def test_initial_s_outside_the_unit_interval_is_refused() -> None:
    with pytest.raises(ValueError, match=r"initial S must lie in \[0, 1\]"):
        SDF1(Grid2D(nx=3, ny=3), COEFFS, initial=1.5)


def test_the_decay_length_weighs_each_receptor_by_its_own_rate() -> None:
    c = SDF1Coefficients(D=2.0, supply=1e-5, k7=3e-4, k4=5e-5)
    assert c.decay_length(c4=0.5, c7=2.0) == pytest.approx(np.sqrt(2.0 / (1e-5 + 3e-4 * 2.0 + 5e-5 * 0.5)),
                                                           rel=1e-15)


def test_s_starts_at_the_free_level_unless_told_and_may_start_at_zero() -> None:
    mesh = Grid2D(nx=4, ny=3)
    assert np.all(np.asarray(SDF1(mesh, COEFFS).S.value) == 1.0)
    # a stripe that makes no Cxcl12a (cxcl12a loss): S = 0 from the start, held at 0
    none = SDF1(mesh, COEFFS, initial=0.0, level=0.0)
    assert np.all(np.asarray(none.S.value) == 0.0)


def test_before_the_first_velocity_s_is_not_carried() -> None:
    """Until :meth:`SDF1.expose` gives v, S diffuses and decays at the supply rate but does not move."""
    mesh = Grid2D(dx=3.0, dy=3.0, nx=20, ny=6)
    S0 = np.random.default_rng(5).uniform(0.0, 1.0, mesh.numberOfCells)
    fresh, still = SDF1(mesh, COEFFS, initial=S0), SDF1(mesh, COEFFS, initial=S0)
    still.expose(np.zeros(mesh.numberOfCells), np.zeros(mesh.numberOfCells), (0.0, 0.0))
    fresh.step(600.0)
    still.step(600.0)
    assert np.array_equal(np.asarray(fresh.S.value), np.asarray(still.S.value))


@pytest.mark.parametrize(("S", "excursion"), [(1.5, 0.5), (-0.25, 0.25), (1.0, 0.0), (0.0, 0.0)])
def test_the_excursion_is_how_far_s_left_the_unit_interval(S: float, excursion: float) -> None:
    s = SDF1(Grid2D(nx=3, ny=3), COEFFS, initial=0.5)
    values = np.full(9, 0.5)
    values[4] = S
    s.set_state({"S": values})
    assert s.excursion() == excursion


@pytest.mark.filterwarnings("ignore:msg=SCIPY_MAXIT")
def test_a_linear_solve_of_s_that_fails_is_reported_for_the_controller() -> None:
    """A solve that does not converge raises LinearSolveFailed (the step controller shortens the step)."""
    from fipy.solvers.scipy import LinearGMRESSolver

    from llpmodel.chem.solver import LinearSolveFailed

    mesh = Grid2D(dx=1.0, dy=1.0, nx=30, ny=30)
    s = SDF1(mesh, SDF1Coefficients(D=100.0, supply=1e-5, k7=1e-4, k4=1e-5),
             initial=np.random.default_rng(2).uniform(0.0, 1.0, mesh.numberOfCells))
    s.solver = LinearGMRESSolver(tolerance=1e-14, criterion="RHS", iterations=1)
    with pytest.raises(LinearSolveFailed, match=r"S: \w+ after 1 iterations, residual"):
        s.step(100.0)


def test_the_coefficients_cannot_change_once_checked() -> None:
    from dataclasses import FrozenInstanceError

    with pytest.raises(FrozenInstanceError):
        COEFFS.k7 = -1.0
