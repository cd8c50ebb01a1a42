"""The stripe under the LLP (coupling/llp/stripe.py, ledger D4): its grid, its ends, and its maps to and
from the LLP's cells, each against numbers worked out by hand."""

from __future__ import annotations

import numpy as np
import pytest

from llpmodel.coupling.llp.geometry import LLPLayout
from llpmodel.coupling.llp.stripe import stripe_grid

LAYOUT = LLPLayout(L=90.0, l=30.0, rc=5.0, lf=2.0, lr=2.0, n_front_rows=5)


@pytest.mark.parametrize(("margin", "h", "width", "nx", "ny"), [(40.0, 5.0, 60.0, 52, 12), (40.0, 7.0, 65.0, 38, 10)])
def test_the_grid_runs_a_margin_beyond_stern_and_bow_and_is_width_wide(margin, h, width, nx, ny) -> None:
    """2 (L + margin) = 260 µm by ``width``, centred on the LLP, in nx x ny squares of at most h."""
    s = stripe_grid(LAYOUT, margin, h, width)
    assert (s.nx, s.ny) == (nx, ny) and s.mesh.numberOfCells == nx * ny
    dx, dy = 260.0 / nx, width / ny
    c = s.centres
    assert c[:, 0].min() == pytest.approx(-130.0 + dx / 2) and c[:, 0].max() == pytest.approx(130.0 - dx / 2)
    assert c[:, 1].min() == pytest.approx(-width / 2 + dy / 2) and c[:, 1].max() == pytest.approx(width / 2 - dy / 2)


def test_a_stripe_narrower_than_the_llp_is_refused_and_one_as_wide_taken() -> None:
    with pytest.raises(ValueError, match=r"^the stripe \(59 um\) must be at least as wide as the LLP \(60 um\)$"):
        stripe_grid(LAYOUT, 40.0, 5.0, 59.0)
    assert stripe_grid(LAYOUT, 40.0, 5.0, 60.0).ny == 12


def test_the_ends_are_the_two_short_edges_alone() -> None:
    s = stripe_grid(LAYOUT, 40.0, 5.0, 60.0)
    faces = np.asarray(s.mesh.faceCenters).T[s.ends]
    assert len(faces) == 2 * s.ny
    assert np.all(np.abs(faces[:, 0]) == pytest.approx(130.0))


def test_receptors_go_on_the_grid_cells_of_their_cell_and_nowhere_else() -> None:
    s = stripe_grid(LAYOUT, 40.0, 1.0, 60.0)
    per_cell = np.arange(1.0, LAYOUT.n_cells + 1.0)          # cell k carries k + 1, none carries 0
    on = s.on_grid(per_cell)
    assert np.array_equal(on[s.cell >= 0], per_cell[s.cell[s.cell >= 0]])
    assert np.all(on[s.cell < 0] == 0.0)
    assert np.any(s.cell == 0)                                # cell 0 has grid cells of its own


def test_only_grid_cells_inside_the_ellipse_belong_to_a_cell() -> None:
    """Eqs 8, 9: a cell is its disc clipped by the ellipse. Some discs reach past the ellipse here, so the
    clip is what keeps their grid cells out."""
    s = stripe_grid(LAYOUT, 40.0, 1.0, 60.0)
    c = s.centres
    inside = (c[:, 0] / LAYOUT.L) ** 2 + (c[:, 1] / LAYOUT.l) ** 2 <= 1.0
    disc = LAYOUT.cell_of(c)
    assert np.any(~inside & (disc >= 0))
    assert np.all(s.cell[~inside] == -1)
    assert np.array_equal(s.cell[inside], disc[inside])


def test_the_axis_is_the_row_nearest_y_0_from_stern_to_bow() -> None:
    s = stripe_grid(LAYOUT, 40.0, 5.0, 60.0)
    axis = s.axis()
    c = s.centres[axis]
    assert len(axis) == s.nx and np.all(np.diff(c[:, 0]) > 0)
    assert np.all(c[:, 1] == c[0, 1]) and abs(c[0, 1]) == pytest.approx(2.5)


def test_the_sampler_is_exact_for_a_linear_s_and_keeps_its_extension_in_the_unit_interval() -> None:
    s = stripe_grid(LAYOUT, 40.0, 5.0, 60.0)
    c = s.centres
    S = 0.5 + 0.002 * c[:, 0] + 0.004 * c[:, 1]                 # in [0.2, 0.8] on the grid
    points = np.array([[10.0, -3.0], [-87.0, 21.0], [64.0, 29.0]])
    assert s.sampler(points)(S) == pytest.approx(0.5 + 0.002 * points[:, 0] + 0.004 * points[:, 1], abs=1e-12)
    # beyond the outer centres the line is extended (not refused), then clipped to [0, 1]
    steep = np.clip((c[:, 0] - 100.0) / 27.5, 0.0, 1.0)       # 1 at the last centre, x = 127.5
    edge = s.sampler(np.array([[129.5, 0.0], [127.5, 0.0]]))(steep)
    assert edge[0] == 1.0 and edge[1] == pytest.approx(1.0)


def test_the_stripe_cannot_change_once_made() -> None:
    from dataclasses import FrozenInstanceError

    with pytest.raises(FrozenInstanceError):
        stripe_grid(LAYOUT, 40.0, 5.0, 60.0).nx = 3
