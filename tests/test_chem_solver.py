"""Verification of the chemistry solver: order in space and time, conservation,
bounds, the exact c4/c7 update and the FiPy frozen-solve pitfall."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from llpmodel.chem.fvmesh import fipy_mesh
from llpmodel.chem.model import VARIANTS, Coefficients, Gates
from llpmodel.chem.solver import ReactionDiffusion, _logistic_exact
from llpmodel.chem.stepping import StepControl, integrate
from llpmodel.coupling.llp.geometry import LLPLayout
from llpmodel.coupling.llp.mesh import LLPMesh, llp_mesh

WT = Coefficients(Da=10, Db=10, Sa=0.8, Ra=0.08, Pb=0.08, Rb=0.5, Pc=2e-4, Rc=2e-4, Pd=1e-4, Rd=1e-4)


def l2(mesh: LLPMesh, e: np.ndarray) -> float:
    return float(np.sqrt(np.dot(mesh.areas, e * e) / mesh.areas.sum()))


def manufactured(layout: LLPLayout, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """F* = 0.2 + 0.6 q² (1 + x/L)/2 with q = 1 - x²/L² - y²/l², and its Laplacian.

    ∇(q²) = 2q∇q vanishes on the ellipse, so F* meets the zero-flux condition.
    """
    L, l = layout.L, layout.l
    q = 1 - (x / L) ** 2 - (y / l) ** 2
    psi = (1 + x / L) / 2
    lap_phi = 2 * (4 * x**2 / L**4 + 4 * y**2 / l**4) + 2 * q * (-2 / L**2 - 2 / l**2)
    return 0.2 + 0.6 * q * q * psi, 0.6 * (psi * lap_phi - 4 * q * x / L**3)


def test_space_order_manufactured_steady_state(layout: LLPLayout) -> None:
    """Db ΔF + Pb (1 - F) - Rb F + S = 0 with S from F*; W = 1 held uniform."""
    c = Coefficients(Da=10, Db=10, Sa=0, Ra=0, Pb=0.01, Rb=0.01, Pc=2e-4, Rc=2e-4, Pd=1e-4, Rd=1e-4)
    gates = Gates(Sa="none", Ra="none", Pb="all", Rb="all")
    hs, errors = [], []
    for h in (6.0, 4.0, 3.0, 2.0, 1.5):
        mesh = llp_mesh(layout, h, resolve_cells=False)
        x, y = mesh.centroids.T
        exact, lap = manufactured(layout, x, y)
        source = -(c.Db * lap + c.Pb * (1 - exact) - c.Rb * exact)
        system = ReactionDiffusion(fipy_mesh(mesh.points, mesh.triangles), mesh.front.astype(float),
                                   c, gates, {"W": 1.0, "F": 0.5, "c4": 1.0, "c7": 1.0},
                                   source={"F": source})
        for _ in range(12):     # backward Euler at dt = 1e3 s damps the transient by 21x per step
            system.step(1e3)
        hs.append(np.sqrt(mesh.areas.mean()))
        errors.append(l2(mesh, system.state()["F"] - exact))
    order = np.polyfit(np.log(hs), np.log(errors), 1)[0]
    # measured 1.8 (unstructured meshes: pairwise ratios scatter, the fit does not)
    assert 1.5 < order < 2.5, (hs, errors)
    assert errors[-1] < 1e-3


def fixed_steps(system: ReactionDiffusion, dt: float, t_end: float) -> dict[str, np.ndarray]:
    for _ in range(int(round(t_end / dt))):
        system.step(dt)
    return system.state()


def test_time_order_is_one_on_the_wild_type(coarse_mesh: LLPMesh) -> None:
    """Self-convergence under step halving during the fast W/F onset (first 8 s)."""
    m = coarse_mesh
    fm = fipy_mesh(m.points, m.triangles)
    initial = {"W": np.where(m.front, 0.1, 0.0), "F": 0.0, "c4": 1.0, "c7": 1.0}
    results = [fixed_steps(ReactionDiffusion(fm, m.front.astype(float), WT, VARIANTS["wt"], initial),
                           dt, 8.0) for dt in (0.4, 0.2, 0.1, 0.05)]
    for s in ("W", "F"):
        d = [l2(m, results[k + 1][s] - results[k][s]) for k in range(3)]
        orders = np.log2(np.array(d[:-1]) / np.array(d[1:]))
        assert np.all(np.abs(orders - 1.0) < 0.15), (s, orders)


def test_logistic_update_is_exact() -> None:
    """c' = c (alpha - beta c): the closed form against a tight numerical integration."""
    u0 = np.array([1.0, 0.7, 0.3, 1e-3, 0.0])
    alpha = np.array([2e-4, -1e-4, 1e-4, 0.0, 1e-4])
    beta, dt = 2e-4, 5000.0
    got = _logistic_exact(u0, alpha, beta, dt)
    ref = solve_ivp(lambda t, u: u * (alpha - beta * u), (0, dt), u0, rtol=1e-12, atol=1e-15).y[:, -1]
    assert np.allclose(got, ref, rtol=1e-9, atol=1e-14)
    assert got[-1] == 0.0 and got[0] == pytest.approx(1.0, abs=1e-15)


def test_pure_diffusion_conserves_mass_and_obeys_max_principle(coarse_mesh: LLPMesh) -> None:
    m = coarse_mesh
    zero = Coefficients(Da=10, Db=10, Sa=0, Ra=0, Pb=0, Rb=0, Pc=0, Rc=0, Pd=0, Rd=0)
    x = m.centroids[:, 0]
    W0 = 0.5 + 0.5 * np.sin(x / 20.0)
    system = ReactionDiffusion(fipy_mesh(m.points, m.triangles), m.front.astype(float), zero,
                               VARIANTS["wt"], {"W": W0, "F": np.where(m.front, 1.0, 0.0),
                                                "c4": 1.0, "c7": 1.0})
    mass0 = {s: np.dot(m.areas, system.state()[s]) for s in ("W", "F")}
    spread = []
    for _ in range(30):
        system.step(20.0)
        st = system.state()
        spread.append(np.ptp(st["W"]))
        for s in ("W", "F"):
            assert abs(np.dot(m.areas, st[s]) - mass0[s]) / mass0[s] < 1e-9
            assert st[s].min() >= -1e-12 and st[s].max() <= 1 + 1e-12
    assert np.all(np.diff(spread) < 0), "diffusion must flatten W"
    assert spread[-1] < 0.5 * np.ptp(W0)


@pytest.mark.parametrize("embryo", sorted(VARIANTS))
def test_species_stay_in_unit_interval_from_random_states(coarse_mesh: LLPMesh, embryo: str) -> None:
    """Random states and steps up to 10 min: W's linearised logistic term overshoots 1 at
    long steps (tests/test_chem_properties.py), the controller rejects those steps, and
    what it keeps lies in [0, 1] but for linear-solver rounding (reported, < 1e-8)."""
    m = coarse_mesh
    rng = np.random.default_rng(7)
    initial = {s: rng.uniform(0, 1, m.n_triangles) for s in ("W", "F", "c4", "c7")}
    system = ReactionDiffusion(fipy_mesh(m.points, m.triangles), m.front.astype(float), WT,
                               VARIANTS[embryo], initial)
    tried: list[float] = []
    step = system.step
    system.step = lambda dt: tried.append(step(dt)) or tried[-1]     # record the unclipped excursions
    stats = integrate(system, 0.0, 1800.0, StepControl(dt_initial=5.0, dt_max=600.0, tolerance=1e-2))
    assert stats.bound_rejections == sum(e > 1e-8 for e in tried)
    assert stats.max_excursion == max(e for e in tried if e <= 1e-8) < 1e-8
    assert stats.accepted + stats.rejected + stats.bound_rejections == len(tried)


def test_default_fipy_tolerance_freezes_slow_dynamics_and_ours_does_not(coarse_mesh: LLPMesh) -> None:
    """docs/numerics.md: FiPy skips a solve whose old value already meets the tolerance.

    A faint W pattern relaxing by diffusion changes by ~1e-6 per step relative
    to the right-hand side; with FiPy's default tolerance (1e-5) it barely
    moves, with ours it relaxes exactly as a direct solve says.
    """
    m = coarse_mesh
    fm = fipy_mesh(m.points, m.triangles)
    zero = Coefficients(Da=10, Db=10, Sa=0, Ra=0, Pb=0, Rb=0, Pc=0, Rc=0, Pd=0, Rd=0)
    W0 = 0.5 + 1e-4 * np.cos(np.pi * m.centroids[:, 0] / 90.0)
    runs = {}
    for tol in (1e-5, 1e-10):
        system = ReactionDiffusion(fm, m.front.astype(float), zero, VARIANTS["wt"],
                                   {"W": W0, "F": 0.0, "c4": 1.0, "c7": 1.0}, linear_tolerance=tol)
        runs[tol] = fixed_steps(system, 2.0, 200.0)["W"]
    # reference: the same backward-Euler steps with a sparse direct solve of the FV matrix
    from fipy import CellVariable, DiffusionTerm, TransientTerm
    from fipy.solvers.scipy import LinearLUSolver

    ref = CellVariable(mesh=fm, value=W0)
    eq = TransientTerm() == DiffusionTerm(coeff=10.0)
    for _ in range(100):
        eq.solve(var=ref, dt=2.0, solver=LinearLUSolver(tolerance=1e-15, criterion="unscaled"))
    ref = np.asarray(ref.value)
    change = np.abs(ref - W0).max()
    assert change > 1e-6
    assert np.abs(runs[1e-10] - ref).max() < 1e-3 * change
    # the pitfall this test guards against: the default tolerance gets < 10 % of the way
    assert np.abs(runs[1e-5] - W0).max() < 0.1 * change
    assert np.abs(runs[1e-5] - ref).max() > 0.5 * change


def test_step_control_halving_the_tolerance_check(coarse_mesh: LLPMesh) -> None:
    """The default local tolerance (1e-3) against a 10x tighter one, wild type, first 3 h.

    Region means at 2 h (the polarity window) must agree to 1e-3; measured
    9e-5 at the default mesh against a 100x tighter tolerance (docs/numerics.md).
    """
    from dataclasses import replace

    from llpmodel.coupling.cases.case import load_case
    from llpmodel.coupling.run.chemrun import simulate

    from .conftest import CASES

    case = load_case(CASES / "wt.toml").with_overrides(mesh_size=4.0, hours=3.0)
    at_2h = []
    for tol in (1e-3, 1e-4):
        run = replace(case, steps=replace(case.steps, tolerance=tol))
        _, stats, means, _ = simulate(run, coarse_mesh)
        t = np.asarray(means.series["t_h"])
        k = int(np.flatnonzero(np.isclose(t, 2.0))[0])
        at_2h.append(np.array([v[k] for key, v in means.series.items() if key != "t_h"]))
    assert np.abs(at_2h[0] - at_2h[1]).max() < 1e-3
