"""Adhesion with unequal frontal and rear parameters (Eqs 6, 12), and the output stress
of a rotated state.

Every fixture and case has mu_f = mu_r and lf = lr, so a swap of either pair
is invisible there.  Here they differ, and the expectations are closed forms:
a disc cap beyond the chord at distance d from the centre (half-angle
a = acos(d / rc)) has area rc² (a - sin a cos a) and its centroid lies
(2/3) rc³ sin³a / area from the centre.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from llpmodel.coupling.llp.geometry import LLPLayout
from llpmodel.coupling.cases.mechcase import load_mech_case
from llpmodel.coupling.llp.mesh import LLPMesh, llp_mesh, single_cell_mesh
from llpmodel.mech.material import Elastic, cauchy, neo_hookean, solid_stress
from llpmodel.mech.quasistatic import QuasiStatic

from .conftest import CASES
from .test_mech_quasistatic import PARAMS, cycle

RC, LF, LR = 5.0, 1.0, 3.0


def cap_area(d: float) -> float:
    a = np.arccos(d / RC)
    return RC**2 * (a - np.sin(a) * np.cos(a))


def cap_centroid(d: float) -> float:
    return 2.0 / 3.0 * RC**3 * np.sin(np.arccos(d / RC)) ** 3 / cap_area(d)


@pytest.fixture(scope="module")
def lopsided() -> LLPMesh:
    """One cell whose frontal cap (beyond 1 µm) is larger than its rear cap (beyond 3 µm)."""
    return single_cell_mesh(RC, LF, LR, 0.5)


def test_closed_forms_by_hand() -> None:
    # a = acos(0.2) = 1.369438406, acos(0.6) = 0.927295218
    assert cap_area(1.0) == pytest.approx(25 * 1.369438406 - 1.0 * 4.898979486, rel=1e-8)
    assert cap_area(3.0) == pytest.approx(25 * 0.927295218 - 3.0 * 4.0, rel=1e-8)
    assert cap_area(2.0) == pytest.approx(19.8168, rel=1e-5)      # Table 1's lf = lr = 2 µm caps


def test_cap_areas_and_centroids_with_unequal_offsets(lopsided: LLPMesh) -> None:
    m = lopsided
    for label, d, sign in ((1, LF, 1.0), (-1, LR, -1.0)):
        sel = m.cap == label
        area = m.areas[sel].sum()
        centroid = np.dot(m.areas[sel], m.centroids[sel, 0]) / area
        assert area == pytest.approx(cap_area(d), rel=0.01), label         # inscribed polygon
        assert centroid == pytest.approx(sign * cap_centroid(d), rel=0.01), label


@pytest.fixture(scope="module")
def lopsided_layout() -> LLPLayout:
    return LLPLayout(L=90.0, l=30.0, rc=RC, lf=LF, lr=LR, n_front_rows=5)


def test_layout_caps_use_lf_in_front_and_lr_behind(lopsided_layout: LLPLayout) -> None:
    layout = lopsided_layout
    c = layout.centres[50]
    pts = c + np.array([[1.5, 0.0], [-1.5, 0.0], [-3.5, 0.0], [0.5, 0.0]])
    assert layout.cap_of(pts).tolist() == [1, 0, -1, 0]


def test_mesh_caps_follow_the_unequal_offsets(lopsided_layout: LLPLayout) -> None:
    layout = lopsided_layout
    m = llp_mesh(layout, 4.0)
    inside = np.flatnonzero(layout.wholly_inside)
    for k in inside[::7]:
        front = m.areas[(m.cell_id == k) & (m.cap == 1)].sum()
        rear = m.areas[(m.cell_id == k) & (m.cap == -1)].sum()
        assert front == pytest.approx(cap_area(LF), rel=0.12) and rear == pytest.approx(cap_area(LR), rel=0.12)


def test_single_cell_stride_is_twice_the_amplitude_times_the_cap_centroid_distance(lopsided: LLPMesh) -> None:
    """2 a (x_front + x_rear) with the closed-form centroids: 2 * 0.05 * 6.487 µm per cycle."""
    qs = QuasiStatic(lopsided.points, lopsided.triangles, lopsided.cell_id, lopsided.cap,
                     replace(PARAMS, mu_front=3e-7, mu_rear=1e-7))
    x0 = qs.centroid
    cycle(qs, 0.05, 40)
    expected = 2 * 0.05 * (cap_centroid(LF) + cap_centroid(LR))
    assert qs.centroid[0] - x0[0] == pytest.approx(expected, rel=0.02)


@pytest.mark.parametrize("mu_f, mu_r", [(3e-7, 1e-7), (1e-7, 3e-7)])
def test_friction_weights_the_frontal_and_rear_caps_by_their_own_coefficients(
        lopsided: LLPMesh, mu_f: float, mu_r: float) -> None:
    """Both caps gripping, the frontal nodes dragged 1 µm along x, the rear ones held:
    zero net friction, sum over caps of mu A (d + t) = 0, moves the body by
    t = -mu_f A_f / (mu_f A_f + mu_r A_r)."""
    m = lopsided
    qs = QuasiStatic(m.points, m.triangles, m.cell_id, m.cap, replace(PARAMS, mu_front=mu_f, mu_rear=mu_r))
    front_nodes = np.unique(m.triangles[m.cap == 1])
    u = np.zeros(qs.body.n_dofs)
    u[2 * front_nodes] = 1.0
    both = np.ones((1, 1))
    translation, rotation, u_new = qs._rigid_step(u, np.array([0.0, 1.0]), both, both, 3.0)
    Af, Ar = cap_area(LF), cap_area(LR)
    t = -mu_f * Af / (mu_f * Af + mu_r * Ar)
    rear_nodes = np.unique(m.triangles[m.cap == -1])
    assert u_new[2 * rear_nodes] == pytest.approx(t, rel=0.01)
    assert u_new[2 * front_nodes] == pytest.approx(1.0 + t, rel=0.01)
    assert abs(rotation) < 1e-9 and translation[0] == pytest.approx(t, rel=0.01)


def test_the_case_file_maps_frontal_and_rear_keys(tmp_path: Path) -> None:
    text = (CASES / "mech" / "coordinated.toml").read_text()
    for old, new in (('lf = "2 um"', 'lf = "1 um"'), ('lr = "2 um"', 'lr = "3 um"'),
                     ('mu_f = "1e8 Pa s/m^2"', 'mu_f = "3e8 Pa s/m^2"'),
                     ('mu_r = "1e8 Pa s/m^2"', 'mu_r = "5e7 Pa s/m^2"')):
        assert old in text
        text = text.replace(old, new)
    (tmp_path / "lopsided.toml").write_text(text)
    case = load_mech_case(tmp_path / "lopsided.toml")
    assert (case.geometry.lf, case.geometry.lr) == (1.0, 3.0)
    assert case.params.mu_front == pytest.approx(3e-7) and case.params.mu_rear == pytest.approx(5e-8)


def test_output_stress_of_a_rotated_homogeneous_stretch(lopsided: LLPMesh) -> None:
    """F = diag(1.1, 1) turned by 0.3 rad: sigma = R diag(s11, s22) R^T with the plane-strain
    neo-Hookean closed form s11 = (mu (1.21 - 1) + lambda ln 1.1) / 1.1, s22 = lambda ln 1.1 / 1.1."""
    m = lopsided
    qs = QuasiStatic(m.points, m.triangles, m.cell_id, m.cap, PARAMS)
    F = np.broadcast_to(np.diag([1.1, 1.0]), (m.n_triangles, 2, 2)).copy()
    # the state as a step leaves it: F and P before the rigid map, and its rotation
    qs._F, qs._P, qs._rotation = F, neo_hookean(F, PARAMS.solid)[0], 0.3
    mu, lam = 3.846153846, 5.769230769
    s11 = (mu * 0.21 + lam * np.log(1.1)) / 1.1
    s22 = lam * np.log(1.1) / 1.1
    c, s = np.cos(0.3), np.sin(0.3)
    sigma = qs.sigma
    assert sigma[:, 0, 0] == pytest.approx(c * c * s11 + s * s * s22, rel=1e-8)
    assert sigma[:, 1, 1] == pytest.approx(s * s * s11 + c * c * s22, rel=1e-8)
    assert sigma[:, 0, 1] == pytest.approx(c * s * (s11 - s22), rel=1e-8)
    assert sigma[:, 1, 0] == pytest.approx(c * s * (s11 - s22), rel=1e-8)
    assert qs.von_mises == pytest.approx(np.sqrt(s11**2 - s11 * s22 + s22**2), rel=1e-8)


def test_output_stress_after_a_turning_step_is_the_stress_of_the_final_configuration(
        coarse_mesh: LLPMesh) -> None:
    """Uneven activation turns the LLP; with hyperelastic branches only, the reported Cauchy
    stress must be that of the deformation gradient of the final (turned) displacement."""
    m = coarse_mesh
    params = replace(PARAMS, fluid=Elastic(1e-12, 0.4), mu_ecm=0.0)
    qs = QuasiStatic(m.points, m.triangles, m.cell_id, m.cap, params, du_tol=1e-11)
    rng = np.random.default_rng(5)
    ea = rng.uniform(-0.05, 0.05, 106)
    info = qs.step(3.0, ea, rng.choice([-1.0, 1.0], 106))
    assert abs(info.rotation) > 1e-5
    F = qs.body.deformation_gradient(qs.u)
    cells = m.cell_id >= 0
    ea_element = ea[np.maximum(m.cell_id, 0)]
    expected = np.empty_like(F)
    expected[cells] = cauchy(F[cells], solid_stress(F[cells], ea_element[cells], params.solid)[0])
    expected[~cells] = cauchy(F[~cells], neo_hookean(F[~cells], params.ecm)[0])
    scale = np.abs(expected).max()
    assert np.abs(qs.sigma - expected).max() < 1e-6 * scale
    # and the rotation matters at this size: the unrotated stress differs by far more
    assert np.abs(cauchy(qs._F, qs._P) - expected).max() > 10 * 1e-6 * scale


def test_an_anchored_cell_does_not_crawl(lopsided: LLPMesh) -> None:
    """Both caps gripping all cycle (ledger A3, "anchored"): the friction balance holds the caps'
    weighted mean still at every step, the active strain returns each cycle, so the cell stays
    where it is; without the anchor the same cycle moves it the closed-form stride."""
    params = replace(PARAMS, mu_front=3e-7, mu_rear=1e-7)
    free = QuasiStatic(lopsided.points, lopsided.triangles, lopsided.cell_id, lopsided.cap, params)
    held = QuasiStatic(lopsided.points, lopsided.triangles, lopsided.cell_id, lopsided.cap, params)
    x0 = free.centroid[0]
    steps = 40
    for k in range(steps):
        e0, e1 = (0.05 * np.sin(2 * np.pi * j / steps) for j in (k, k + 1))
        rate = np.full(1, (e1 - e0) * steps / 60.0)
        free.step(60.0 / steps, np.full(1, e1), rate)
        held.step(60.0 / steps, np.full(1, e1), rate, anchored=np.ones(1))
    stride = 2 * 0.05 * (cap_centroid(LF) + cap_centroid(LR))
    assert free.centroid[0] - x0 == pytest.approx(stride, rel=0.02)
    assert abs(held.centroid[0] - x0) < 1e-3 * stride
