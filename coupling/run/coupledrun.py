"""A coupled run of one case (``llp run``): its run folder, summary, fields, figures and movie.

Writes ``case.toml``, ``config.json`` (resolved), ``versions.json``,
``summary.json``, ``fields.xdmf`` + ``.h5`` (mechanics mesh: displacement,
stress, the four species, the c4 that scaled each cell; at t = 0 and the
snapshot times, in s), ``bow.png``,
``deformed_c4.png``, ``deformed_stress.png``, ``alignment.png``,
``region_means.png`` and ``movie.mp4`` (GIF where ffmpeg is missing); with SDF-1 also
``sdf1.npz`` (coupling/run/sdf1gradient.py: its series) and ``sdf1.png`` (its kymographs), and S
among the fields.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from threadpoolctl import threadpool_limits

from llpmodel.coupling.figures import run as figures_run
from llpmodel.coupling.figures import sdf1 as figures_sdf1
from llpmodel.coupling.llp.activation import ActiveStrain
from llpmodel.coupling.llp.c4reading import C4_READINGS
from llpmodel.coupling.run.checkpoint import CheckpointError, Checkpointing, checkpoint_path, restore, run_key
from llpmodel.coupling.run.chemsource import LiveChemistry, Recording, Replay, code_version, recording_path
from llpmodel.coupling.run.coupled import C4, CellWeights, Schedule, StepTracker, co_simulate
from llpmodel.coupling.llp.mesh import llp_mesh
from llpmodel.coupling.run.sdf1gradient import Series as SDF1Series, gradient, row_means
from llpmodel.coupling.run.sdf1source import with_sdf1
from llpmodel.coupling.run.output import (NamedWrites, claimed, failure_line, open_run, raise_if_failed, source_version,
                                         write_json)
from llpmodel.coupling.cases.runcase import RunCase
from llpmodel.coupling.run.steptrackers import MovieFrames, Progress, Series, Snapshots, StressReadings
from llpmodel.coupling.llp.transfer import P0Transfer
from llpmodel.mech.quasistatic import QuasiStatic, StepFailed

#: frames of the movie over a run (one per cycle in runs shorter than this many cycles)
MOVIE_FRAMES = 96


@dataclass
class RunResult:
    case: RunCase
    summary: dict[str, Any]
    folder: Path | None


def output_times(case: RunCase) -> tuple[np.ndarray, np.ndarray, set[int]]:
    """Synchronisation times, snapshot times (s; the first is t = 0, whose chemistry the fields
    start from) and the mechanics steps at the snapshots after t = 0."""
    sync = case.coupling.sync_interval
    n_sync = round(case.duration / sync)
    sync_times = np.arange(n_sync + 1) * sync
    picks = np.unique(np.linspace(0, n_sync, case.snapshots + 1).round().astype(int))
    steps_per_sync = round(sync / case.mech.activation.period) * case.mech.run.steps_per_cycle
    return sync_times, sync_times[picks], {int(p * steps_per_sync) for p in picks[1:]}


def prepare_chemistry(case: RunCase) -> Path:
    """Compute and cache the case's chemistry recording unless cached already; its path (where no file
    is when the cache could not be written: the runs then compute it)."""
    layout = case.mech.geometry.layout()
    mesh = llp_mesh(layout, case.chem.geometry.mesh_size)
    sync_times, snap_times, _ = output_times(case)
    path = recording_path(case.chem, mesh, sync_times, snap_times)
    if not path.exists():
        live = LiveChemistry(case.chem, mesh, layout.n_cells, sync_times, snap_times)
        for t in sync_times:
            live.advance_to(float(t))
        live.recording().cache(path)
    return path


def schedule(case: RunCase) -> Schedule:
    """The co-simulation clock of ``case``: its cycles, steps, synchronisation and c4 reading."""
    sdf1 = case.sdf1
    return Schedule(case.mech.activation.period, case.mech.run.steps_per_cycle, case.cycles,
                    case.coupling.sync_interval, case.coupling.c4_reading, case.coupling.polarity_time,
                    None if sdf1 is None else sdf1.reading, 0.5 if sdf1 is None else sdf1.threshold)


def run_coupled(case: RunCase, out_root: Path | None, progress: bool = True, use_cache: bool = True,
                checkpoint_every: int | None = None, resume: bool = False,
                trackers: Sequence[StepTracker] = ()) -> RunResult:
    """Run one coupled case; with ``out_root`` write its folder ``out_root/<case name>``.

    With ``out_root`` the run also checkpoints beside its folder (every ``checkpoint_every``
    cycles, or every few minutes of wall time; :mod:`llpmodel.coupling.run.checkpoint`), and ``resume``
    continues from that checkpoint.  ``trackers`` see every step after the run's own.
    """
    if out_root is None:
        return RunResult(case, _simulate(case, None, progress, use_cache, Checkpointing(), trackers), None)
    target = Path(out_root) / case.name
    # claimed before any work and before the checkpoint is read: two runs of one folder shared it
    with claimed(target, checkpoint_path(Path(out_root), case.name)):
        plan = Checkpointing.beside(Path(out_root), case.name, checkpoint_every, case.checkpoint_every, resume)
        with open_run(target, case.source, case.resolved(), {"chemistry_code": code_version()}) as folder:
            summary = _simulate(case, folder, progress, use_cache, plan, trackers)
            write_json(folder / "summary.json", summary)
        plan.done()
    raise_if_failed(case.name, summary, target)
    return RunResult(case, summary, target)


def _replayed(saved: dict[str, Any]) -> bool:
    """Whether the checkpoint's run replayed a recorded chemistry: read before the parts are built, so
    a payload without a chemistry part of a coupled run (made by hand: the header fits) is refused in
    one line here, not met as a KeyError."""
    try:
        kept = saved["parts"]["chemistry"]
        return (kept["inner"] if kept["kind"] == "sdf1" else kept)["kind"] == "replay"
    except (KeyError, TypeError) as err:
        raise CheckpointError(f"{saved['path']}: the checkpoint holds no chemistry state of a coupled run "
                              f"({type(err).__name__}: {err}); remove it to start anew") from None


def _simulate(case: RunCase, folder: Path | None, progress: bool, use_cache: bool, plan: Checkpointing,
              extra: Sequence[StepTracker]) -> dict[str, Any]:
    start = time.perf_counter()
    key = run_key(case.resolved() | {"checkpoint_every": None}, source_version())
    saved = plan.saved(key)
    layout = case.mech.geometry.layout()
    chem_mesh = llp_mesh(layout, case.chem.geometry.mesh_size)
    mech_mesh = llp_mesh(layout, case.mech.geometry.mesh_size)
    sync_times, snap_times, snap_steps = output_times(case)
    cached = recording_path(case.chem, chem_mesh, sync_times, snap_times)
    # a resumed run keeps the chemistry source it started with (both give the same numbers)
    if saved is not None:
        replayed = _replayed(saved)
    else:
        replayed = use_cache and cached.exists()
    if replayed:
        species = Replay(Recording.load(cached), case.chem.polarity.reading)
    else:
        species = LiveChemistry(case.chem, chem_mesh, layout.n_cells, sync_times, snap_times)
    qs = QuasiStatic(mech_mesh.points, mech_mesh.triangles, mech_mesh.cell_id, mech_mesh.cap,
                     case.mech.params, **case.mech.newton())
    chemistry = species if case.sdf1 is None else with_sdf1(case, species, chem_mesh, layout.n_cells,
                                                             lambda: qs.centroid, snap_times)
    act = ActiveStrain(layout, case.mech.activation)
    areas = mech_mesh.areas
    cell_areas = np.bincount(mech_mesh.cell_id[mech_mesh.cell_id >= 0],
                             weights=areas[mech_mesh.cell_id >= 0], minlength=layout.n_cells)
    weights = CellWeights(cell_areas, np.isin(layout.rows, list(layout.front_rows)))
    bow = qs.body.axis_tips()[1]
    series = Series(bow, qs.body.X, areas, float(qs.centroid[0]))
    n = case.mech.run.steps_per_cycle
    stress = StressReadings(areas, mech_mesh.cell_id >= 0, n)
    transfer = P0Transfer(chem_mesh.points, chem_mesh.triangles, mech_mesh.points, mech_mesh.triangles)
    snapshots = Snapshots(None if folder is None else folder / "fields.xdmf", mech_mesh.points,
                          mech_mesh.triangles, mech_mesh.cell_id, snap_steps, chemistry, transfer)
    movie = MovieFrames(max(1, round(case.cycles / MOVIE_FRAMES)) * n)
    bar = Progress(case.duration, case.name, progress)
    parts = {"mechanics": qs, "chemistry": chemistry, "series": series, "stress": stress,
             "snapshots": snapshots, "movie": movie, "progress": bar}
    first = 0 if saved is None else restore(saved, parts)
    total = case.cycles * n
    writer = plan.tracker(key, parts, n, total, first)
    trackers = [series, stress, snapshots, movie, bar, *([NamedWrites(writer, writer.path)] if writer else []),
                *extra]
    # BLAS on one thread for the whole loop: the trackers' products would otherwise leave
    # OpenBLAS's workers spinning between steps, on the core the mechanics needs (QuasiStatic.step)
    failure = None
    with threadpool_limits(limits=1, user_api="blas"):
        try:
            co_simulate(schedule(case), chemistry, qs, act, weights, trackers, start=first)
        except StepFailed as err:
            failure = failure_line(err)
    if not replayed:
        recording = species.recording()
        if use_cache and failure is None:
            recording.cache(cached)
    else:
        recording = species.recording
    # the c4 of the first step's start, as co_simulate reads it: the reading of the means at t = 0
    snapshots.write(C4_READINGS[case.coupling.c4_reading](recording.cell_means[0][C4], weights.areas,
                                                          weights.front), failure)
    summary = _summary(case, series, stress, qs, recording, replayed, mech_mesh, chem_mesh)
    if case.sdf1 is not None:
        gradient_series = SDF1Series.of(chemistry)
        st = chemistry.stepper.stats
        summary["sdf1"] = gradient(gradient_series, layout, weights.areas, case.sdf1.threshold) | {
            "steps": {"accepted": st.accepted, "rejected": st.rejected, "dt_min_s": float(st.dt_smallest),
                      "dt_max_s": float(st.dt_largest), "max_local_error": float(st.max_error),
                      "bound_rejections": st.bound_rejections, "max_clipped_excursion": st.max_excursion}}
        if folder is not None:
            gradient_series.save(folder / "sdf1.npz")
            figures_sdf1.run_png(folder / "sdf1.png", gradient_series.t_s, gradient_series.x_axis,
                                 gradient_series.S_axis, layout.row_x,
                                 row_means(gradient_series.s_cells, layout, weights.areas), layout.L,
                                 case.name)
    summary |= {"status": "complete"} if failure is None else {"status": "failed", "error": failure}
    if folder is not None:
        title = f"{case.name}: {case.description}" if case.description else case.name
        figures_run.bow_png(folder / "bow.png", summary, title)
        if snapshots.frames:      # a run that failed before its first snapshot has none
            figures_run.deformed_png(folder / "deformed_c4.png", mech_mesh, snapshots.frames, "c4", title)
            figures_run.deformed_png(folder / "deformed_stress.png", mech_mesh, snapshots.frames, "von_mises",
                                     title)
        figures_run.alignment_png(folder / "alignment.png", summary, title)
        figures_run.region_means_png(folder / "region_means.png", recording.region_means,
                                     summary["polarity"]["time_h"], title)
        summary["movie"] = (figures_run.movie(folder / "movie.mp4", mech_mesh, movie.frames, title)
                            if movie.frames else None)
    summary["wall_s"] = time.perf_counter() - start
    return summary


def _summary(case: RunCase, series: Series, stress: StressReadings, qs: QuasiStatic, rec: Recording,
             replayed: bool, mech_mesh, chem_mesh) -> dict[str, Any]:
    n = case.mech.run.steps_per_cycle
    bow_x = np.asarray(series.data["bow_x_um"])
    centroid = np.asarray(series.data["centroid_x_um"])
    reading = case.chem.polarity.reading
    t_p = case.coupling.polarity_time if case.counterfactual else rec.polarity_s[reading]
    return {
        "case": case.name,
        "embryo": case.chem.embryo,
        "cycles": case.cycles,
        "steps": case.cycles * n,
        "dt_s": case.mech.activation.period / n,
        **series.data,
        "per_cycle_bow_um": np.diff(bow_x[::n]).tolist(),
        "bow_displacement_um": float(bow_x[-1] - bow_x[0]),
        "centroid_displacement_um": float(centroid[-1] - centroid[0]),
        "mean_stress_last_cycle_pa": (stress.per_cycle["von_mises_llp"] or [None])[-1],
        "polarity": {"reading": reading, "time_h": None if t_p is None else t_p / 3600.0,
                     "source": "counterfactual (case file)" if case.counterfactual else "chemistry",
                     "chemistry_time_h": (None if rec.polarity_s[reading] is None
                                          else rec.polarity_s[reading] / 3600.0),
                     "by_reading_h": {k: None if v is None else v / 3600.0 for k, v in rec.polarity_s.items()}},
        "c4_reading": case.coupling.c4_reading,
        "stress_readings": stress.summary(),
        "per_cycle": stress.per_cycle,
        "newton": series.newton(qs),
        "chemistry": {"replayed_from_cache": replayed, "steps": rec.stats,
                      "final_region_means": {k: v[-1] for k, v in rec.region_means.items() if k != "t_h"}},
        "mesh": {"mechanics": {"mesh_size_um": mech_mesh.mesh_size, "triangles": mech_mesh.n_triangles},
                 "chemistry": {"mesh_size_um": chem_mesh.mesh_size, "triangles": chem_mesh.n_triangles}},
    }
