"""Each reaction term of Eqs 1-4 and of the mutants (Eqs 15-26), checked in seconds.

Two triangles with no diffusion (Da = Db = 0): one in the front, one in the
rear.  After a step of 1e-5 s, (u_new - u) / dt is the right-hand side to
O(dt); the expected rates are evaluated here by hand from the paper's
equations at a fixed state, with coefficients that all differ, so a term
with a wrong coefficient, sign, species or gate changes a rate by far more
than the tolerance.  The Table 2 columns are also read from the shipped
case files and compared with the printed SI values converted by hand.
"""

from __future__ import annotations

import numpy as np
import pytest

from llpmodel.chem.fvmesh import fipy_mesh
from llpmodel.chem.model import SPECIES, VARIANTS, Coefficients, Gates
from llpmodel.chem.solver import ReactionDiffusion
from llpmodel.coupling.cases.case import load_case

from .conftest import CASES

C = Coefficients(Da=0.0, Db=0.0, Sa=0.8, Ra=0.08, Pb=0.05, Rb=0.5, Pc=3e-4, Rc=2e-4, Pd=1.5e-4, Rd=1e-4)
W, F, C4, C7 = 0.3, 0.6, 0.7, 0.4

# the terms at (W, F, c4, c7) = (0.3, 0.6, 0.7, 0.4), by hand
SA = 0.8 * 0.3 * (1 - 0.3)        # Sa W (1 - W)  = 0.168
RA = 0.08 * 0.3 * 0.6             # Ra W F        = 0.0144
PB = 0.05 * 0.3 * (1 - 0.6)       # Pb W (1 - F)  = 0.006
RB = 0.5 * 0.6 * 0.3              # Rb F W        = 0.09
DC4 = 3e-4 * 0.7 * 0.3 - 2e-4 * 0.7 * 0.6    # Pc c4 (1 - c4) - Rc c4 F = -2.1e-5 (Eq. 3)
DC7 = 1.5e-4 * 0.4 * 0.6 - 1e-4 * 0.4 * 0.3  # Pd c7 (1 - c7) - Rd c7 W = +2.4e-5 (Eq. 4)

#: (dW/dt, dF/dt) in the front and in the rear, term by term from the equations
EXPECTED = {
    "wt": {"front": (SA, PB - RB), "rear": (-RA, PB)},                 # Eqs 1-2
    "apc": {"front": (SA - RA, PB - RB), "rear": (SA - RA, PB - RB)},  # Eqs 15-16: no indicators
    "su5402": {"front": (SA, -RB), "rear": (-RA, 0.0)},                # Eqs 19-20: no FGF production
    "dkk1": {"front": (SA - RA, PB - RB), "rear": (-RA, PB)},          # Eqs 23-24: Ra W F everywhere
    "dkk1_rear": {"front": (SA, PB - RB), "rear": (-RA, PB)},          # ledger C3: wt equations
}

# two counter-clockwise triangles of the unit square; triangle 0 is the front
POINTS = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
TRIANGLES = np.array([[0, 1, 2], [0, 2, 3]])
H_FRONT = np.array([1.0, 0.0])


def rates(variant: str, dt: float = 1e-5) -> dict[str, np.ndarray]:
    system = ReactionDiffusion(fipy_mesh(POINTS, TRIANGLES), H_FRONT, C, VARIANTS[variant],
                               {"W": W, "F": F, "c4": C4, "c7": C7})
    before = system.state()
    system.step(dt)
    after = system.state()
    return {s: (after[s] - before[s]) / dt for s in before}


def test_the_expectations_cover_every_variant() -> None:
    assert set(EXPECTED) == set(VARIANTS)


@pytest.mark.parametrize("variant", sorted(EXPECTED))
def test_reaction_rates_match_the_equations_term_by_term(variant: str) -> None:
    got = rates(variant)
    for k, region in enumerate(("front", "rear")):
        dW, dF = EXPECTED[variant][region]
        assert got["W"][k] == pytest.approx(dW, rel=1e-3, abs=1e-7), (region, "W")
        assert got["F"][k] == pytest.approx(dF, rel=1e-3, abs=1e-7), (region, "F")
        # Eqs 3-4 are the same in every variant and in both regions
        assert got["c4"][k] == pytest.approx(DC4, rel=1e-3), (region, "c4")
        assert got["c7"][k] == pytest.approx(DC7, rel=1e-3), (region, "c7")


def test_rates_are_first_order_accurate_in_the_step() -> None:
    """Halving dt halves the distance from the hand-evaluated rate (backward Euler)."""
    gaps = [abs(rates("wt", dt)["F"][0] - (PB - RB)) for dt in (0.02, 0.01)]
    assert gaps[0] / gaps[1] == pytest.approx(2.0, rel=0.05)


def test_diffusion_exchanges_mass_between_neighbours_at_the_fv_flux() -> None:
    """Two triangles sharing the diagonal: the two-point flux is D |e| / d (W0 - W1).

    The shared edge has length sqrt(2); the centroids (2/3, 1/3) and (1/3, 2/3)
    are sqrt(2)/3 apart, so the flux per unit W difference is 3 D; each
    triangle has area 1/2, so dW0/dt = -6 D (W0 - W1).
    """
    zero = Coefficients(Da=2.0, Db=5.0, Sa=0, Ra=0, Pb=0, Rb=0, Pc=0, Rc=0, Pd=0, Rd=0)
    system = ReactionDiffusion(fipy_mesh(POINTS, TRIANGLES), H_FRONT, zero, VARIANTS["wt"],
                               {"W": np.array([0.9, 0.1]), "F": np.array([0.2, 0.6]), "c4": 1.0, "c7": 1.0})
    dt = 1e-6
    system.step(dt)
    s = system.state()
    assert (s["W"][0] - 0.9) / dt == pytest.approx(-6 * 2.0 * 0.8, rel=1e-4)
    assert (s["F"][0] - 0.2) / dt == pytest.approx(-6 * 5.0 * -0.4, rel=1e-4)


TABLE_2 = {   # printed SI values, converted by hand: 1e-11 m²/s = 10 µm²/s, rates in 1/s
    "wt": dict(Da=10.0, Db=10.0, Sa=0.8, Ra=0.08, Pb=0.08, Rb=0.5, Pc=2e-4, Rc=2e-4, Pd=1e-4, Rd=1e-4),
    "apc": dict(Da=10.0, Db=10.0, Sa=0.8, Ra=0.08, Pb=0.08, Rb=5e-3, Pc=2e-4, Rc=2e-5, Pd=1e-4, Rd=1e-4),
    "su5402": dict(Da=10.0, Db=10.0, Sa=0.8, Ra=0.08, Pb=0.08, Rb=0.5, Pc=2e-4, Rc=2e-4, Pd=1e-4, Rd=1e-4),
    "dkk1": dict(Da=10.0, Db=10.0, Sa=1e-3, Ra=0.08, Pb=0.08, Rb=0.5, Pc=2e-4, Rc=2e-4, Pd=1e-4, Rd=1e-4),
}


@pytest.mark.parametrize("embryo", sorted(TABLE_2))
def test_case_files_carry_table_2(embryo: str) -> None:
    case = load_case(CASES / f"{embryo}.toml")
    assert case.embryo == embryo
    for name, value in TABLE_2[embryo].items():
        assert getattr(case.coefficients, name) == pytest.approx(value, rel=1e-12), name
    g = case.geometry
    assert (g.L, g.l, g.rc, g.lf, g.lr, g.front_rows) == (90.0, 30.0, 5.0, 2.0, 2.0, 5)


def test_coefficients_and_gates_refuse_what_is_not_a_rate_or_a_region() -> None:
    import dataclasses

    good = dict(Da=10.0, Db=10.0, Sa=0.8, Ra=0.08, Pb=0.08, Rb=0.5, Pc=2e-4, Rc=2e-4, Pd=1e-4, Rd=1e-4)
    for bad in (-1e-9, float("nan"), float("inf"), "0.8", None):
        with pytest.raises(ValueError, match="coefficient Sa must be a finite number >= 0"):
            Coefficients(**{**good, "Sa": bad})
    assert Coefficients(**{**good, "Rb": 0.0, "Pb": 0}).Rb == 0.0          # a term switched off
    with pytest.raises(dataclasses.FrozenInstanceError):
        C.Sa = 1.0  # type: ignore[misc]
    with pytest.raises(ValueError, match="gate Rb must be one of"):
        Gates(Sa="front", Ra="rear", Pb="all", Rb="bow")  # type: ignore[arg-type]
    with pytest.raises(dataclasses.FrozenInstanceError):
        VARIANTS["wt"].Sa = "all"  # type: ignore[misc]
    assert SPECIES == ("W", "F", "c4", "c7")


def test_a_source_acts_on_w_and_f_only() -> None:
    with pytest.raises(ValueError, match=r"a source may act on W and F only, not on \['c4'\]"):
        ReactionDiffusion(fipy_mesh(POINTS, TRIANGLES), H_FRONT, C, VARIANTS["wt"],
                          {"W": W, "F": F, "c4": C4, "c7": C7}, source={"c4": np.ones(2), "W": np.ones(2)})
    # a source adds its rate to the equation: 0.01 1/s on W in the rear
    system = ReactionDiffusion(fipy_mesh(POINTS, TRIANGLES), H_FRONT, C, VARIANTS["wt"],
                               {"W": W, "F": F, "c4": C4, "c7": C7}, source={"W": np.array([0.0, 0.01])})
    system.step(1e-5)
    assert (system.state()["W"][1] - W) / 1e-5 == pytest.approx(-RA + 0.01, rel=1e-3)


@pytest.mark.parametrize("bad", [1.5, -0.1, float("nan")])
def test_initial_values_outside_the_unit_interval_are_refused(bad: float) -> None:
    with pytest.raises(ValueError, match="initial c7 must lie in"):
        ReactionDiffusion(fipy_mesh(POINTS, TRIANGLES), H_FRONT, C, VARIANTS["wt"],
                          {"W": W, "F": F, "c4": C4, "c7": np.array([0.5, bad])})


@pytest.mark.filterwarnings("ignore:msg=SCIPY_MAXIT")     # FiPy warns, then we raise
def test_a_linear_solve_that_cannot_reach_its_tolerance_is_reported() -> None:
    """A PCG solve capped at one iteration cannot meet 1e-14 on a diffusion problem: the step
    raises LinearSolveFailed naming the species (the controller then shortens the step)."""
    from fipy.solvers.scipy import LinearPCGSolver

    from llpmodel.chem.solver import LinearSolveFailed
    from llpmodel.coupling.llp.mesh import single_cell_mesh

    fast = Coefficients(Da=1e4, Db=1e4, Sa=0, Ra=0, Pb=0, Rb=0, Pc=0, Rc=0, Pd=0, Rd=0)
    m = single_cell_mesh(5.0, 2.0, 2.0, 1.0)
    rng = np.random.default_rng(1)
    system = ReactionDiffusion(fipy_mesh(m.points, m.triangles), np.ones(m.n_triangles), fast, VARIANTS["wt"],
                               {"W": rng.uniform(0, 1, m.n_triangles), "F": 0.5, "c4": 1.0, "c7": 1.0})
    system.solver = LinearPCGSolver(tolerance=1e-14, criterion="RHS", iterations=1)
    with pytest.raises(LinearSolveFailed, match=r"W: \w+ after 1 iterations, residual"):
        system.step(10.0)
