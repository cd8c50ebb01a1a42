"""Eq. 31 activation laws: wave order, phase lag, leaders, reversal, seeding."""

import numpy as np
import pytest

from coupling.activation import ActivationConfig, ActiveStrain
from coupling.geometry import LLPLayout


def test_wave_switches_rows_on_from_the_bow_one_per_period(layout: LLPLayout) -> None:
    act = ActiveStrain(layout, ActivationConfig(strain_uc_max=0.0, phase_lag=0.0))
    c4 = np.ones(layout.n_cells)
    t = 60.0 * 3 + 15.0                      # 3 1/4 periods after polarity
    ea = act.strain(t, c4, t0=0.0)
    on = np.abs(ea) > 0
    assert set(layout.rows[on]) == {15, 16, 17, 18}
    assert np.allclose(ea[on], 0.2)          # in phase without lag, sin(pi/2) = 1


def test_phase_lag_per_row_and_c4_scaling(layout: LLPLayout) -> None:
    act = ActiveStrain(layout, ActivationConfig(strain_uc_max=0.0))
    c4 = np.linspace(0.2, 1.0, layout.n_cells)
    t = 60.0 * 30 + 7.0
    ea = act.strain(t, c4, t0=0.0)
    phase = 2 * np.pi * t / 60.0 - (2 * np.pi / 18) * (18 - layout.rows)
    assert np.allclose(ea, c4 * 0.2 * np.sin(phase))


def test_uncoordinated_before_polarity_is_seeded(layout: LLPLayout) -> None:
    a = ActiveStrain(layout, ActivationConfig(seed=5))
    b = ActiveStrain(layout, ActivationConfig(seed=5))
    c = ActiveStrain(layout, ActivationConfig(seed=6))
    c4 = np.ones(layout.n_cells)
    assert np.array_equal(a.strain(13.0, c4, None), b.strain(13.0, c4, None))
    assert not np.array_equal(a.strain(13.0, c4, None), c.strain(13.0, c4, None))
    assert 0 <= a.alpha_uc.min() and a.alpha_uc.max() <= 0.1
    assert 60 <= a.period_uc.min() and a.period_uc.max() <= 120


def test_leader_rows_and_reversed_polarity(layout: LLPLayout) -> None:
    c4 = np.ones(layout.n_cells)
    lead = ActiveStrain(layout, ActivationConfig(coordinated_rows=(18, 17), strain_uc_max=0.0, phase_lag=0.0))
    ea = lead.strain(60.0 * 40 + 15.0, c4, t0=0.0)
    assert set(layout.rows[np.abs(ea) > 0]) == {17, 18}
    rev = ActiveStrain(layout, ActivationConfig(reversed=True, coordinated_rows=(1, 2, 3),
                                                strain_uc_max=0.0, phase_lag=0.0))
    ea = rev.strain(60.0 * 1 + 15.0, c4, t0=0.0)
    assert set(layout.rows[np.abs(ea) > 0]) == {1, 2}     # the wave started at the stern
    with pytest.raises(ValueError, match="do not exist"):
        ActiveStrain(layout, ActivationConfig(coordinated_rows=(19,)))


def test_rate_is_the_time_derivative(layout: LLPLayout) -> None:
    act = ActiveStrain(layout, ActivationConfig(seed=2))
    c4 = np.linspace(0.3, 1.0, layout.n_cells)
    for t0 in (None, 0.0):
        t, h = 1234.5, 1e-4
        numeric = (act.strain(t + h, c4, t0) - act.strain(t - h, c4, t0)) / (2 * h)
        assert np.allclose(act.rate(t, c4, t0), numeric, rtol=1e-6, atol=1e-9)
