"""A stand-alone chemistry run of one case: mesh, FiPy solve, trackers, outputs.

Writes into its own folder (see README, "Outputs"): ``case.toml`` (the file as
given), ``config.json`` (resolved, internal units), ``versions.json``,
``summary.json``, ``fields.xdmf`` + ``fields.h5``, ``species.png`` and
``region_means.png``.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from llpmodel.chem.fvmesh import fipy_mesh
from llpmodel.chem.model import SPECIES, VARIANTS
from llpmodel.chem.solver import ReactionDiffusion
from llpmodel.chem.stepping import StepStats, integrate
from llpmodel.coupling.figures import chem as figures
from llpmodel.coupling.cases.case import Case
from llpmodel.coupling.files import write_error
from llpmodel.coupling.llp.geometry import LLPLayout
from llpmodel.coupling.llp.mesh import LLPMesh, llp_mesh
from llpmodel.coupling.run.output import claimed, open_run, write_json
from llpmodel.coupling.llp.polarity import Regions
from llpmodel.coupling.run.trackers import FieldWriter, PolarityTimes, Progress, RegionMeans


@dataclass
class ChemResult:
    """What a finished chemistry run holds in memory (the files hold the rest)."""

    case: Case
    layout: LLPLayout
    mesh: LLPMesh
    state: dict[str, np.ndarray]
    summary: dict[str, Any]
    folder: Path | None


def initial_fields(case: Case, front: np.ndarray) -> dict[str, np.ndarray]:
    return {s: np.where(front, case.initial.front[s], case.initial.rear[s]) for s in SPECIES}


def simulate(case: Case, mesh: LLPMesh, trackers: Sequence[Any] = (), progress: bool = False
             ) -> tuple[ReactionDiffusion, StepStats, RegionMeans, PolarityTimes]:
    """Solve the case's chemistry on ``mesh``; every tracker sees every accepted step."""
    regions = Regions(front=mesh.front, areas=mesh.areas)
    system = ReactionDiffusion(fipy_mesh(mesh.points, mesh.triangles), mesh.front.astype(float),
                               case.coefficients, VARIANTS[case.embryo],
                               initial_fields(case, mesh.front), case.linear_tolerance)
    means = RegionMeans(regions)
    polarity = PolarityTimes(case.polarity, regions)
    bar = Progress(case.run.duration, case.name, progress)
    observers = [means, polarity, *trackers, bar]
    state = system.state()
    for obs in observers:
        obs.handle(0.0, state)

    def on_step(t: float, s: ReactionDiffusion) -> None:
        snapshot = s.state()
        for obs in observers:
            obs.handle(t, snapshot)

    try:
        stats = integrate(system, 0.0, case.run.duration, case.steps,
                          stops=output_times(case), on_step=on_step)
    finally:
        for obs in observers:
            obs.finalize()
    return system, stats, means, polarity


def output_times(case: Case) -> list[float]:
    n = int(np.floor(case.run.duration / case.run.output_interval + 1e-9))
    times = [k * case.run.output_interval for k in range(n + 1)]
    if times[-1] < case.run.duration - 1e-9:
        times.append(case.run.duration)
    return times


def run_chem(case: Case, out_root: Path | None, progress: bool = True) -> ChemResult:
    """Run one case; with ``out_root`` write its folder ``out_root/<case name>``."""
    start = time.perf_counter()
    if out_root is None:
        layout = case.geometry.layout()
        mesh = llp_mesh(layout, case.geometry.mesh_size)
        system, stats, means, polarity = simulate(case, mesh, progress=progress)
        summary = _summary(case, mesh, system, stats, means, polarity, time.perf_counter() - start)
        return ChemResult(case, layout, mesh, system.state(), summary, None)
    target = Path(out_root) / case.name
    with claimed(target):          # before any work: a second run of the folder meanwhile is refused
        layout = case.geometry.layout()
        mesh = llp_mesh(layout, case.geometry.mesh_size)
        with open_run(target, case.source, case.resolved()) as folder:
            writer = FieldWriter(folder / "fields.xdmf", mesh.points, mesh.triangles, output_times(case))
            system, stats, means, polarity = simulate(case, mesh, [writer], progress)
            state = system.state()
            title = f"{case.name} ({case.embryo}), t = {case.run.duration / 3600:g} h"
            figures.species_png(folder / "species.png", mesh.points, mesh.triangles, state,
                                layout.px0, title)
            figures.region_means_png(folder / "region_means.png", means.series,
                                     polarity.time_h(), case.polarity.reading, title)
            summary = _summary(case, mesh, system, stats, means, polarity, time.perf_counter() - start)
            write_json(folder / "summary.json", summary)
    return ChemResult(case, layout, mesh, state, summary, target)


def _summary(case: Case, mesh: LLPMesh, system: ReactionDiffusion, stats: StepStats,
             means: RegionMeans, polarity: PolarityTimes, wall: float) -> dict[str, Any]:
    return {
        "case": case.name,
        "embryo": case.embryo,
        "t_end_h": case.run.duration / 3600.0,
        "polarity": {"reading": case.polarity.reading, "time_h": polarity.time_h()},
        "polarity_by_reading": polarity.by_reading(),
        "region_means": means.series,
        "final_region_means": {k: v[-1] for k, v in means.series.items() if k != "t_h"},
        "mesh": {"mesh_size_um": mesh.mesh_size, "triangles": mesh.n_triangles,
                 "nodes": int(mesh.points.shape[0])},
        "steps": {"accepted": stats.accepted, "rejected": stats.rejected,
                  "dt_min_s": float(stats.dt_smallest), "dt_max_s": float(stats.dt_largest),
                  "max_local_error": float(stats.max_error)},
        "bounds": {"rejected_steps": stats.bound_rejections,
                   "max_clipped_excursion": stats.max_excursion},
        "wall_s": wall,
    }


def write_comparison(results: list[ChemResult], out_root: Path) -> Path:
    """Draw all runs side by side (they must share one mesh) into ``out_root``."""
    first = results[0]
    same_mesh = all(r.mesh.n_triangles == first.mesh.n_triangles
                    and np.array_equal(r.mesh.triangles, first.mesh.triangles) for r in results)
    if not same_mesh:
        raise ValueError("the comparison figure needs all cases on one mesh; use --mesh-size")
    path = Path(out_root) / "comparison-chem.png"
    tmp = path.with_name(".comparison-chem.partial.png")
    rows = [(r.case.name, r.state, r.summary["polarity"]["time_h"]) for r in results]
    hours = max(r.case.run.duration for r in results) / 3600.0
    try:
        figures.comparison_png(tmp, first.mesh.points, first.mesh.triangles, rows,
                               first.layout.px0, hours)
        tmp.replace(path)
    except OSError as err:
        if err.errno is None:
            raise
        raise write_error(err, path, "the comparison was not written; the runs' folders are") from None
    finally:
        tmp.unlink(missing_ok=True)
    return path
