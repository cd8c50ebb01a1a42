"""The numbers docs/sdf1.md compares with the experiments (coupling/run/sdf1gradient.py), on series whose
answers are known: a linear profile, a flat one, a gradient that forms at a known time."""

from __future__ import annotations

import numpy as np
import pytest

from llpmodel.coupling.llp.geometry import LLPLayout
from llpmodel.coupling.run.sdf1gradient import Series, gradient, row_means

LAYOUT = LLPLayout(L=90.0, l=30.0, rc=5.0, lf=2.0, lr=2.0, n_front_rows=5)
AREAS = np.ones(LAYOUT.n_cells)
FRONT = np.isin(LAYOUT.rows, list(LAYOUT.front_rows))


def _series(S_rows: np.ndarray, c4: np.ndarray | float = 1.0, t_s: np.ndarray | None = None) -> Series:
    """Per-cell S from per-row values (n, rows); the signal s = c4 S."""
    S_cells = S_rows[:, LAYOUT.rows - 1]
    n = len(S_rows)
    t = np.arange(n) * 600.0 if t_s is None else t_s
    return Series(t, np.tile([0.01, 0.0], (n, 1)), np.zeros(3), np.zeros((n, 3)), S_cells, c4 * S_cells)


def test_a_linear_row_profile_has_r2_one_and_its_slope() -> None:
    x = LAYOUT.row_x
    S = 0.5 + 0.002 * (x - x.min())
    g = gradient(_series(np.stack([np.ones_like(S), S])), LAYOUT, AREAS, 0.5)
    assert g["linearity_r2"] == pytest.approx(1.0, abs=1e-12)
    assert g["linearity_r2_s"] == pytest.approx(1.0, abs=1e-12)
    assert g["slope_per_100um"] == pytest.approx(0.2, rel=1e-9)
    assert g["velocity_um_per_h"] == pytest.approx(36.0)


def test_the_front_rear_ratio_is_the_area_means_over_front_and_rear_cells() -> None:
    S = np.where(np.arange(1, LAYOUT.n_rows + 1) >= min(LAYOUT.front_rows), 0.8, 0.2)
    c4 = np.where(FRONT, 1.0, 0.5)
    g = gradient(_series(S[None, :], c4), LAYOUT, AREAS, 0.5)
    assert g["front_rear_S"] == pytest.approx(4.0)
    assert g["front_rear_s"] == pytest.approx(8.0)
    assert g["S_front"] == pytest.approx(0.8)
    # s = 0.8 in the front, 0.1 behind: only the front rows pass 0.5
    assert g["rows_at_threshold"] == sorted(LAYOUT.front_rows)


def test_s_in_the_front_is_the_mean_of_the_front_rows_alone() -> None:
    S = 0.05 * np.arange(1, LAYOUT.n_rows + 1)            # every row its own level
    g = gradient(_series(S[None, :]), LAYOUT, AREAS, 0.5)
    assert g["S_front"] == pytest.approx(np.mean([S[r - 1] for r in LAYOUT.front_rows]))


def test_r2_of_a_curved_profile_is_the_squared_correlation_of_rows_and_s() -> None:
    x = LAYOUT.row_x
    S = 0.3 + 1e-5 * (x - x.min()) ** 2                    # convex: a line explains most, not all, of it
    g = gradient(_series(S[None, :]), LAYOUT, AREAS, 0.5)
    r = np.corrcoef(x, S)[0, 1]
    assert g["linearity_r2"] == pytest.approx(r * r, rel=1e-9)
    assert 0.8 < g["linearity_r2"] < 0.99


def test_no_chemokine_has_no_ratio_and_a_flat_profile_no_linearity() -> None:
    zero = gradient(_series(np.zeros((2, LAYOUT.n_rows))), LAYOUT, AREAS, 0.5)
    assert zero["front_rear_S"] is None and zero["front_rear_s"] is None
    assert zero["linearity_r2"] is None and zero["rows_at_threshold"] == []


def test_the_formation_time_is_when_the_rows_stay_within_a_tenth_of_their_change() -> None:
    t = np.arange(0.0, 10 * 3600.0 + 1, 600.0)
    x = LAYOUT.row_x
    final = 0.2 + 0.6 * (x - x.min()) / (x.max() - x.min())
    tau = 3600.0
    # S relaxes from 1 to ``final`` as exp(-t / tau): within 10 % from t = tau ln 10 = 2.30 h
    S = final + (1.0 - final) * np.exp(-t / tau)[:, None]
    g = gradient(_series(S, t_s=t), LAYOUT, AREAS, 0.5)
    # the change is measured against the run's last time, where exp(-10) is left
    first = t[np.flatnonzero(np.exp(-t / tau) - np.exp(-t[-1] / tau) <= 0.1 * (1 - np.exp(-t[-1] / tau)))[0]]
    assert g["formation_h"] == pytest.approx(first / 3600.0)
    assert 2.3 <= g["formation_h"] <= 2.34
    # a row that swings back out of the band after it once entered delays the formation time
    S[30, 0] = 1.0
    assert gradient(_series(S, t_s=t), LAYOUT, AREAS, 0.5)["formation_h"] == pytest.approx(t[31] / 3600.0)


def test_row_means_weigh_each_cell_by_its_area() -> None:
    values = np.arange(LAYOUT.n_cells, dtype=float)[None, :]
    areas = np.linspace(1.0, 2.0, LAYOUT.n_cells)
    means = row_means(values, LAYOUT, areas)[0]
    for r in (1, LAYOUT.n_rows):
        cells = LAYOUT.rows == r
        assert means[r - 1] == pytest.approx(np.dot(values[0, cells], areas[cells]) / areas[cells].sum())


def test_a_change_of_exactly_a_tenth_counts_as_formed_and_one_formed_only_at_the_end_forms_there() -> None:
    ones = np.ones(LAYOUT.n_rows)
    # S from 0.625 to 0: at 600 s the change left is 0.0625, a tenth of the whole to the bit (formed)
    tenth = gradient(_series(np.stack([0.625 * ones, 0.0625 * ones, 0.0 * ones])), LAYOUT, AREAS, 0.5)
    assert tenth["formation_h"] == pytest.approx(600.0 / 3600.0)
    late = gradient(_series(np.stack([0.0 * ones, 0.0 * ones, 0.0 * ones, ones])), LAYOUT, AREAS, 0.5)
    assert late["formation_h"] == pytest.approx(1800.0 / 3600.0)


def test_a_cell_whose_signal_is_exactly_the_threshold_leads() -> None:
    S = np.where(np.arange(1, LAYOUT.n_rows + 1) == LAYOUT.n_rows, 0.5, 0.25)
    g = gradient(_series(S[None, :]), LAYOUT, AREAS, 0.5)
    assert g["rows_at_threshold"] == [LAYOUT.n_rows]


def test_the_series_of_a_source_is_its_history_and_cells_and_survives_a_round_trip(tmp_path) -> None:
    from dataclasses import FrozenInstanceError

    from llpmodel.coupling.run.sdf1source import CHANNELS, SIGNAL
    from tests.test_sdf1_coupling import _source

    src, _ = _source([0.0, 0.0, 6.0])
    out = [src.advance_to(t).copy() for t in (0.0, 600.0, 1200.0)]
    s = Series.of(src)
    assert np.array_equal(s.t_s, [0.0, 600.0, 1200.0])
    assert np.array_equal(s.velocity, [[0.0, 0.0], [0.0, 0.0], [0.01, 0.0]])
    assert np.array_equal(s.x_axis, src.stripe.centres[src.stripe.axis(), 0])
    assert np.array_equal(s.S_axis[-1], np.asarray(src.solver.S.value)[src.stripe.axis()])
    assert np.array_equal(s.S_cells, np.stack([o[CHANNELS.index("S")] for o in out]))
    assert np.array_equal(s.s_cells, np.stack([o[SIGNAL] for o in out]))
    s.save(tmp_path / "sdf1.npz")
    back = Series.load(tmp_path / "sdf1.npz")
    assert all(np.array_equal(getattr(back, k), getattr(s, k)) for k in s.__dataclass_fields__)
    with pytest.raises(FrozenInstanceError):
        s.t_s = np.zeros(1)
