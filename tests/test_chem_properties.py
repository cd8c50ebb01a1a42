"""Laws of the chemistry's update that must hold for every state and step (hypothesis):
species stay in [0, 1] without clipping, diffusion moves mass without making or losing
any, the F equation balances its reactions exactly, and the c4/c7 update is the exact
logistic solution."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from llpmodel.chem.fvmesh import fipy_mesh
from llpmodel.chem.model import VARIANTS, Coefficients
from llpmodel.chem.solver import ReactionDiffusion, _logistic_exact
from llpmodel.coupling.llp.mesh import single_cell_mesh

MESH = single_cell_mesh(5.0, 2.0, 2.0, 2.0)
N = MESH.n_triangles
FV = fipy_mesh(MESH.points, MESH.triangles)
WT = Coefficients(Da=10, Db=10, Sa=0.8, Ra=0.08, Pb=0.08, Rb=0.5, Pc=2e-4, Rc=2e-4, Pd=1e-4, Rd=1e-4)
PROPERTY = settings(max_examples=25, deadline=None)
unit = arrays(float, N, elements=st.floats(0.0, 1.0))
front = arrays(bool, N)
log_dt = st.floats(-2.0, 4.0)
#: a balance to 1e-9 of the mass needs the mass's products to stay normal floats: hypothesis found
#: F = 2.2e-308 everywhere (the smallest normal double), whose solve's 1e-12 of the right-hand side
#: underflows and returns F = 0; such a field is zero for every purpose of the model
massive = arrays(float, N, elements=st.one_of(st.just(0.0), st.floats(1e-100, 1.0)))


def system(state, h_front, coefficients=WT, variant="wt") -> ReactionDiffusion:
    return ReactionDiffusion(FV, h_front.astype(float), coefficients, VARIANTS[variant],
                             dict(zip(("W", "F", "c4", "c7"), state)))


@PROPERTY
@given(unit, unit, unit, unit, front, log_dt, st.sampled_from(sorted(VARIANTS)))
def test_one_step_keeps_the_species_bounded(W, F, c4, c7, h, log10_dt, variant) -> None:
    """No species goes negative and F, c4, c7 stay <= 1 for any step (M-matrix, F's split
    P <= L, exact logistic); W stays <= 1 for Sa dt <= 1.  Its Newton-linearised logistic
    term overshoots 1 for longer steps: W_new - 1 has the sign of (1 - W)(Sa dt (1 - W) - 1)
    without diffusion, and such steps are left to the step controller to reject."""
    dt = 10.0 ** log10_dt
    s = system((W, F, c4, c7), h, variant=variant)
    s.step(dt)
    new = s.state()
    assert min(v.min() for v in new.values()) >= -1e-12
    assert max(new[k].max() for k in ("F", "c4", "c7")) <= 1 + 1e-12
    if WT.Sa * dt <= 1.0:
        assert new["W"].max() <= 1 + 1e-12


def test_long_steps_overshoot_w_as_derived() -> None:
    """W = 0.9 uniform, no W loss, Sa dt = 80: W_new = (0.9 + 80 * 0.81) / (1 + 80 * 0.8) = 1.0108."""
    s = system((np.full(N, 0.9), np.zeros(N), np.ones(N), np.ones(N)), np.ones(N, bool))
    assert s.step(100.0) == pytest.approx((0.9 + 80 * 0.81) / (1 + 80 * 0.8) - 1, rel=1e-9)


@PROPERTY
@given(unit, unit, front, log_dt, st.floats(0.1, 100.0))
def test_diffusion_conserves_mass(W, F, h, log10_dt, D) -> None:
    none = Coefficients(Da=D, Db=2 * D, Sa=0, Ra=0, Pb=0, Rb=0, Pc=0, Rc=0, Pd=0, Rd=0)
    s = system((W, F, 1.0, 1.0), h, none)
    s.step(10.0 ** log10_dt)
    new = s.state()
    for name, old in (("W", W), ("F", F)):
        assert abs(MESH.areas @ new[name] - MESH.areas @ old) < 1e-9 * max(1.0, MESH.areas @ old)


@PROPERTY
@given(unit, massive, front, log_dt, st.sampled_from(sorted(VARIANTS)))
def test_fgf_mass_changes_by_its_reactions_only(W, F, h, log10_dt, variant) -> None:
    """Eq. 2 is linear in F: backward Euler gives exactly
    sum A (F_new - F) = dt sum A (Pb g W (1 - F_new) - Rb g F_new W), W the new W."""
    dt = 10.0 ** log10_dt
    s = system((W, F, 1.0, 1.0), h, variant=variant)
    s.step(dt)
    new = s.state()
    gate = {"front": h, "rear": ~h, "all": np.ones(N, bool), "none": np.zeros(N, bool)}
    g = VARIANTS[variant]
    made = WT.Pb * gate[g.Pb] * new["W"] * (1 - new["F"])
    lost = WT.Rb * gate[g.Rb] * new["F"] * new["W"]
    change = MESH.areas @ (new["F"] - F)
    # the linear solve is exact to 1e-12 of its right-hand side, F / dt + production
    scale = MESH.areas @ (F + new["F"]) + dt * (MESH.areas @ (made + lost))
    assert abs(change - dt * (MESH.areas @ (made - lost))) <= 1e-9 * scale


@PROPERTY
@given(arrays(float, 8, elements=st.floats(1e-6, 1.0)), arrays(float, 8, elements=st.floats(-1.0, 1.0)),
       st.floats(1e-4, 1e-3), st.floats(1.0, 1e5))
def test_cxcr_update_is_the_exact_logistic_solution(u0, frac, beta, dt) -> None:
    """u' = u (alpha - beta u): u(t) = alpha u0 e^(alpha t) / (alpha + beta u0 (e^(alpha t) - 1)),
    and with alpha <= beta (Eqs 3-4: alpha = P - R F, F >= 0) u stays in [0, 1]."""
    alpha = frac * beta
    got = _logistic_exact(u0, alpha, beta, dt)
    growth = np.exp(alpha * dt)
    with np.errstate(invalid="ignore", divide="ignore"):
        closed = np.where(np.abs(alpha * dt) < 1e-9, u0 / (1 + beta * u0 * dt),
                          alpha * u0 * growth / (alpha + beta * u0 * (growth - 1)))
    assert np.allclose(got, closed, rtol=1e-7, atol=1e-300)
    assert np.all((got >= 0) & (got <= 1))
