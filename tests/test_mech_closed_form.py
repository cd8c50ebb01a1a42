"""Mechanics against numbers worked out by hand from the case file's E and nu.

The other mechanics tests compare stresses with the constants the code
derives itself (Elastic.mu, .lam, .bulk), so a wrong conversion from Young's
modulus and Poisson's ratio would pass them.  Here every expected value is a
literal computed by hand from Table 1 (E_se = 1e4 Pa, nu_se = 0.3;
E_fe = 100 Pa, nu_fe = 0.4; mu_fv = mu_ECM = 3e5 Pa s), plane strain:

    solid: mu = E / (2 (1 + nu)) = 3.846153846 kPa, lambda = E nu / ((1 + nu)(1 - 2 nu))
           = 5.769230769 kPa, lambda + 2 mu = 13.46153846 kPa;
    fluid: G = 0.1 / 2.8 = 0.03571428571 kPa, K = 0.1 / (3 * 0.2) = 0.1666666667 kPa,
           K + 4 G / 3 = 0.2142857143 kPa, K - 2 G / 3 = 0.1428571429 kPa.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from llpmodel.coupling.cases.mechcase import load_mech_case
from llpmodel.mech.material import Elastic, cauchy, maxwell_update, neo_hookean

from .conftest import CASES
from .test_mech_body import body_loop

EPS = 1e-6          # small strain: the closed forms below hold to O(EPS)
CASE = load_mech_case(CASES / "mech" / "coordinated.toml")


def uniaxial(eps: float = EPS) -> np.ndarray:
    return np.array([[[1.0 + eps, 0.0], [0.0, 1.0]]])


def shear(gamma: float = EPS) -> np.ndarray:
    return np.array([[[1.0, gamma], [0.0, 1.0]]])


def test_table_1_is_read_in_internal_units() -> None:
    p = CASE.params
    assert (p.solid.E, p.solid.nu) == (10.0, 0.3)            # 1e4 Pa
    assert (p.fluid.E, p.fluid.nu) == (0.1, 0.4)             # 100 Pa
    assert p.mu_fv == pytest.approx(300.0) and p.mu_ecm == pytest.approx(300.0)   # 3e5 Pa s in kPa s
    assert p.mu_front == pytest.approx(1e-7) and p.mu_rear == pytest.approx(1e-7)  # 1e8 Pa s/m² in kPa s/µm²
    assert CASE.activation.strain_c == pytest.approx(0.2)    # 2 µm over the 10 µm cell


def test_elastic_constants_by_hand() -> None:
    s, f = CASE.params.solid, CASE.params.fluid
    assert s.mu == pytest.approx(3.846153846, rel=1e-9)
    assert s.lam == pytest.approx(5.769230769, rel=1e-9)
    assert s.bulk == pytest.approx(8.333333333, rel=1e-9)    # 3D bulk modulus E / (3 (1 - 2 nu))
    assert f.mu == pytest.approx(0.03571428571, rel=1e-9)
    assert f.bulk == pytest.approx(0.1666666667, rel=1e-9)


def test_solid_uniaxial_strain_and_simple_shear() -> None:
    sigma = cauchy(uniaxial(), neo_hookean(uniaxial(), CASE.params.solid)[0])[0]
    assert sigma[0, 0] == pytest.approx(13.46153846 * EPS, rel=1e-5)    # (lambda + 2 mu) eps
    assert sigma[1, 1] == pytest.approx(5.769230769 * EPS, rel=1e-5)    # lambda eps
    sigma = cauchy(shear(), neo_hookean(shear(), CASE.params.solid)[0])[0]
    assert sigma[0, 1] == pytest.approx(3.846153846 * EPS, rel=1e-5)    # mu gamma
    assert sigma[1, 0] == pytest.approx(sigma[0, 1], rel=1e-12)
    assert abs(sigma[0, 0]) < 1e-3 * sigma[0, 1]


def test_fluid_branch_instantaneous_and_relaxed_responses() -> None:
    f, mu_v = CASE.params.fluid, CASE.params.mu_fv
    I3 = np.eye(3)[None]
    # dt = 0: no flow, the Hencky law is small-strain Hooke in G and K
    s = cauchy(uniaxial(), maxwell_update(uniaxial(), I3, 0.0, f, mu_v)[0])[0]
    assert s[0, 0] == pytest.approx(0.2142857143 * EPS, rel=1e-5)
    assert s[1, 1] == pytest.approx(0.1428571429 * EPS, rel=1e-5)
    s = cauchy(shear(), maxwell_update(shear(), I3, 0.0, f, mu_v)[0])[0]
    assert s[0, 1] == pytest.approx(0.03571428571 * EPS, rel=1e-5)
    # one step of 300 s: the deviator is scaled by 1 / (1 + 2 G dt / mu_fv) = 1 / (1 + 0.0714285714)
    s = cauchy(shear(), maxwell_update(shear(), I3, 300.0, f, mu_v)[0])[0]
    assert s[0, 1] == pytest.approx(0.03571428571 * EPS / 1.0714285714, rel=1e-5)
    # a step of 3e12 s relaxes the deviator: only the pressure K tr(eps) is left
    s = cauchy(uniaxial(), maxwell_update(uniaxial(), I3, 3e12, f, mu_v)[0])[0]
    assert s[0, 0] == pytest.approx(0.1666666667 * EPS, rel=1e-5)
    assert s[1, 1] == pytest.approx(0.1666666667 * EPS, rel=1e-5)


def one_triangle(F: np.ndarray, cell: bool, dt: float, rate_weight: float = 1.0, params=CASE.params):
    """Cauchy stress of one cell or ECM triangle from rest, through the body loop."""
    P, _, inverted = body_loop(F, np.array([0 if cell else -1]), params, dt, rate_weight, tangent=True)
    assert inverted == 0
    return cauchy(F, P)[0]


def test_the_body_loop_uses_each_branch_with_its_own_constants() -> None:
    # a cell triangle over 1 ns (no flow yet): solid and fluid Hooke in parallel
    s = one_triangle(uniaxial(), True, 1e-9)
    assert s[0, 0] == pytest.approx((13.46153846 + 0.2142857143) * EPS, rel=1e-5)
    assert s[1, 1] == pytest.approx((5.769230769 + 0.1428571429) * EPS, rel=1e-5)
    # an ECM triangle with no viscosity: E_ECM = 1 kPa, nu = 0.3 -> lambda + 2 mu = 1.346153846 kPa
    s = one_triangle(uniaxial(), False, 3.0, params=replace(CASE.params, mu_ecm=0.0))
    assert s[0, 0] == pytest.approx(1.346153846 * EPS, rel=1e-5)
    # ECM viscosity (Kelvin-Voigt, S = 2 mu_ECM dE/dt) from rest over dt = 3 s:
    # 2 * 300 / 3 = 200 kPa per unit strain on top of the spring; BDF2's weight 1.5 scales it
    s = one_triangle(uniaxial(), False, 3.0)
    assert s[0, 0] == pytest.approx((1.346153846 + 200.0) * EPS, rel=1e-5)
    s = one_triangle(shear(), False, 3.0, rate_weight=1.5)
    assert s[0, 1] == pytest.approx((0.3846153846 + 150.0) * EPS, rel=1e-5)   # mu_ECM = 1 / 2.6


def test_elastic_constants_are_refused_outside_their_physical_range() -> None:
    """E > 0 and -1 < nu < 1/2 (K and lambda blow up at 1/2, mu at -1); frozen once made."""
    import dataclasses

    for E, nu in ((0.0, 0.3), (-1.0, 0.3), (10.0, 0.5), (10.0, -1.0), (10.0, 0.7)):
        with pytest.raises(ValueError, match="need E > 0"):
            Elastic(E, nu)
    for E, nu in ((1e-12, 0.3), (10.0, 0.4999), (10.0, -0.999), (10.0, 0.0)):
        assert Elastic(E, nu).E == E
    with pytest.raises(dataclasses.FrozenInstanceError):
        CASE.params.solid.E = 1.0  # type: ignore[misc]


def test_plane_stress_reading_gives_the_case_files_young_modulus_in_uniaxial_stress(tmp_path: Path) -> None:
    """Ledger M2: under plane = "stress" the plane-strain law gets the same shear modulus and
    lambda* = 2 lambda mu / (lambda + 2 mu); uniaxial in-plane stress (sigma_yy = 0) then has the
    stiffness 4 mu (lambda* + mu) / (lambda* + 2 mu), which must be the case file's E, by hand:
    E_se = 10 kPa, nu = 0.3: mu = 3.84615, lambda* = 3.29670, stiffness 10.000."""
    text = (CASES / "mech" / "coordinated.toml").read_text()
    assert 'plane = "strain"' in text
    (tmp_path / "stress.toml").write_text(text.replace('plane = "strain"', 'plane = "stress"'))
    strain, stress = load_mech_case(CASES / "mech" / "coordinated.toml"), load_mech_case(tmp_path / "stress.toml")
    assert strain.plane == "strain" and stress.plane == "stress"
    s = stress.params.solid
    assert s.mu == pytest.approx(10.0 / 2.6, rel=1e-12) and s.lam == pytest.approx(3.2967033, rel=1e-6)
    assert 4 * s.mu * (s.lam + s.mu) / (s.lam + 2 * s.mu) == pytest.approx(10.0, rel=1e-12)
    assert (strain.params.solid.E, strain.params.solid.nu) == (10.0, 0.3)
    for branch in ("fluid", "ecm"):
        a, b = getattr(strain.params, branch), getattr(stress.params, branch)
        assert b.mu == pytest.approx(a.mu, rel=1e-12) and b.lam == pytest.approx(2 * a.lam * a.mu / (a.lam + 2 * a.mu))
