"""The co-simulation loop (coupling/run/coupled.py) with a synthetic chemistry and a recording mechanics.

The chemistry is a stand-in with per-cell c4 known at every synchronisation
time and a polarity latch at a chosen time; the mechanics records the active
strain and the grip rates it is given.  Expectations come from Eq. 31 written
out here (not from ActiveStrain): the uncoordinated law before the polarity
time, the wave from the leading row after it, c4 interpolated linearly in
time between synchronisation points.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from llpmodel.chem.model import SPECIES
from llpmodel.coupling.llp.activation import ActiveStrain
from llpmodel.coupling.llp.c4reading import C4_READINGS
from llpmodel.coupling.run.coupled import CellWeights, co_simulate
from llpmodel.coupling.run.coupledrun import schedule
from llpmodel.coupling.llp.geometry import LLPLayout
from llpmodel.coupling.cases.runcase import CouplingConfig, load_run_case
from llpmodel.mech.quasistatic import StepInfo
from tests.conftest import CASES

C4 = SPECIES.index("c4")


class Chemistry:
    """c4 of cell j at time t: 1 - 1e-4 t (1 + j / n); the latch at ``t_p`` (None: never)."""

    def __init__(self, n: int, t_p: float | None) -> None:
        self.n, self.t_p, self.asked = n, t_p, []

    def c4(self, t: float) -> np.ndarray:
        return 1.0 - 1e-4 * t * (1.0 + np.arange(self.n) / self.n)

    def advance_to(self, t: float) -> np.ndarray:
        self.asked.append(t)
        out = np.zeros((len(SPECIES), self.n))
        out[C4] = self.c4(t)
        self.reached = t
        return out

    def polarity_time(self) -> float | None:
        return self.t_p if self.t_p is not None and self.t_p <= self.reached else None


class Mechanics:
    """Records what the loop asks of the mechanics; no stress."""

    def __init__(self, n_triangles: int = 3) -> None:
        self.calls: list[tuple[float, np.ndarray, np.ndarray]] = []
        self.anchored: list[np.ndarray | None] = []
        self.sigma = np.zeros((n_triangles, 2, 2))
        self.invariants = (np.zeros(n_triangles), np.zeros(n_triangles))

    def step(self, dt: float, ea: np.ndarray, rates: np.ndarray, anchored: np.ndarray | None = None):
        self.calls.append((dt, ea.copy(), rates.copy()))
        self.anchored.append(anchored)
        return StepInfo(1, np.zeros(2), 0.0)          # the loop reads the audit (none here)


class Views:
    def __init__(self) -> None:
        self.seen = []
        self.closed = False

    def handle(self, v) -> None:
        self.seen.append((v.k, v.t, v.polarity_time, v.coordinated.copy(), v.end_of_cycle, v.end_of_window))

    def finalize(self) -> None:
        self.closed = True


@pytest.fixture(scope="module")
def base():
    return load_run_case(CASES / "run" / "wt.toml")


def short(case, minutes: int, **coupling):
    """``minutes`` cycles, the solvers meeting every cycle unless ``coupling`` says otherwise."""
    coupling = {"sync_interval": 60.0} | coupling
    return replace(case, coupling=replace(case.coupling, **coupling), duration=60.0 * minutes)


def expected_strain(layout: LLPLayout, act: ActiveStrain, t: float, c4: np.ndarray, t0: float | None,
                    lead: int = 18, rows: set[int] | None = None) -> np.ndarray:
    """Eq. 31 (ledger A1-A3): 0.2 c4 sin(2π(t - t0)/60 - lag·rank) once the wave reached the row,
    else c4 α_uc sin(2π t / T_uc)."""
    uc = c4 * act.alpha_uc * np.sin(2 * np.pi * t / act.period_uc)
    if t0 is None:
        return uc
    rank = np.abs(layout.rows - lead)
    chosen = np.isin(layout.rows, sorted(rows)) if rows else np.ones(layout.n_cells, bool)
    on = chosen & (t - t0 >= 60.0 * rank)
    return np.where(on, c4 * 0.2 * np.sin(2 * np.pi * (t - t0) / 60.0 - (2 * np.pi / 18) * rank), uc)


def run(case, layout, t_p, reading="per_cell"):
    case = replace(case, coupling=replace(case.coupling, c4_reading=reading))
    chem, mech, views = Chemistry(layout.n_cells, t_p), Mechanics(), Views()
    act = ActiveStrain(layout, case.mech.activation)
    weights = CellWeights(np.ones(layout.n_cells), np.isin(layout.rows, list(layout.front_rows)))
    co_simulate(schedule(case), chem, mech, act, weights, [views])
    return chem, mech, views, act


def test_polarity_latch_starts_the_wave_and_c4_is_interpolated_in_time(base, layout: LLPLayout) -> None:
    case = short(base, 6, sync_interval=120.0)       # windows of two cycles: 0-120-240-360 s
    t_p = 150.0
    chem, mech, views, act = run(case, layout, t_p)
    assert chem.asked == [0.0, 120.0, 240.0, 360.0]  # the chemistry leads the mechanics by one window
    n = case.mech.run.steps_per_cycle
    step = 60.0 / n
    assert len(mech.calls) == 6 * n and all(dt == step for dt, _, _ in mech.calls)
    for k, (_, ea, rates) in enumerate(mech.calls, start=1):
        t1 = step * k
        # inside a window the chemistry is known only at its ends: linear interpolation (exact for this c4)
        c4 = chem.c4(t1)
        t0 = t_p if t1 > 120.0 else None     # latched in the window 120-240 s, known from its start on
        assert np.allclose(ea, expected_strain(layout, act, t1, c4, t0), rtol=1e-12, atol=1e-15), k
        # the grip rates at both ends of the step, each with the c4 of its time held fixed
        # (dc4/dt ~ 1e-4 /s against ea's 0.1 /s; ActiveStrain.rate)
        h = 1e-4
        for end, t in ((0, t1 - step), (1, t1)):
            if t0 is not None and t >= t0 and ((t - t0) / 60.0) % 1.0 < 1e-9:
                continue        # a row switches on exactly here: no derivative across the switch
            numeric = (expected_strain(layout, act, t + h, chem.c4(t), t0)
                       - expected_strain(layout, act, t - h, chem.c4(t), t0)) / (2 * h)
            assert np.allclose(rates[end], numeric, rtol=1e-6, atol=1e-9), (k, end)
    # the bow row switches on at t_p, the next row one period later, and so on
    on_at = {seen[0]: seen[3] for seen in views.seen}
    # one step before t_p, at t_p, one step before and at t_p + 60 s, and at t_p + 120 s
    rows = [set(layout.rows[on_at[round(t / step)]].tolist()) for t in (150 - step, 150, 210 - step, 210, 270)]
    assert rows == [set(), {18}, {18}, {17, 18}, {16, 17, 18}]
    assert views.closed


def test_an_embryo_that_never_polarises_stays_uncoordinated(base, layout: LLPLayout) -> None:
    case = short(base, 4)
    chem, mech, views, act = run(case, layout, None)
    step = 60.0 / case.mech.run.steps_per_cycle
    for k, (_, ea, _) in enumerate(mech.calls, start=1):
        assert np.allclose(ea, expected_strain(layout, act, step * k, chem.c4(step * k), None), rtol=1e-12)
    assert all(v[2] is None and not v[3].any() for v in views.seen)


def test_a_counterfactual_polarity_time_overrides_the_chemistry(base, layout: LLPLayout) -> None:
    case = short(base, 4, polarity_time=60.0)
    chem, mech, views, act = run(case, layout, None)     # the chemistry itself never polarises
    _, ea, _ = mech.calls[-1]
    assert np.allclose(ea, expected_strain(layout, act, 240.0, chem.c4(240.0), 60.0), rtol=1e-12)
    assert views.seen[-1][2] == 60.0


def test_reversed_leaders_start_the_wave_at_the_stern(base, layout: LLPLayout) -> None:
    case = load_run_case(CASES / "run" / "reversed_r1_r3.toml")
    case = short(case, 4)
    chem, mech, views, act = run(case, layout, 0.0)
    _, ea, _ = mech.calls[-1]
    expected = expected_strain(layout, act, 240.0, chem.c4(240.0), 0.0, lead=1, rows={1, 2, 3})
    assert np.allclose(ea, expected, rtol=1e-12)
    assert set(layout.rows[views.seen[-1][3]]) == {1, 2, 3}


def test_anchored_idle_rows_reach_the_mechanics_once_polarised(layout: LLPLayout) -> None:
    """Ledger A3 "anchored": the loop hands the mechanics the rows the wave leaves idle (here all
    but the leaders r1-r3) to grip with both caps; under the default reading it hands none."""

    case = short(load_run_case(CASES / "run" / "reversed_r1_r3.toml"), 4)
    mech_case = replace(case.mech, activation=replace(case.mech.activation, idle_rows="anchored"))
    _, mech, _, _ = run(replace(case, mech=mech_case), layout, 0.0)
    assert np.array_equal(mech.anchored[-1], (~np.isin(layout.rows, [1, 2, 3])).astype(float))
    _, default, _, _ = run(case, layout, 0.0)
    assert all(a is None for a in default.anchored)


@pytest.mark.parametrize("reading", ["per_cell", "llp_mean", "front_mean", "none"])
def test_c4_readings_scale_the_strain(base, layout: LLPLayout, reading: str) -> None:
    chem, mech, views, act = run(short(base, 1), layout, 0.0, reading)
    c4 = chem.c4(60.0)
    front = np.isin(layout.rows, [14, 15, 16, 17, 18])
    scale = {"per_cell": c4, "llp_mean": np.full_like(c4, c4.mean()),
             "front_mean": np.full_like(c4, c4[front].mean()), "none": np.ones_like(c4)}[reading]
    _, ea, _ = mech.calls[-1]
    assert np.allclose(ea, expected_strain(layout, act, 60.0, scale, 0.0), rtol=1e-12)


def test_c4_readings_by_hand() -> None:
    c4 = np.array([0.2, 0.6, 1.0])
    areas = np.array([1.0, 1.0, 2.0])
    front = np.array([False, True, True])
    assert C4_READINGS["per_cell"](c4, areas, front).tolist() == [0.2, 0.6, 1.0]
    assert np.allclose(C4_READINGS["llp_mean"](c4, areas, front), 0.7)        # (0.2 + 0.6 + 2) / 4
    assert np.allclose(C4_READINGS["front_mean"](c4, areas, front), 2.6 / 3)
    assert C4_READINGS["none"](c4, areas, front).tolist() == [1.0, 1.0, 1.0]


def test_coupling_defaults() -> None:
    c = CouplingConfig()
    assert (c.c4_reading, c.sync_interval, c.polarity_time) == ("per_cell", 600.0, None)
