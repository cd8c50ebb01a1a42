"""Eq. 31 activation laws: wave order, phase lag, leaders, reversal, seeding."""

import numpy as np
import pytest

from llpmodel.coupling.llp.activation import ActivationConfig, ActiveStrain
from llpmodel.coupling.llp.geometry import LLPLayout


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


def test_uncoordinated_strain_is_scaled_by_each_cells_c4(layout: LLPLayout) -> None:
    """Eq. 31, huc branch: ea_uc = c4 alpha_uc sin(2 pi t / T_uc), before polarity and,
    after it, in the rows the wave does not coordinate."""
    act = ActiveStrain(layout, ActivationConfig(seed=3, coordinated_rows=(17, 18)))
    rng = np.random.default_rng(0)
    c4 = rng.uniform(0.2, 1.0, layout.n_cells)
    t = 1000.0
    uc = c4 * act.alpha_uc * np.sin(2 * np.pi * t / act.period_uc)
    rate_uc = c4 * act.alpha_uc * (2 * np.pi / act.period_uc) * np.cos(2 * np.pi * t / act.period_uc)
    assert np.allclose(act.strain(t, c4, None), uc, rtol=1e-12, atol=0)
    assert np.allclose(act.rate(t, c4, None), rate_uc, rtol=1e-12, atol=0)
    after = act.strain(t, c4, t0=100.0)
    behind = layout.rows < 17
    assert np.allclose(after[behind], uc[behind], rtol=1e-12, atol=0)
    assert not np.allclose(after[~behind], uc[~behind])
    # a uniform c4 of 0.5 halves every uncoordinated strain
    assert np.allclose(act.strain(t, np.full(layout.n_cells, 0.5), None),
                       0.5 * act.strain(t, np.ones(layout.n_cells), None), rtol=1e-12, atol=0)


def test_uncoordinated_amplitudes_and_periods_fill_their_ranges(layout: LLPLayout) -> None:
    """alpha_uc ~ U[0, 0.1], T_uc ~ U[60, 120] s: means within 4 standard errors over 106 cells x 20 seeds."""
    alphas = np.concatenate([ActiveStrain(layout, ActivationConfig(seed=s)).alpha_uc for s in range(20)])
    periods = np.concatenate([ActiveStrain(layout, ActivationConfig(seed=s)).period_uc for s in range(20)])
    n = alphas.size
    assert abs(alphas.mean() - 0.05) < 4 * 0.1 / np.sqrt(12 * n)
    assert abs(periods.mean() - 90.0) < 4 * 60.0 / np.sqrt(12 * n)
    assert alphas.max() > 0.099 and alphas.min() < 0.001
    assert periods.max() > 119.5 and periods.min() < 60.5


def test_wave_reaches_a_row_exactly_after_its_rank_in_periods(layout: LLPLayout) -> None:
    """Row 18 at t0, row 17 one period later (>=: reached on the instant), two rows per period if asked."""
    act = ActiveStrain(layout, ActivationConfig())
    rank = 18 - layout.rows
    assert np.array_equal(act.reached(60.0, 0.0), rank <= 1)
    assert np.array_equal(act.reached(59.999, 0.0), rank <= 0)
    fast = ActiveStrain(layout, ActivationConfig(rows_per_period=2.0))
    assert np.array_equal(fast.reached(60.0, 0.0), rank <= 2)


def test_activation_config_is_validated_and_frozen(layout: LLPLayout) -> None:
    import dataclasses

    for bad in (dict(period_uc=(0.0, 60.0)), dict(period_uc=(90.0, 60.0)), dict(period=0.0),
                dict(rows_per_period=0.0), dict(strain_c=-0.1), dict(strain_uc_max=-1e-9)):
        with pytest.raises(ValueError):
            ActivationConfig(**bad)
    for good in (dict(period_uc=(0.5, 0.5)), dict(period_uc=(0.5, 60.0)), dict(strain_c=0.0, strain_uc_max=0.0)):
        ActivationConfig(**good)
    with pytest.raises(dataclasses.FrozenInstanceError):
        ActivationConfig().seed = 3  # type: ignore[misc]
    # the default draws are those of seed 0, the same on every construction
    assert np.array_equal(ActiveStrain(layout, ActivationConfig()).alpha_uc,
                          ActiveStrain(layout, ActivationConfig(seed=0)).alpha_uc)


def test_the_wave_counts_time_from_the_polarity_time(layout: LLPLayout) -> None:
    """t0 = 500 s: at t0 + 3 1/4 periods rows 15-18 are on, in phase sin(pi/2) without lag;
    with the lag, row i follows sin(2 pi (t - t0) / T - phi (18 - i))."""
    t0 = 500.0
    act = ActiveStrain(layout, ActivationConfig(strain_uc_max=0.0, phase_lag=0.0))
    c4 = np.ones(layout.n_cells)
    ea = act.strain(t0 + 60.0 * 3 + 15.0, c4, t0=t0)
    on = np.abs(ea) > 0
    assert set(layout.rows[on]) == {15, 16, 17, 18}
    assert np.allclose(ea[on], 0.2)
    lagged = ActiveStrain(layout, ActivationConfig(strain_uc_max=0.0))
    t = t0 + 60.0 * 30 + 7.0
    phase = 2 * np.pi * (t - t0) / 60.0 - (2 * np.pi / 18) * (18 - layout.rows)
    assert np.allclose(lagged.strain(t, c4, t0), 0.2 * np.sin(phase))
    assert np.array_equal(act.reached(t0 + 60.0, t0), 18 - layout.rows <= 1)
    assert not act.reached(t0 - 1.0, t0).any()


@pytest.mark.parametrize("idle", ["passive", "anchored"])
def test_idle_rows_readings_leave_the_uncoordinated_law_until_polarity(layout: LLPLayout, idle: str) -> None:
    """Ledger A3: before polarity every reading is Eq. 31's huc law; after it, rows the wave does
    not coordinate have no active strain (so no rate, no Eq. 6 grip), and under "anchored" grip
    with both caps; the coordinated rows are those of the default."""
    base = ActiveStrain(layout, ActivationConfig(seed=4, coordinated_rows=(18,)))
    other = ActiveStrain(layout, ActivationConfig(seed=4, coordinated_rows=(18,), idle_rows=idle))
    c4 = np.full(layout.n_cells, 0.7)
    t = 60.0 * 5 + 11.0
    assert np.array_equal(other.strain(t, c4, None), base.strain(t, c4, None))
    assert other.anchored(t, None) is None
    lead = layout.rows == 18
    for law in ("strain", "rate"):
        after, before = getattr(other, law)(t, c4, 0.0), getattr(base, law)(t, c4, 0.0)
        assert np.array_equal(after[lead], before[lead]) and np.all(before[~lead] != 0.0)
        assert np.all(after[~lead] == 0.0), law
    anchored = other.anchored(t, 0.0)
    if idle == "anchored":
        assert np.array_equal(anchored, (~lead).astype(float))
    else:
        assert anchored is None


def test_rows_not_yet_reached_are_idle_too(layout: LLPLayout) -> None:
    act = ActiveStrain(layout, ActivationConfig(idle_rows="anchored"))
    t = 60.0 * 3 + 15.0                       # rows 15-18 reached (first test)
    assert set(layout.rows[act.anchored(t, 0.0) == 0.0]) == {15, 16, 17, 18}
    assert set(layout.rows[act.strain(t, np.ones(layout.n_cells), 0.0) != 0.0]) == {15, 16, 17, 18}


def test_unknown_idle_rows_reading_is_refused() -> None:
    with pytest.raises(ValueError, match="idle_rows"):
        ActivationConfig(idle_rows="asleep")
