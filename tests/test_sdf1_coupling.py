"""SDF-1 in the coupled loop (coupling/run/sdf1source.py, coupling/llp/sdf1reading.py, coupling/run/coupled.py):
the exchanges both ways, the readings, a resume, and the four-species runs left as they were."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from llpmodel.chem.model import SPECIES
from llpmodel.chem.sdf1 import SDF1, SDF1Coefficients
from llpmodel.chem.stepping import StepControl
from llpmodel.coupling.cases.runcase import CASES_DIR, load_run_case
from llpmodel.coupling.llp.activation import ActivationConfig, ActiveStrain
from llpmodel.coupling.llp.geometry import LLPLayout
from llpmodel.coupling.llp.sdf1reading import lead_row
from llpmodel.coupling.llp.stripe import stripe_grid
from llpmodel.coupling.run.coupled import CellWeights, Schedule, co_simulate
from llpmodel.coupling.run.sdf1source import CHANNELS, SIGNAL, SDF1Source
from llpmodel.mech.quasistatic import StepInfo

LAYOUT = LLPLayout(L=90.0, l=30.0, rc=5.0, lf=2.0, lr=2.0, n_front_rows=5)
C4, C7 = SPECIES.index("c4"), SPECIES.index("c7")


class Species:
    """The four species of every cell: c4 = 1 in the front rows, 0.2 behind; c7 the other way round."""

    def __init__(self) -> None:
        self.front = np.isin(LAYOUT.rows, list(LAYOUT.front_rows))
        self.asked: list[float] = []

    def advance_to(self, t):
        self.asked.append(t)
        return self.latest()

    def latest(self):
        out = np.zeros((len(SPECIES), LAYOUT.n_cells))
        out[C4] = np.where(self.front, 1.0, 0.2)
        out[C7] = np.where(self.front, 0.0, 1.0)
        return out

    def polarity_time(self):
        return None

    def fields(self, t):
        return np.full((len(SPECIES), LAYOUT.n_cells), t)

    def state(self):
        return {"kind": "fake", "asked": list(self.asked)}

    def restore(self, state):
        self.asked = list(state["asked"])


def _source(positions: list[float]) -> tuple[SDF1Source, list]:
    """An SDF-1 source on a coarse stripe whose LLP centroid is at x = positions[k] at its k-th call."""
    stripe = stripe_grid(LAYOUT, 40.0, 5.0, 60.0)
    solver = SDF1(stripe.mesh, SDF1Coefficients(D=1.0, supply=2.8e-5, k7=2.8e-4, k4=2.8e-5))
    exposed = []
    expose = solver.expose
    solver.expose = lambda c4, c7, v: (exposed.append((c4.copy(), c7.copy(), v)), expose(c4, c7, v))
    calls = iter(positions)
    # the cells' centres, moved inside the ellipse's width, stand for the chemistry's triangles
    centroids = LAYOUT.centres * [1.0, 29.0 / 35.0]
    mean = np.eye(LAYOUT.n_cells)
    src = SDF1Source(Species(), solver, stripe, StepControl(dt_initial=60.0, dt_max=600.0, tolerance=1e-3),
                     lambda: np.array([next(calls), 0.0]), centroids, mean, np.array([0.0, 1200.0]))
    return src, exposed


def test_s_sees_the_velocity_of_the_last_window_the_mechanics_crossed_and_the_receptors_at_the_next_time() -> None:
    """Calls at 0, 600, 1200 s find the mechanics at 0, 0, 600 s (centroid 0, 0, 6 µm): S crosses
    [0, 600] at v = 0 and [600, 1200] at 6 µm / 600 s."""
    src, exposed = _source([0.0, 0.0, 6.0])
    for t in (0.0, 600.0, 1200.0):
        src.advance_to(t)
    assert [e[2] for e in exposed] == [(0.0, 0.0), (0.01, 0.0)]
    c4_grid, c7_grid = exposed[0][0], exposed[0][1]
    inside = src.stripe.cell >= 0
    assert set(np.unique(c4_grid[inside])) == {0.2, 1.0} and np.all(c4_grid[~inside] == 0.0)
    assert np.all(c7_grid[~inside] == 0.0) and c7_grid.max() == 1.0
    rows = src.latest()
    assert rows.shape == (len(CHANNELS), LAYOUT.n_cells)
    assert rows[SIGNAL] == pytest.approx(rows[C4] * rows[CHANNELS.index("S")])
    # the rear's Cxcr7b takes more than the front's Cxcr4b: S lower at the rear
    front = np.isin(LAYOUT.rows, list(LAYOUT.front_rows))
    S = rows[CHANNELS.index("S")]
    assert S[front].mean() > S[~front].mean() + 0.02
    # snapshots at 0 and 1200 s only
    assert sorted(src._fields) == [0.0, 1200.0]


def test_a_resumed_source_gives_the_same_numbers_as_one_that_ran_through() -> None:
    through, _ = _source([0.0, 0.0, 6.0, 13.0])
    for t in (0.0, 600.0, 1200.0, 1800.0):
        through.advance_to(t)
    first, _ = _source([0.0, 0.0])
    for t in (0.0, 600.0):
        first.advance_to(t)
    saved = first.state()
    resumed, _ = _source([6.0, 13.0])
    resumed.restore(saved)
    for t in (1200.0, 1800.0):
        resumed.advance_to(t)
    assert np.array_equal(resumed.latest(), through.latest())
    assert np.array_equal(resumed.velocity, through.velocity)
    assert np.array_equal(resumed.signal_at(900.0), through.signal_at(900.0))


def test_a_reading_cannot_change_once_registered() -> None:
    from dataclasses import FrozenInstanceError

    from llpmodel.coupling.llp.sdf1reading import SDF1_READINGS

    with pytest.raises(FrozenInstanceError):
        SDF1_READINGS["strain"].leaders = True


def test_the_source_names_its_fields_the_four_species_then_s() -> None:
    assert SDF1Source.field_names == (*SPECIES, "S")


def test_v_is_the_centroid_s_displacement_over_the_window_wherever_the_llp_starts() -> None:
    """Centroid at 5, 5, 11 µm: v = 0 over the first two windows, then 6 µm / 600 s; asked again at the same
    time, v and the exposure are kept (no 0 / 0)."""
    src, exposed = _source([5.0, 5.0, 11.0, 11.0])
    for t in (0.0, 600.0, 1200.0, 1200.0):
        src.advance_to(t)
    assert [e[2] for e in exposed] == [(0.0, 0.0), (0.01, 0.0)]
    assert np.array_equal(src.velocity, [0.01, 0.0])
    assert [v.shape for _, v, _ in src.history] == [(2,)] * 4


def test_s_crosses_the_first_window_from_t_0() -> None:
    """The source's S at 600 s is a stand-alone solver's, stepped from 0 s under the same control."""
    from llpmodel.chem.stepping import Stepper

    src, exposed = _source([0.0, 0.0])
    for t in (0.0, 600.0):
        src.advance_to(t)
    alone = SDF1(src.stripe.mesh, SDF1Coefficients(D=1.0, supply=2.8e-5, k7=2.8e-4, k4=2.8e-5))
    alone.expose(*exposed[0])
    Stepper(alone, 0.0, StepControl(dt_initial=60.0, dt_max=600.0, tolerance=1e-3)).advance_to(600.0)
    assert np.array_equal(np.asarray(alone.S.value), np.asarray(src.solver.S.value))


def test_the_history_latest_signal_and_snapshots_are_those_of_their_own_times() -> None:
    src, _ = _source([0.0, 0.0, 6.0])
    out = {t: src.advance_to(t).copy() for t in (0.0, 600.0, 1200.0)}
    assert np.array_equal(src.latest(), out[1200.0])
    assert np.array_equal(src.signal_at(600.0), out[600.0][SIGNAL])
    assert not np.array_equal(out[600.0][SIGNAL], out[1200.0][SIGNAL])
    t, _, axis = src.history[-1]
    assert t == 1200.0 and np.array_equal(axis, np.asarray(src.solver.S.value)[src.stripe.axis()])
    # a snapshot: the four species' fields, then S at the triangles (here the cells' centres: their S)
    fields = src.fields(1200.0)
    assert fields.shape == (len(SPECIES) + 1, LAYOUT.n_cells)
    assert np.all(fields[:len(SPECIES)] == 1200.0)
    assert np.array_equal(fields[-1], out[1200.0][CHANNELS.index("S")])


def test_with_sdf1_builds_the_case_s_stripe_solver_and_step_control() -> None:
    import math

    from llpmodel.coupling.run.sdf1source import with_sdf1

    case = load_run_case(CASES_DIR / "sdf1" / "wt.toml")
    cfg, layout = case.sdf1, case.mech.geometry.layout()
    triangles = SimpleNamespace(centroids=layout.centres, cell_id=np.arange(layout.n_cells),
                                areas=np.ones(layout.n_cells))
    src = with_sdf1(case, Species(), triangles, layout.n_cells, lambda: np.zeros(2), np.array([0.0]))
    assert src.stripe.nx == math.ceil(2.0 * (layout.L + cfg.margin) / cfg.mesh_size)
    assert src.stripe.ny == math.ceil(cfg.width / cfg.mesh_size)
    assert src.solver.coefficients == cfg.coefficients
    assert np.all(np.asarray(src.solver.S.value) == cfg.initial)
    assert np.array_equal(src.solver.held, src.stripe.ends)
    assert src.solver.solver.tolerance == case.chem.linear_tolerance
    assert src.stepper.control == cfg.control(case.coupling.sync_interval)


def test_the_lead_row_is_the_row_of_highest_mean_signal_and_the_bow_most_of_equals() -> None:
    areas = np.ones(LAYOUT.n_cells)
    s = np.where(LAYOUT.rows == 7, 0.9, 0.1)
    assert lead_row(s, LAYOUT.rows, areas) == 7
    assert lead_row(np.ones(LAYOUT.n_cells), LAYOUT.rows, areas) == LAYOUT.n_rows
    # an area-weighted mean: a large low cell outweighs a small high one
    s = np.where(LAYOUT.rows == 3, 0.5, 0.0)
    s[np.flatnonzero(LAYOUT.rows == 4)[0]] = 1.0
    weights = np.where(LAYOUT.rows == 4, 0.01, 1.0)
    assert lead_row(s, LAYOUT.rows, weights) == 3


def test_led_by_narrows_the_coordinated_cells_and_moves_the_wave_origin() -> None:
    act = ActiveStrain(LAYOUT, ActivationConfig(coordinated_rows=tuple(range(10, 19))))
    passes = LAYOUT.rows >= 15
    led = act.led_by(passes, 16)
    assert np.array_equal(led.coordinated, act.coordinated & passes)
    assert np.array_equal(led.rank, np.abs(LAYOUT.rows - 16))
    assert np.array_equal(act.rank, np.abs(LAYOUT.rows - LAYOUT.n_rows))     # the original is left alone
    assert np.array_equal(led.alpha_uc, act.alpha_uc)


class Act:
    """Records the c4 each step is scaled by and which cells are coordinated."""

    def __init__(self, n: int) -> None:
        self.coordinated = np.ones(n, bool)
        self.rows = np.arange(1, n + 1)
        self.rank = np.zeros(n)
        self.used: list[tuple[list[float], list[bool]]] = []

    def strain(self, t1, c, t0):
        self.used.append((c.tolist(), self.coordinated.tolist()))
        return np.zeros(1)

    def rate(self, t, c, t0):
        return np.zeros(1)

    def anchored(self, t1, t0):
        return None

    def reached(self, t1, t0):
        return np.ones(len(self.coordinated), bool)

    def led_by(self, passes, lead):
        other = Act(len(self.coordinated))
        other.coordinated = self.coordinated & passes
        other.used = self.used
        other.lead = lead
        return other


class Channels:
    """Two cells: c4 = (1, 1), s = (0.8, 0.3); polarised from t = 0."""

    def advance_to(self, t):
        return self.latest()

    def latest(self):
        out = np.zeros((len(CHANNELS), 2))
        out[C4] = 1.0
        out[SIGNAL] = [0.8, 0.3]
        return out

    def polarity_time(self):
        return 0.0

    def signal_at(self, t0):
        return self.latest()[SIGNAL]


class Mech:
    invariants = (np.zeros(1), np.zeros(1))

    def step(self, dt, ea, rates, anchored=None):
        return StepInfo(1, np.zeros(2), 0.0, None)


@pytest.mark.parametrize("reading, c4, coordinated", [
    ("strain", [0.8, 0.3], [True, True]),
    ("leaders", [1.0, 1.0], [True, False]),
    ("strain_and_leaders", [0.8, 0.3], [True, False]),
    (None, [1.0, 1.0], [True, True]),
])
def test_the_sdf1_readings_put_s_in_eq31_or_choose_the_leaders(reading, c4, coordinated) -> None:
    act = Act(2)
    clock = Schedule(60.0, 2, 2, 60.0, sdf1_reading=reading, threshold=0.5)
    co_simulate(clock, Channels(), Mech(), act, CellWeights(np.ones(2), np.ones(2, bool)),
                [SimpleNamespace(handle=lambda v: None, finalize=lambda: None)])
    assert act.used[-1] == (c4, coordinated)


#: Half an hour of the Fig. 5 front-leader case (below) as the code made it before SDF-1 existed
#: (commit d7b0f2f, on an AMD EPYC with AVX-512, numpy's OpenBLAS and MKL PARDISO)
BEFORE_SDF1 = Path(__file__).parent / "data" / "leaders_front_half_hour_d7b0f2f.json"


def test_four_species_runs_are_the_code_before_sdf1s_to_another_machines_rounding() -> None:
    """Half an hour of the Fig. 5 front-leader case, polarised at 10 min (the wave runs), at h = 3 µm,
    against :data:`BEFORE_SDF1`.  Not bit for bit: another machine's rounding (BLAS kernels, SIMD
    width) takes the mechanics' quasi-Newton another way to the same tolerance.  Measured on the
    machine that made the file, with OpenBLAS's SSE3 kernels, MKL's SSE4.2 path and numba's generic
    CPU: 50 factorisations instead of 47, the bow 0.0087 µm off (of 97), the centroid 0.0003 µm,
    the stresses 0.14 % (ECM), the mean pressure 0.38 Pa (of stresses near 500 Pa), the alignments
    0.0003; the chemistry, which has no Newton path, 2e-13.  The bounds below are about five to ten
    times those.  What they still see, measured: alpha_c 1 % larger (2.02 µm) moves the bow 0.094 µm
    (twice its bound) and the LLP's stress 0.55 %.  The bit-for-bit check of the same claim, both
    sides on one machine: ``python benchmarks/unchanged.py --before d7b0f2f``."""
    from llpmodel.coupling.run.coupledrun import run_coupled

    path = CASES_DIR / "run" / "leaders_front.toml"
    raw = tomllib.loads(path.read_text())
    raw.setdefault("coupling", {})["polarity_time"] = "600 s"
    case = load_run_case(path, data=raw).with_overrides(hours=0.5, mesh_size=3.0)
    assert case.sdf1 is None and "sdf1" not in case.resolved()
    s = run_coupled(case, None, progress=False, use_cache=False).summary
    before = json.loads(BEFORE_SDF1.read_text())
    assert s["polarity"]["time_h"] == before["polarity_time_h"]
    for key in ("bow_x_um", "centroid_x_um"):
        np.testing.assert_allclose(s[key], before[key], rtol=0, atol=0.05, err_msg=key)
    now, then = s["per_cycle"], before["per_cycle"]
    assert sorted(now) == sorted(then)
    assert now["t_s"] == then["t_s"] and now["coordinated_fraction"] == then["coordinated_fraction"]
    np.testing.assert_allclose(now["c4_mean"], then["c4_mean"], rtol=1e-9)
    for key in ("von_mises_cells", "von_mises_ecm", "von_mises_llp"):
        np.testing.assert_allclose(now[key], then[key], rtol=1e-2, err_msg=key)
    np.testing.assert_allclose(now["pressure_llp"], then["pressure_llp"], rtol=0, atol=2.0)
    for key in ("alignment_axis", "alignment_x"):
        np.testing.assert_allclose(now[key], then[key], rtol=0, atol=2e-3, err_msg=key)


def test_an_sdf1_run_stopped_after_a_checkpoint_resumes_bit_identical(tmp_path) -> None:
    """Six cycles meeting every cycle, polarised at 90 s, on a coarse stripe: stopped in cycle 5 after the
    checkpoint of cycle 4 and resumed, the run's summary (S's numbers with it) and fields equal the
    uninterrupted run's."""
    from llpmodel.coupling.run.coupledrun import run_coupled

    from .test_checkpoint import assert_same, run_whole_and_stopped

    path = CASES_DIR / "sdf1" / "wt.toml"
    raw = tomllib.loads(path.read_text())
    raw["coupling"] |= {"sync_interval": "60 s", "polarity_time": "90 s"}
    raw["sdf1"] |= {"margin": "30 um", "mesh_size": "5 um"}
    case = load_run_case(path, data=raw).with_overrides(hours=0.1, mesh_size=2.0)
    stopped, _, payload = run_whole_and_stopped(case, tmp_path)
    assert payload["step"] == 4 * case.mech.run.steps_per_cycle and payload["parts"]["chemistry"]["kind"] == "sdf1"
    run_coupled(case, stopped, progress=False, use_cache=False, checkpoint_every=2, resume=True)
    assert_same(tmp_path / "whole" / "wt", stopped / "wt")
    whole = np.load(tmp_path / "whole" / "wt" / "sdf1.npz")
    again = np.load(stopped / "wt" / "sdf1.npz")
    assert all(np.array_equal(whole[k], again[k]) for k in whole.files)
