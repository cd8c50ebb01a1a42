"""LLP layout (Eqs 8-14): counts, rows, front/rear split, caps, symmetry."""

import numpy as np
import pytest

from llpmodel.coupling.llp.geometry import LLPLayout


def test_cell_rule_gives_106_cells_in_18_rows(layout: LLPLayout) -> None:
    assert layout.n_cells == 106
    assert layout.n_rows == 18
    per_row = np.bincount(layout.rows)[1:]
    assert per_row.tolist() == [3, 5, 5, 5] + [7] * 10 + [5, 5, 5, 3]
    # 68 discs strictly inside, 2 more touching the ellipse at the bow and stern tips
    assert int(layout.wholly_inside.sum()) == 70
    tips = layout.centres[layout.wholly_inside & (np.abs(layout.centres[:, 0]) == 85.0)]
    assert sorted(map(tuple, tips)) == [(-85.0, 0.0), (85.0, 0.0)]


def test_cells_are_numbered_stern_to_bow_then_bottom_to_top(layout: LLPLayout) -> None:
    """Cell k's seeded amplitude and period (Eq. 31) belong to the k-th centre: the numbering is part
    of every uncoordinated result. Row 1 (x = -85 µm) holds cells 0-2 at y = -10, 0, 10 µm."""
    x, y = layout.centres[:, 0], layout.centres[:, 1]
    assert np.all((np.diff(x) > 0) | ((np.diff(x) == 0) & (np.diff(y) > 0)))
    assert layout.centres[:3].tolist() == [[-85.0, -10.0], [-85.0, 0.0], [-85.0, 10.0]]


def test_rows_run_stern_to_bow_and_front_is_last_five(layout: LLPLayout) -> None:
    assert np.allclose(layout.row_x, np.arange(-85.0, 86.0, 10.0))
    assert list(layout.front_rows) == [14, 15, 16, 17, 18]
    assert layout.px0 == 40.0
    front_cells = layout.h_front(layout.centres) == 1.0
    assert np.array_equal(front_cells, layout.rows >= 14)
    assert np.array_equal(layout.h_rear(layout.centres) == 1.0, layout.rows <= 13)


def test_every_disc_overlaps_the_ellipse_and_no_other_lattice_disc_does(layout: LLPLayout) -> None:
    t = np.linspace(0, 2 * np.pi, 20000)
    boundary = np.column_stack([90 * np.cos(t), 30 * np.sin(t)])
    for c in layout.centres:
        inside = (c[0] / 90) ** 2 + (c[1] / 30) ** 2 <= 1
        assert inside or np.min(np.hypot(*(boundary - c).T)) < 5.0
    # the next lattice sites outward do not overlap
    for c in [(-95.0, 0.0), (45.0, 40.0), (85.0, 20.0), (5.0, 40.0)]:
        assert np.min(np.hypot(*(boundary - np.array(c)).T)) >= 5.0


def test_layout_is_mirror_symmetric(layout: LLPLayout) -> None:
    mirrored = {(x, -y + 0.0) for x, y in layout.centres}
    assert mirrored == {(x, y) for x, y in layout.centres}


def test_caps_follow_eq12(layout: LLPLayout) -> None:
    c = layout.centres[50]
    right = int(np.flatnonzero(np.all(layout.centres == c + [10.0, 0.0], axis=1))[0])
    pts = c + np.array([[2.5, 0.0], [-2.5, 0.0], [1.9, 0.0], [0.0, 4.0], [6.0, 0.0], [5.0, 4.9]])
    assert layout.cell_of(pts).tolist() == [50, 50, 50, 50, right, -1]
    assert layout.cap_of(pts).tolist() == [1, -1, 0, 0, -1, 0]
    # cell 0 (the first of the stern row) has its caps like any other
    first = layout.centres[0] + np.array([[2.5, 0.0], [-2.5, 0.0]])
    assert layout.cell_of(first).tolist() == [0, 0] and layout.cap_of(first).tolist() == [1, -1]


def test_layout_is_immutable(layout: LLPLayout) -> None:
    import dataclasses

    import pytest

    with pytest.raises(dataclasses.FrozenInstanceError):
        layout.rc = 4.0  # type: ignore[misc]
    with pytest.raises(ValueError):
        layout.centres[0, 0] = 1.0


def test_layouts_are_values_compared_and_hashed_by_their_parameters(layout: LLPLayout) -> None:
    same = LLPLayout(L=90.0, l=30.0, rc=5.0, lf=2.0, lr=2.0, n_front_rows=5)
    assert same == layout and hash(same) == hash(layout)
    assert LLPLayout(L=90.0, l=30.0, rc=5.0, lf=1.0, lr=2.0, n_front_rows=5) != layout
    # the 106-long arrays are kept out of the repr
    assert repr(layout) == "LLPLayout(L=90.0, l=30.0, rc=5.0, lf=2.0, lr=2.0, n_front_rows=5)"


def test_the_front_needs_at_least_one_row_and_leaves_a_rear() -> None:
    import pytest

    for n in (0, 18):
        with pytest.raises(ValueError, match=rf"n_front_rows = {n} must lie in 1\.\.17"):
            LLPLayout(L=90.0, l=30.0, rc=5.0, lf=2.0, lr=2.0, n_front_rows=n)
    assert LLPLayout(L=90.0, l=30.0, rc=5.0, lf=2.0, lr=2.0, n_front_rows=17).px0 == -80.0
    assert LLPLayout(L=90.0, l=30.0, rc=5.0, lf=2.0, lr=2.0, n_front_rows=1).px0 == 80.0


@pytest.mark.parametrize("L, l, rc", [(62.0, 41.0, 4.0), (50.0, 20.0, 3.0), (3.1, 7.9, 0.3)])
def test_cell_rule_against_a_brute_force_lattice(L: float, l: float, rc: float) -> None:
    """Other ellipses (the last one upright, its discs under 1 µm across and 27 deep):
    every disc of a lattice wider than needed that overlaps the ellipse (distance to 20,000
    boundary points < rc, or centre inside) is a cell, and no other."""
    i = np.arange(-40, 40)
    grid = np.array([(rc * (2 * a + 1), 2 * rc * b) for a in i for b in i])
    assert grid[:, 0].max() > L + rc and grid[:, 1].max() > l + rc      # wider than any overlapping disc
    grid = grid[(np.abs(grid[:, 0]) < L + 2 * rc) & (np.abs(grid[:, 1]) < l + 2 * rc)]
    t = np.linspace(0, 2 * np.pi, 20000, endpoint=False)
    boundary = np.column_stack([L * np.cos(t), l * np.sin(t)])
    d = np.sqrt(((grid[:, None, :] - boundary[None]) ** 2).sum(axis=2)).min(axis=1)
    inside = (grid[:, 0] / L) ** 2 + (grid[:, 1] / l) ** 2 <= 1
    assert np.all(np.abs(d[~inside] - rc) > 0.01)          # no disc is near tangency here
    expected = {tuple(c) for c in grid[inside | (d < rc)]}
    layout = LLPLayout(L=L, l=l, rc=rc, lf=1.0, lr=1.0, n_front_rows=2)
    assert {tuple(c) for c in layout.centres} == expected
