"""The coupled loop's own decisions (coupling/run/coupled.py) on fakes small enough to follow by hand:
a failed step taken again in halves, the run failed where an accepted state is far from
equilibrium, and a run resumed at a synchronisation time."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from llpmodel.chem.model import SPECIES
from llpmodel.coupling.run.coupled import MAX_HALVINGS, CellWeights, Schedule, _advance, co_simulate
from llpmodel.mech.quasistatic import StepFailed, StepInfo

C4 = SPECIES.index("c4")


class Act:
    """Strain [t1, c4], rates [t, c4] at each end; one cell, coordinated once t0 is reached."""

    coordinated = np.array([True])

    def strain(self, t1, c, t0):
        return np.array([t1, c[0]])

    def rate(self, t, c, t0):
        return np.array([t, c[0]])

    def anchored(self, t1, t0):
        return None

    def reached(self, t1, t0):
        return np.array([t1 >= t0])


class Mech:
    """Fails every step longer than ``longest``; audits the steps ending at ``audit`` (t -> residual)."""

    def __init__(self, longest: float = np.inf, audit: dict[float, float] | None = None) -> None:
        self.longest, self.audit, self.calls = longest, audit or {}, []
        self.invariants = (np.zeros(1), np.zeros(1))

    def step(self, dt, ea, rates, anchored=None):
        self.calls.append((dt, ea.tolist(), rates.tolist()))
        if dt > self.longest:
            raise StepFailed("Newton failed")
        return StepInfo(2, np.array([dt, 0.0]), dt, self.audit.get(float(ea[0])))


def test_a_failed_step_is_taken_again_as_two_halves_down_to_three_halvings() -> None:
    """From t = 0 to 4 with c4 = 10 t and steps of at most 1 s: 4 fails, 0-2 fails (1 halving),
    0-1 and 1-2 go; 2-4 fails, 2-3 and 3-4 go.  Each half sees c4 and the rates at its own ends."""
    mech = Mech(longest=1.0, audit={2.0: 0.02, 4.0: 0.04})
    info = _advance(mech, Act(), lambda t: np.array([10.0 * t]), 0.0, 0.0, 4.0, 4.0,
                    np.array([0.0]), np.array([40.0]), 0)
    assert [c[0] for c in mech.calls] == [4.0, 2.0, 1.0, 1.0, 2.0, 1.0, 1.0]
    taken = [c for c in mech.calls if c[0] == 1.0]
    assert [c[1] for c in taken] == [[1.0, 10.0], [2.0, 20.0], [3.0, 30.0], [4.0, 40.0]]
    assert [c[2] for c in taken] == [[[0.0, 0.0], [1.0, 10.0]], [[1.0, 10.0], [2.0, 20.0]],
                                     [[2.0, 20.0], [3.0, 30.0]], [[3.0, 30.0], [4.0, 40.0]]]
    # four steps of 2 iterations, translations and rotations adding up to the whole step; the worst audit
    assert info.iterations == 8 and info.translation.tolist() == [4.0, 0.0] and info.rotation == 4.0
    assert info.audited == 0.04
    unaudited = _advance(Mech(longest=2.0), Act(), lambda t: np.array([t]), 0.0, 0.0, 4.0, 4.0,
                         np.array([0.0]), np.array([4.0]), 0)
    assert unaudited.audited is None and unaudited.iterations == 4
    # 8 s in 1-s steps needs all three halvings; 16 s would need a fourth
    assert MAX_HALVINGS == 3
    _advance(Mech(longest=1.0), Act(), lambda t: np.array([t]), 0.0, 0.0, 8.0, 8.0, np.array([0.0]),
             np.array([8.0]), 0)
    with pytest.raises(StepFailed, match=r"Newton failed; also in 8 steps of 2 s"):
        _advance(Mech(longest=1.0), Act(), lambda t: np.array([t]), 0.0, 0.0, 16.0, 16.0, np.array([0.0]),
                 np.array([16.0]), 0)


class Hard(Mech):
    """Fails steps longer than 1 s, and longer than 0.5 s that start in [lo, hi)."""

    def __init__(self, lo: float, hi: float) -> None:
        super().__init__()
        self.lo, self.hi = lo, hi

    def step(self, dt, ea, rates, anchored=None):
        start = float(ea[0]) - dt
        if dt > 1.0 or (dt > 0.5 and self.lo <= start < self.hi):
            raise StepFailed("Newton failed")
        return super().step(dt, ea, rates)


def test_every_part_of_a_step_is_halved_at_most_three_times() -> None:
    """8 s need three halvings (1-s steps) everywhere; a hard first or last second would need a
    fourth, in the first halves' first halves or in the second halves' second halves."""
    def advance(mech):
        return _advance(mech, Act(), lambda t: np.array([t]), 0.0, 0.0, 8.0, 8.0, np.array([0.0]),
                        np.array([8.0]), 0)

    assert advance(Hard(100.0, 100.0)).iterations == 16                # eight 1-s steps of 2 iterations
    for lo, hi in ((0.0, 1.0), (7.0, 8.0)):
        with pytest.raises(StepFailed, match=r"Newton failed; also in 8 steps of 1 s"):
            advance(Hard(lo, hi))


class Chem:
    """One cell whose c4 is 1 + t / 60; polarised from ``t_p``."""

    def __init__(self, t_p: float | None = 0.0) -> None:
        self.t_p, self.asked, self.latest_asked = t_p, [], 0

    def advance_to(self, t):
        self.asked.append(t)
        self.reached = t
        return self.latest()

    def latest(self):
        self.latest_asked += 1
        out = np.zeros((len(SPECIES), 1))
        out[C4] = 1.0 + self.reached / 60.0
        return out

    def polarity_time(self):
        return self.t_p


class Seen:
    def __init__(self) -> None:
        self.views, self.closed = [], False

    def handle(self, v) -> None:
        self.views.append((v.k, v.t, v.c4.tolist(), v.end_of_cycle, v.end_of_window, v.info.audited))

    def finalize(self) -> None:
        self.closed = True


CLOCK = Schedule(period=60.0, steps_per_cycle=2, cycles=3, sync_interval=120.0)     # windows of 4 steps
WEIGHTS = CellWeights(np.ones(1), np.ones(1, bool))


def test_a_state_past_the_suspect_residual_fails_the_run_at_its_step() -> None:
    """Audits: none at 30 s, 0.1 (the threshold itself: kept) at 60 s, just above it at 90 s."""
    seen = Seen()
    mech = Mech(audit={30.0: None, 60.0: 0.1, 90.0: 0.1000001})
    with pytest.raises(StepFailed) as err:
        co_simulate(CLOCK, Chem(), mech, Act(), WEIGHTS, [seen])
    assert str(err.value) == ("step 3: the accepted state is far from equilibrium (relative residual 0.1; "
                              "healthy runs stay below 0.04, a run fails above 0.1)")
    assert err.value.t == 90.0
    assert [v[0] for v in seen.views] == [1, 2] and seen.views[1][5] == 0.1 and seen.closed


def test_the_loop_meets_the_chemistry_at_each_window_and_interpolates_c4_between() -> None:
    seen = Seen()
    chem = Chem()
    co_simulate(CLOCK, chem, Mech(), Act(), WEIGHTS, [seen])
    assert chem.asked == [0.0, 120.0, 240.0]
    # c4 = 1 + t / 60 at the windows' ends, linear in between
    assert [v[2][0] for v in seen.views] == pytest.approx([1.5, 2.0, 2.5, 3.0, 3.5, 4.0])
    assert [v[3] for v in seen.views] == [False, True] * 3
    assert [v[4] for v in seen.views] == [False, False, False, True, False, False]
    assert seen.closed


def test_a_resumed_run_starts_after_its_step_from_the_chemistry_it_holds() -> None:
    seen, chem = Seen(), Chem()
    chem.reached = 120.0              # restored from a checkpoint at step 4 (t = 120 s)
    co_simulate(CLOCK, chem, Mech(), Act(), WEIGHTS, [seen], start=4)
    assert chem.asked == [240.0] and chem.latest_asked == 2        # its state, then the window's end
    assert [v[0] for v in seen.views] == [5, 6] and [v[1] for v in seen.views] == [150.0, 180.0]
    assert [v[2][0] for v in seen.views] == pytest.approx([3.5, 4.0])
    with pytest.raises(ValueError, match="not at step 3"):
        co_simulate(CLOCK, Chem(), Mech(), Act(), WEIGHTS, [Seen()], start=3)


def test_an_unchanged_c4_is_kept_exactly_and_the_wave_waits_for_the_latch() -> None:
    class Still(Chem):
        def latest(self):
            out = np.zeros((len(SPECIES), 1))
            out[C4] = 0.9
            return out

    seen = SimpleNamespace(views=[])
    seen.handle = lambda v: seen.views.append((v.c4.tolist(), v.coordinated.tolist(), v.polarity_time))
    seen.finalize = lambda: None
    thirds = Schedule(60.0, 3, 2, 60.0)            # windows of 3 steps: tau = 1/3, 2/3, 1
    co_simulate(thirds, Still(t_p=None), Mech(), Act(), WEIGHTS, [seen])
    # (1 - 1/3) 0.9 + (1/3) 0.9 rounds to 0.9000000000000001: the loop keeps 0.9 itself
    assert (1 - 1 / 3) * 0.9 + (1 / 3) * 0.9 != 0.9
    assert len(seen.views) == 6 and all(v[0] == [0.9] for v in seen.views)
    assert all(v[1] == [False] and v[2] is None for v in seen.views)
    fixed = SimpleNamespace(views=[])
    fixed.handle = lambda v: fixed.views.append((v.coordinated.tolist(), v.polarity_time))
    fixed.finalize = lambda: None
    co_simulate(Schedule(60.0, 3, 2, 60.0, polarity_time=50.0), Still(t_p=None), Mech(), Act(), WEIGHTS,
                [fixed])
    assert [v[0] for v in fixed.views] == [[False], [False], [True], [True], [True], [True]]
    assert all(v[1] == 50.0 for v in fixed.views)          # steps end at 20, 40, 60, ... s


def test_the_clock_and_the_weights_cannot_be_changed_under_a_run() -> None:
    import dataclasses

    with pytest.raises(dataclasses.FrozenInstanceError):
        CLOCK.period = 30.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        WEIGHTS.areas = np.zeros(1)
    assert (CLOCK.c4_reading, CLOCK.polarity_time) == ("per_cell", None)          # the defaults


def test_the_loop_gives_each_step_all_three_halvings() -> None:
    """Steps of 30 s that go only at 3.75 s (three halvings: 15, 7.5, 3.75 s) are taken; steps that
    go only at 1.875 s fail the run at its first step: its 8 steps of 3.75 s do not go."""
    seen = Seen()
    co_simulate(CLOCK, Chem(), Mech(longest=3.75), Act(), WEIGHTS, [seen])
    assert [v[0] for v in seen.views] == [1, 2, 3, 4, 5, 6]
    with pytest.raises(StepFailed, match=r"^step 1: Newton failed; also in 8 steps of 3.75 s$") as err:
        co_simulate(CLOCK, Chem(), Mech(longest=1.875), Act(), WEIGHTS, [Seen()])
    assert err.value.t == 30.0


class Leaders:
    """Two cells in rows 1 and 2, coordinated both; records which are coordinated at each step."""

    def __init__(self, used: list[list[bool]] | None = None, coordinated=(True, True), leads=None) -> None:
        self.coordinated, self.rows, self.used = np.array(coordinated), np.array([1, 2]), [] if used is None else used
        self.leads = [] if leads is None else leads

    def strain(self, t1, c, t0):
        self.used.append(self.coordinated.tolist())
        return np.zeros(1)

    def rate(self, t, c, t0):
        return np.zeros(1)

    def anchored(self, t1, t0):
        return None

    def reached(self, t1, t0):
        return np.ones(2, bool)

    def led_by(self, passes, lead):
        self.leads.append(lead)
        return Leaders(self.used, self.coordinated & passes, self.leads)


class Signal:
    """c4 = 1 and the SDF-1 signal ``s`` in both cells; polarised at ``t_p`` (None: never)."""

    def __init__(self, s, t_p=None) -> None:
        from llpmodel.coupling.run.sdf1source import CHANNELS, SIGNAL

        self.cells = np.zeros((len(CHANNELS), 2))
        self.cells[CHANNELS.index("c4")], self.cells[SIGNAL], self.t_p = 1.0, s, t_p

    def advance_to(self, t):
        return self.cells

    def latest(self):
        return self.cells

    def polarity_time(self):
        return self.t_p

    def signal_at(self, t0):
        from llpmodel.coupling.run.sdf1source import SIGNAL

        return self.cells[SIGNAL]


def led(clock: Schedule, chemistry: Signal, leads: list[int] | None = None) -> list[list[bool]]:
    act = Leaders(leads=leads)
    co_simulate(clock, chemistry, Mech(), act, CellWeights(np.ones(2), np.ones(2, bool)),
                [SimpleNamespace(handle=lambda v: None, finalize=lambda: None)])
    return act.used


def test_a_cell_with_the_signal_at_the_threshold_leads_and_the_threshold_is_one_half_by_default() -> None:
    # s = 0.5 in cell 1 (at the default threshold, 1/2: it leads), 0.49 in cell 2 (below: it does not)
    clock = Schedule(60.0, 2, 2, 60.0, sdf1_reading="leaders")
    assert clock.threshold == 0.5
    assert led(clock, Signal([0.5, 0.49], t_p=0.0)) == [[True, False]] * 4
    # a threshold of 0.45 lets both lead
    assert led(Schedule(60.0, 2, 2, 60.0, sdf1_reading="leaders", threshold=0.45), Signal([0.5, 0.49], 0.0)) == \
        [[True, True]] * 4


def test_the_leaders_are_chosen_in_the_window_a_counterfactual_polarity_time_ends() -> None:
    # windows of 60 s (two steps of 30 s); t0 = 60 s is the end of the first: the leaders lead from
    # its first step; t0 = 61 s, from the second window's
    clock = Schedule(60.0, 2, 2, 60.0, polarity_time=60.0, sdf1_reading="leaders")
    assert led(clock, Signal([0.8, 0.3])) == [[True, False]] * 4
    later = Schedule(60.0, 2, 2, 60.0, polarity_time=61.0, sdf1_reading="leaders")
    assert led(later, Signal([0.8, 0.3])) == [[True, True]] * 2 + [[True, False]] * 2
    # never polarised: no leaders are chosen; no SDF-1 reading: none either
    assert led(Schedule(60.0, 2, 2, 60.0, sdf1_reading="leaders"), Signal([0.8, 0.3])) == [[True, True]] * 4
    assert led(Schedule(60.0, 2, 2, 60.0, polarity_time=0.0), Signal([0.8, 0.3])) == [[True, True]] * 4


def test_the_wave_starts_at_the_row_of_highest_signal() -> None:
    # row 1 reads 0.3, row 2 0.8: the lead row is 2, chosen once per window (two windows)
    leads: list[int] = []
    led(Schedule(60.0, 2, 2, 60.0, sdf1_reading="leaders"), Signal([0.3, 0.8], t_p=0.0), leads)
    assert leads == [2, 2]
    leads.clear()
    led(Schedule(60.0, 2, 2, 60.0, sdf1_reading="leaders"), Signal([0.8, 0.3], t_p=0.0), leads)
    assert leads == [1, 1]
