"""The trackers that turn mechanics steps into the numbers a user reads (coupling/run/steptrackers.py),
on hand-made steps whose means, alignments and counts are worked out by hand in each test.

A fake step (:func:`view`) carries only what the trackers read; every expectation below is
arithmetic on those inputs, not a value taken from a run.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from llpmodel.chem.model import SPECIES
from llpmodel.coupling.run.coupled import StepView
from llpmodel.coupling.run.steptrackers import MovieFrames, Progress, Series, Snapshots, StressReadings, on_triangles


def view(k: int, t: float, *, vm=(0.0, 0.0, 0.0), trace=(0.0, 0.0, 0.0), sigma=None, u=None, x=None,
         centroid=(0.0, 0.0), c4=(1.0,), coordinated=(False,), polarity=None, end_of_cycle=False,
         end_of_window=False, iterations=1, audited=None) -> StepView:
    qs = SimpleNamespace(u=np.zeros(6) if u is None else np.asarray(u, float),
                         x=np.zeros((3, 2)) if x is None else np.asarray(x, float),
                         centroid=np.asarray(centroid, float),
                         sigma=np.zeros((3, 2, 2)) if sigma is None else np.asarray(sigma, float))
    info = SimpleNamespace(iterations=iterations, audited=audited)
    return StepView(k, t, qs, info, np.asarray(vm, float), np.asarray(trace, float), np.asarray(c4, float),
                    np.asarray(coordinated, bool), polarity, end_of_cycle, end_of_window)


AREAS = np.array([1.0, 2.0, 3.0])
IS_CELL = np.array([True, True, False])
#: sxx = 2 (along x); sxy = 1 (principal axes at 45°); syy = 3 (along y)
SIGMA = np.array([[[2.0, 0.0], [0.0, 0.0]], [[0.0, 1.0], [1.0, 0.0]], [[0.0, 0.0], [0.0, 3.0]]])


def test_stress_readings_are_area_means_over_llp_cells_and_ecm_per_step_cycle_and_run() -> None:
    r = StressReadings(AREAS, IS_CELL, steps_per_cycle=2)
    # step 1: von Mises 1, 2, 3 kPa: LLP (1 + 4 + 9) / 6, cells (1 + 4) / 3, ECM 3 (kPa);
    # trace 2, 4, -6 kPa: pressure -(1/2)(2 + 8 - 18) / 6 kPa = 2/3 kPa
    r.handle(view(1, 60.0, vm=(1.0, 2.0, 3.0), trace=(2.0, 4.0, -6.0)))
    assert r.last == pytest.approx({"von_mises_llp": 14000 / 6, "von_mises_cells": 5000 / 3,
                                    "von_mises_ecm": 3000.0, "pressure_llp": 2000 / 3})
    assert r.per_cycle["t_s"] == []                     # not the end of a cycle
    # step 2, end of the first cycle: every stress 3 kPa, no trace
    r.handle(view(2, 120.0, vm=(3.0, 3.0, 3.0), sigma=SIGMA, c4=(0.2, 0.4), coordinated=(1, 0, 1, 1),
                  end_of_cycle=True))
    pc = r.per_cycle
    assert pc["t_s"] == [120.0]
    assert pc["von_mises_llp"] == pytest.approx([(14000 / 6 + 3000) / 2])
    assert pc["von_mises_cells"] == pytest.approx([(5000 / 3 + 3000) / 2])
    assert pc["von_mises_ecm"] == pytest.approx([3000.0])
    assert pc["pressure_llp"] == pytest.approx([1000 / 3])
    # sxx - syy = 2, 0, -3; sqrt((sxx - syy)² + 4 sxy²) = 2, 2, 3; area weights 1, 2, 3
    assert pc["alignment_axis"] == pytest.approx([(2 + 0 + 9) / (2 + 4 + 9)])
    assert pc["alignment_x"] == pytest.approx([(2 - 9) / (2 + 4 + 9)])
    assert pc["coordinated_fraction"] == [0.75] and pc["c4_mean"] == pytest.approx([0.3])
    # steps 3 and 4, the second cycle: 6 kPa then 0, pressure from trace -4 then 0
    r.handle(view(3, 180.0, vm=(6.0, 6.0, 6.0), trace=(-4.0, -4.0, -4.0)))
    r.handle(view(4, 240.0, end_of_cycle=True))          # zero stress: no spread, alignments 0
    assert pc["von_mises_llp"] == pytest.approx([(14000 / 6 + 3000) / 2, 3000.0])    # the cycle sum restarted
    assert pc["pressure_llp"] == pytest.approx([1000 / 3, 1000.0])
    assert pc["alignment_axis"][1] == 0.0 and pc["alignment_x"][1] == 0.0
    s = r.summary()
    assert s["von_mises_llp"] == pytest.approx(
        {"run_mean_pa": (14000 / 6 + 3000 + 6000 + 0) / 4, "last_cycle_pa": 3000.0, "end_pa": 0.0})
    assert s["von_mises_ecm"] == pytest.approx({"run_mean_pa": 12000 / 4, "last_cycle_pa": 3000.0, "end_pa": 0.0})
    assert s["pressure_llp"]["run_mean_pa"] == pytest.approx((2000 / 3 + 0 + 2000 + 0) / 4)
    assert set(s) == set(StressReadings.NAMES)


def test_stress_readings_before_any_cycle_and_before_any_step() -> None:
    empty = StressReadings(AREAS, IS_CELL, steps_per_cycle=2).summary()
    assert empty["von_mises_llp"] == {"run_mean_pa": 0.0, "last_cycle_pa": None, "end_pa": None}
    one = StressReadings(AREAS, IS_CELL, steps_per_cycle=2)
    one.handle(view(1, 60.0, vm=(2.0, 2.0, 2.0)))
    assert one.summary()["von_mises_cells"] == pytest.approx({"run_mean_pa": 2000.0, "last_cycle_pa": None,
                                                               "end_pa": 2000.0})


def test_series_reads_the_bow_node_the_centroid_and_the_area_mean_stress() -> None:
    X = np.array([[0.0, 0.0], [5.0, 1.0], [2.0, 3.0]])
    s = Series(1, X, AREAS, centroid_x=2.5)
    assert s.data == {"t_s": [0.0], "bow_x_um": [5.0], "centroid_x_um": [2.5], "mean_stress_pa": [0.0]}
    # node 1's x displacement is u[2]; u[3] is its y
    s.handle(view(1, 60.0, vm=(1.0, 2.0, 3.0), u=[9, 9, 0.5, 7, 9, 9], centroid=(3.0, 8.0), iterations=4))
    s.handle(view(2, 120.0, u=[0, 0, 1.5, 0, 0, 0], centroid=(4.0, 0.0), iterations=2, audited=0.02))
    assert s.data["t_s"] == [0.0, 60.0, 120.0]
    assert s.data["bow_x_um"] == [5.0, 5.5, 6.5]
    assert s.data["centroid_x_um"] == [2.5, 3.0, 4.0]
    assert s.data["mean_stress_pa"] == pytest.approx([0.0, 14000 / 6, 0.0])
    assert s.iterations == [4, 2] and s.audits == [0.02]
    qs = SimpleNamespace(factorisations=3, retries=1)
    newton = s.newton(qs)
    assert {k: newton[k] for k in ("iterations_mean", "iterations_max", "residual_max", "factorisations",
                                   "retries")} == {"iterations_mean": 3.0, "iterations_max": 4,
                                                   "residual_max": 0.02, "factorisations": 3, "retries": 1}


def test_newton_counts_of_no_step_and_the_largest_audited_residual() -> None:
    qs = SimpleNamespace(factorisations=0, retries=0)
    s = Series(0, np.zeros((1, 2)), np.ones(3), 0.0)
    none = s.newton(qs)
    assert none["iterations_mean"] is None and none["iterations_max"] is None and none["residual_max"] is None
    s.handle(view(1, 1.0, audited=0.05, iterations=1))
    s.handle(view(2, 2.0, iterations=6))                         # not audited: no residual
    s.handle(view(3, 3.0, audited=0.03, iterations=2))
    assert s.audits == [0.05, 0.03]
    newton = s.newton(qs)
    assert newton["residual_max"] == 0.05 and newton["iterations_max"] == 6 and newton["iterations_mean"] == 3.0


def test_movie_frames_every_nth_step() -> None:
    m = MovieFrames(every=3)
    for k in range(1, 8):
        m.handle(view(k, 10.0 * k, x=np.full((3, 2), k), c4=(k,), polarity=5.0))
    assert [f[0] for f in m.frames] == [30.0, 60.0]
    assert m.frames[0][1].dtype == np.float32 and m.frames[1][1][0, 0] == 6.0
    assert m.frames[1][2].tolist() == [6.0] and m.frames[1][3] == 5.0


def test_on_triangles_spreads_cell_values_and_fills_the_ecm() -> None:
    cell_id = np.array([-1, 0, 2, 2])
    assert np.array_equal(on_triangles([10.0, 20.0, 30.0], cell_id), [np.nan, 10.0, 30.0, 30.0], equal_nan=True)
    assert on_triangles([10.0, 20.0, 30.0], cell_id, 0.0).tolist() == [0.0, 10.0, 30.0, 30.0]


def test_snapshots_at_their_steps_with_the_principal_direction_and_the_species() -> None:
    species = np.arange(4 * 2, dtype=float).reshape(4, 2)       # per chemistry triangle, one row a species
    chemistry = SimpleNamespace(fields=lambda t: species * t, field_names=SPECIES)
    snap = Snapshots(None, np.zeros((3, 2)), np.array([[0, 1, 2]] * 3), np.array([0, 0, -1]), {2},
                     chemistry, transfer=lambda values: values[::-1])
    snap.handle(view(1, 1.0, sigma=SIGMA))
    assert snap.frames == []
    snap.handle(view(2, 2.0, sigma=SIGMA, vm=(4.0, 5.0, 6.0), c4=(0.5,), polarity=7.0))
    (f,) = snap.frames
    # 0.5 atan2(2 sxy, sxx - syy): along x, at 45°, along y
    assert f["angle"] == pytest.approx([0.0, np.pi / 4, np.pi / 2])
    assert f["t_s"] == 2.0 and f["von_mises"].tolist() == [4.0, 5.0, 6.0] and f["polarity_time"] == 7.0
    assert f["c4_cell"].tolist() == [0.5]
    # species rows W, F, c4, c7 at t = 2, then reversed by the transfer
    assert [f[name].tolist() for name in ("W", "F", "c4", "c7")] == [[2.0, 0.0], [6.0, 4.0], [10.0, 8.0],
                                                                     [14.0, 12.0]]
    assert snap.records == []            # no file: nothing kept for one
    bare = Snapshots(None, np.zeros((3, 2)), np.array([[0, 1, 2]]), np.array([0]), {1})
    bare.handle(view(1, 1.0))
    assert set(bare.frames[0]) == {"t_s", "x", "von_mises", "angle", "c4_cell", "polarity_time"}


def xdmf(path):
    """Every time of an XDMF time series (its stamp, point data, cell data) and its Information."""
    import xml.etree.ElementTree as ET

    import meshio

    with meshio.xdmf.TimeSeriesReader(str(path)) as reader:
        reader.read_points_cells()
        steps = [reader.read_data(k) for k in range(reader.num_steps)]
    info = {i.get("Name"): i.get("Value") for i in ET.parse(path).getroot().iter("Information")}
    return steps, info


def test_snapshots_write_the_records_to_xdmf(tmp_path) -> None:
    points = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    snap = Snapshots(tmp_path / "fields.xdmf", points, np.array([[0, 1, 2]]), np.array([1]), {1, 2})
    sigma = np.array([[[0.0, 1.0], [1.0, 0.0]]])
    for k in (1, 2):
        snap.handle(view(k, 10.0 * k, sigma=sigma, vm=(3.0,), u=[k, 0, 0, 2 * k, 0, 0], c4=(0.1, 0.7)))
    rec = snap.records[1][1:]
    assert rec[0]["displacement_um"].tolist() == [[2, 0, 0], [0, 4, 0], [0, 0, 0]]
    assert np.allclose(rec[1]["principal_direction"][0], [[np.sqrt(0.5), np.sqrt(0.5), 0.0]])     # at 45°
    assert rec[1]["c4_active"][0].tolist() == [0.7] and rec[1]["cell_id"][0].tolist() == [1.0]
    assert rec[1]["sigma_xy_kPa"][0].tolist() == [1.0] and rec[1]["sigma_xx_kPa"][0].tolist() == [0.0]
    snap.finalize()
    assert not (tmp_path / "fields.xdmf").exists()        # the loop's end writes nothing: the run does
    snap.write(np.array([0.2, 0.9]))
    steps, info = xdmf(tmp_path / "fields.xdmf")
    # t = 0 first: the reference configuration, unstressed, with the c4 of the first step's start
    assert [t for t, _, _ in steps] == [0.0, 10.0, 20.0]
    t0, points0, cells0 = steps[0]
    assert not points0["displacement_um"].any() and cells0["von_mises_kPa"][0].tolist() == [0.0]
    assert cells0["sigma_xy_kPa"][0].tolist() == [0.0] and cells0["c4_active"][0].tolist() == [0.9]
    assert cells0["principal_direction"][0].tolist() == [[1.0, 0.0, 0.0]] and cells0["cell_id"][0].tolist() == [1.0]
    assert steps[0][2].keys() == steps[2][2].keys()          # every time holds every field
    t, point_data, cell_data = steps[2]
    assert point_data["displacement_um"][1].tolist() == [0.0, 4.0, 0.0]
    assert cell_data["von_mises_kPa"][0].tolist() == [3.0]
    assert info == {"status": "complete"}


def test_a_failed_run_writes_what_was_computed_and_says_it_failed(tmp_path) -> None:
    """The snapshots taken before the failure, and the failure itself in the file (as in summary.json)."""
    snap = Snapshots(tmp_path / "fields.xdmf", np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]),
                     np.array([[0, 1, 2]]), np.array([0]), {1, 2, 3})
    snap.handle(view(1, 5.0, u=[0, 0, 1, 0, 0, 0]))
    snap.write(np.array([1.0]), "step 2: Newton failed (t = 10 s = 0.00 h)")
    steps, info = xdmf(tmp_path / "fields.xdmf")
    assert [t for t, _, _ in steps] == [0.0, 5.0] and steps[1][1]["displacement_um"][1].tolist() == [1.0, 0.0, 0.0]
    assert info == {"status": "failed", "error": "step 2: Newton failed (t = 10 s = 0.00 h)"}


def test_the_first_time_holds_the_initial_chemistry(tmp_path) -> None:
    species = np.arange(4 * 2, dtype=float).reshape(4, 2) + 1.0
    asked = []
    chemistry = SimpleNamespace(fields=lambda t: asked.append(t) or species * (t + 1.0), field_names=SPECIES)
    snap = Snapshots(tmp_path / "fields.xdmf", np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]),
                     np.array([[0, 1, 2], [0, 2, 1]]), np.array([0, -1]), {1}, chemistry,
                     transfer=lambda values: values[::-1])
    snap.handle(view(1, 60.0, sigma=np.zeros((2, 2, 2)), vm=(0.0, 0.0)))
    snap.write(np.array([0.3]))
    steps, _ = xdmf(tmp_path / "fields.xdmf")
    assert asked == [60.0, 0.0]
    # at t = 0 the species as the chemistry holds them then (rows W, F, c4, c7), transferred
    assert [steps[0][2][name][0].tolist() for name in ("W", "F", "c4", "c7")] == [[2.0, 1.0], [4.0, 3.0],
                                                                                  [6.0, 5.0], [8.0, 7.0]]
    assert steps[1][2]["c4"][0].tolist() == [366.0, 305.0]             # (6, 5) x 61 at t = 60 s
    assert steps[0][2]["c4_active"][0].tolist() == [0.3, 0.0]


def test_no_file_no_write(tmp_path) -> None:
    snap = Snapshots(None, np.zeros((3, 2)), np.array([[0, 1, 2]]), np.array([0]), {1},
                     SimpleNamespace(fields=lambda t: pytest.fail("no file: no fields asked for")))
    snap.write(np.array([1.0]), "failed")
    assert list(tmp_path.iterdir()) == []


def test_progress_counts_simulated_hours_and_shows_the_polarity_once_reached() -> None:
    p = Progress(3 * 3600.0, "wt", enabled=True)
    p.handle(view(1, 1800.0, polarity=5400.0))                # not the end of a cycle: nothing
    assert p.last == 0.0
    p.handle(view(2, 3600.0, polarity=5400.0, end_of_cycle=True))      # the latch is set for later
    assert p.last == 1.0 and p.bar.n == pytest.approx(1.0) and p.shown is None
    p.handle(view(3, 5400.0, polarity=5400.0, end_of_cycle=True))
    assert p.bar.n == pytest.approx(1.5) and p.shown == 5400.0 and "polarity at 1.50 h" in p.bar.postfix
    assert p.state() == {"last": 1.5, "shown": 5400.0}
    q = Progress(3 * 3600.0, "wt", enabled=True)
    q.restore(p.state())
    assert q.bar.n == pytest.approx(1.5) and q.shown == 5400.0 and "polarity at 1.50 h" in q.bar.postfix
    q.handle(view(4, 7200.0, polarity=3600.0, end_of_cycle=True))      # shown once: kept
    assert q.bar.n == pytest.approx(2.0) and q.shown == 5400.0
    p.finalize()
    q.finalize()
    assert Progress(3600.0, "x", enabled=False).bar.disable
    assert Progress(1.23456789 * 3600.0, "x", enabled=False).bar.total == 1.2346       # hours, to 4 places


def test_each_tracker_checkpoints_what_it_has_gathered_and_takes_it_back() -> None:
    series = Series(0, np.zeros((1, 2)), np.ones(3), 0.0)
    series.handle(view(1, 60.0, vm=(1.0, 1.0, 1.0), iterations=3, audited=0.01))
    readings = StressReadings(AREAS, IS_CELL, steps_per_cycle=1)
    readings.handle(view(1, 60.0, vm=(1.0, 2.0, 3.0), end_of_cycle=True))
    snaps = Snapshots(None, np.zeros((3, 2)), np.array([[0, 1, 2]]), np.array([0]), {1})
    snaps.handle(view(1, 60.0))
    movie = MovieFrames(every=1)
    movie.handle(view(1, 60.0))
    names = {Series: {"data", "iterations", "audits"}, StressReadings: {"sums", "cycle", "steps", "per_cycle", "last"},
             Snapshots: {"frames", "records"}, MovieFrames: {"frames"}}
    fresh = {Series: Series(0, np.zeros((1, 2)), np.ones(3), 0.0), StressReadings: StressReadings(AREAS, IS_CELL, 1),
             Snapshots: Snapshots(None, np.zeros((3, 2)), np.array([[0, 1, 2]]), np.array([0]), {1}),
             MovieFrames: MovieFrames(every=1)}
    for part in (series, readings, snaps, movie):
        state = part.state()
        assert set(state) == names[type(part)]
        again = fresh[type(part)]
        again.restore(state)
        assert all(repr(getattr(again, n)) == repr(getattr(part, n)) for n in names[type(part)])
    assert fresh[Series].iterations == [3] and fresh[StressReadings].steps == 1 and len(fresh[MovieFrames].frames) == 1


def test_alignment_with_shear_and_small_stresses_and_the_last_of_three_cycles() -> None:
    r = StressReadings(np.array([1.0, 1.0]), np.array([True, False]), steps_per_cycle=1)     # stress in the cell
    zero = [[0.0, 0.0], [0.0, 0.0]]
    # sxx - syy = 3, sxy = -2: sqrt(9 + 16) = 5
    r.handle(view(1, 60.0, vm=(1.0, 1.0), trace=(0.0, 0.0), sigma=[[[1.0, -2.0], [-2.0, -2.0]], zero], end_of_cycle=True))
    # 0.5 kPa along x alone: a spread of 0.5, below 1, still read
    r.handle(view(2, 120.0, vm=(2.0, 2.0), trace=(0.0, 0.0), sigma=[[[0.5, 0.0], [0.0, 0.0]], zero], end_of_cycle=True))
    r.handle(view(3, 180.0, vm=(4.0, 4.0), trace=(0.0, 0.0), sigma=[[[0.0, 0.0], [0.0, 0.25]], zero], end_of_cycle=True))
    assert r.per_cycle["alignment_axis"] == pytest.approx([0.6, 1.0, 1.0])
    assert r.per_cycle["alignment_x"] == pytest.approx([0.6, 1.0, -1.0])
    assert r.summary()["von_mises_llp"]["last_cycle_pa"] == 4000.0          # the third cycle's, not the second's


def test_the_principal_direction_of_a_sheared_stretch() -> None:
    snap = Snapshots(None, np.zeros((3, 2)), np.array([[0, 1, 2]]), np.array([0]), {1})
    snap.handle(view(1, 1.0, sigma=[[[1.0, 0.5], [0.5, 0.0]]]))
    assert snap.frames[0]["angle"] == pytest.approx([np.pi / 8])               # 0.5 atan2(1, 1)


def test_the_written_c4_is_zero_in_the_ecm(tmp_path) -> None:
    snap = Snapshots(tmp_path / "f.xdmf", np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]),
                     np.array([[0, 1, 2], [0, 1, 2]]), np.array([0, -1]), {1})
    snap.handle(view(1, 1.0, sigma=np.zeros((2, 2, 2)), vm=(1.0, 1.0), c4=(0.4,)))
    assert snap.records[0][2]["c4_active"][0].tolist() == [0.4, 0.0]
    assert snap.records[0][2]["cell_id"][0].tolist() == [0.0, -1.0]


def test_the_bar_shows_the_polarity_time_in_hours_and_leaves_no_trace() -> None:
    p = Progress(101 * 3600.0, "wt", enabled=True)
    assert p.bar.leave is False                      # a finished run's bar is cleared from the terminal
    p.handle(view(1, 360000.0, polarity=360000.0, end_of_cycle=True))
    assert "polarity at 100.00 h" in p.bar.postfix                   # 360000 s / 3600
    q = Progress(101 * 3600.0, "wt", enabled=True)
    q.restore(p.state())
    assert "polarity at 100.00 h" in q.bar.postfix
    p.finalize()
    q.finalize()
