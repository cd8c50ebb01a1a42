"""The coupled run: chemistry and mechanics advanced together (co-simulation).

Both solvers meet at synchronisation times t_0 = 0, t_1, ... (default: every
10 min, ledger X2).  Before the mechanics crosses the window [t_k, t_k+1]
the chemistry is advanced to t_k+1 with its own error-controlled steps
(:class:`llpmodel.chem.stepping.Stepper`; they land on the synchronisation times,
never on the mechanics' 3.75-s steps).  Inside the window, per-cell c4 is
interpolated linearly in time between the two synchronisation states, and
at every mechanics step the coupling evaluates:

1. the latched polarity (Eq. 30, the case's reading, ledger P2) -> hc / huc:
   its time t_p, or the case's counterfactual time;
2. the wave's start time t0 = t_p (the wave starts at the leading row: the
   bow, or the stern for reversed polarity, ledger A4); before t0 every cell
   is uncoordinated, and an embryo that never polarises stays so all day;
3. each cell's active strain, Eq. 31, scaled by the case's c4 reading
   (ledger A5), and its rates at both ends of the step (Eq. 6's grips).

With SDF-1 (a source with the rows of coupling/run/sdf1source.py) the case's
SDF-1 reading (ledger D5) puts each cell's signal s = c4 S in Eq. 31 in place
of c4, or, once per window from s at the window's start, lets only the cells
with s at or past the threshold coordinate, the wave starting at the row of
highest s when it starts; or both.

A step that no Newton strategy can take is taken again as two half steps
(the activation evaluated at the middle), and so on down to
1/2**:data:`MAX_HALVINGS` of it, before the run fails: a run that never
needs it is the same to the last bit.

Trackers see every mechanics step (:class:`StepView`) and own all output.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Protocol

import numpy as np

from llpmodel.chem.model import SPECIES
from llpmodel.coupling.llp.activation import ActiveStrain
from llpmodel.coupling.llp.c4reading import C4_READINGS
from llpmodel.coupling.llp.sdf1reading import SDF1_READINGS, lead_row
from llpmodel.coupling.run.chemsource import ChemistrySource
from llpmodel.coupling.run.sdf1source import SIGNAL
from llpmodel.mech.quasistatic import QuasiStatic, StepFailed, StepInfo

C4 = SPECIES.index("c4")
#: how often a mechanics step that fails is halved before the run fails
MAX_HALVINGS = 3


@dataclass(frozen=True)
class Schedule:
    """The loop's clock (s) and its coupling choices."""

    period: float
    steps_per_cycle: int
    cycles: int
    sync_interval: float
    c4_reading: str = "per_cell"
    #: counterfactual polarity time; None: the chemistry's latch
    polarity_time: float | None = None
    #: how the cells read SDF-1 (coupling/llp/sdf1reading.py); None: no SDF-1
    sdf1_reading: str | None = None
    #: the signal s a cell needs to lead (reading "leaders")
    threshold: float = 0.5


#: the relative residual of accepted states that healthy runs stay below, audited once a cycle
#: (llpmodel.mech.quasistatic.StepInfo.audited): 0.034 at most in the shipped wild-type day (docs/mechanics.md)
HEALTHY_RESIDUAL = 0.04
#: past it an accepted state is no equilibrium and the run fails at that step: a Newton tolerance of
#: 1 µm reaches 0.39 in 3 cycles, an E_se of 1e-6 Pa 5.9e3 (tests/test_faults.py)
SUSPECT_RESIDUAL = 0.1


@dataclass(frozen=True)
class CellWeights:
    """Per-cell area (µm², on the mechanics mesh) and front mask, for the LLP- and front-mean readings."""

    areas: np.ndarray
    front: np.ndarray


@dataclass
class StepView:
    """The state after mechanics step ``k`` (time ``t``, s), as trackers see it."""

    k: int
    t: float
    qs: QuasiStatic
    info: StepInfo
    von_mises: np.ndarray          # per triangle (kPa)
    trace: np.ndarray              # of the Cauchy stress, per triangle (kPa)
    c4: np.ndarray                 # the c4 that scaled each cell's strain (after the reading)
    coordinated: np.ndarray        # cells moving by the coordinated law at t
    polarity_time: float | None    # t0 of the wave (s), None while not (yet) polarised
    end_of_cycle: bool
    end_of_window: bool            # a synchronisation time: the chemistry is exactly at t

    @cached_property
    def sigma(self) -> np.ndarray:
        """Cauchy stress per triangle (kPa), formed only where a tracker asks (snapshots, cycle ends)."""
        return self.qs.sigma


class StepTracker(Protocol):
    def handle(self, view: StepView) -> None: ...

    def finalize(self) -> None: ...


def _advance(qs: QuasiStatic, act: ActiveStrain, c4_at, t0: float | None, t: float, t1: float, dt: float,
             c0: np.ndarray, c1: np.ndarray, halvings: int) -> StepInfo:
    """The mechanics from t to t1 = t + dt (Eqs 5-7), c4 being c0 and c1 there; as two half steps
    where Newton fails."""
    try:
        return qs.step(dt, act.strain(t1, c1, t0), np.stack([act.rate(t, c0, t0), act.rate(t1, c1, t0)]),
                       anchored=act.anchored(t1, t0))
    except StepFailed as err:
        if halvings == MAX_HALVINGS:
            raise StepFailed(f"{err}; also in {2**MAX_HALVINGS} steps of {dt:.3g} s") from None
    middle = t + 0.5 * dt
    cm = c4_at(middle)
    first = _advance(qs, act, c4_at, t0, t, middle, 0.5 * dt, c0, cm, halvings + 1)
    second = _advance(qs, act, c4_at, t0, middle, t1, 0.5 * dt, cm, c1, halvings + 1)
    audits = [i.audited for i in (first, second) if i.audited is not None]
    return StepInfo(first.iterations + second.iterations, first.translation + second.translation,
                    first.rotation + second.rotation, max(audits) if audits else None)


def co_simulate(clock: Schedule, chemistry: ChemistrySource, qs: QuasiStatic, act: ActiveStrain,
                weights: CellWeights, trackers: Sequence[StepTracker], start: int = 0) -> None:
    """Advance both solvers over ``clock``'s cycles; every tracker sees every mechanics step.

    ``start``: the mechanics steps already taken, at a synchronisation time (a run resumed
    from a checkpoint, :mod:`llpmodel.coupling.run.checkpoint`, whose parts are restored to that step).
    """
    n = clock.steps_per_cycle
    dt = clock.period / n
    window = round(clock.sync_interval / clock.period) * n          # mechanics steps per window
    total = clock.cycles * n
    reading = C4_READINGS[clock.c4_reading]
    fixed = clock.polarity_time
    sdf1 = None if clock.sdf1_reading is None else SDF1_READINGS[clock.sdf1_reading]
    row = SIGNAL if sdf1 is not None and sdf1.strain else C4

    def c4_at(t: float) -> np.ndarray:
        tau = (t - t_start) / clock.sync_interval
        # a cell whose c4 did not change keeps exactly it (the interpolation would round it)
        c4 = np.where(c_start == c_end, c_start, (1.0 - tau) * c_start + tau * c_end)
        return reading(c4, weights.areas, weights.front)

    if start % window:
        raise ValueError(f"a run resumes at a synchronisation time, not at step {start}")
    cells = chemistry.advance_to(0.0) if start == 0 else chemistry.latest()
    c_end = cells[row]
    t_start = 0.0
    active = act
    try:
        for k in range(start + 1, total + 1):
            t, t1 = (k - 1) * dt, k * dt
            if (k - 1) % window == 0:
                t_start, c_start, s_start = t, c_end, cells[SIGNAL] if sdf1 is not None else None
                cells = chemistry.advance_to(t + clock.sync_interval)
                c_end = cells[row]
                t0 = fixed if fixed is not None else chemistry.polarity_time()
                # a counterfactual t0 is known before the chemistry reaches it; the lead row comes from s then
                if sdf1 is not None and sdf1.leaders and t0 is not None and t0 <= t + clock.sync_interval:
                    lead = lead_row(chemistry.signal_at(t0), act.rows, weights.areas)
                    active = act.led_by(s_start >= clock.threshold, lead)
            c1 = c4_at(t1)
            try:
                info = _advance(qs, active, c4_at, t0, t, t1, dt, c4_at(t), c1, 0)
            except StepFailed as err:
                raise StepFailed(f"step {k}: {err}", t1) from None
            if info.audited is not None and info.audited > SUSPECT_RESIDUAL:
                # not an equilibrium: the run fails here rather than carry it (and report it) as a result
                raise StepFailed(f"step {k}: the accepted state is far from equilibrium (relative residual "
                                 f"{info.audited:.3g}; healthy runs stay below {HEALTHY_RESIDUAL:g}, a run fails "
                                 f"above {SUSPECT_RESIDUAL:g})", t1)
            coordinated = (active.coordinated & active.reached(t1, t0) if t0 is not None
                           else np.zeros_like(act.coordinated))
            view = StepView(k, t1, qs, info, *qs.invariants, c1, coordinated, t0,
                            k % n == 0, k % window == 0)
            for tracker in trackers:
                tracker.handle(view)
    finally:
        for tracker in trackers:
            tracker.finalize()
