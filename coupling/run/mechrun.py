"""A mechanics run under prescribed activation (no chemistry): the LLP crawls.

Writes, like ``llp chem``: ``case.toml``, ``config.json``, ``versions.json``,
``summary.json``, ``fields.xdmf`` + ``.h5`` (displacement, Cauchy stress,
von Mises stress, principal direction, at t = 0 and the snapshot times, in s),
``deformed.png`` and ``bow.png``.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from threadpoolctl import threadpool_limits

from llpmodel.coupling.figures import mech as figures_mech
from llpmodel.coupling.llp.activation import ActiveStrain
from llpmodel.coupling.run.checkpoint import Attributes, Checkpointing, checkpoint_path, restore, run_key
from llpmodel.coupling.run.chemsource import FixedChemistry
from llpmodel.coupling.run.coupled import C4, CellWeights, Schedule, StepTracker, StepView, co_simulate
from llpmodel.coupling.cases.mechcase import MechCase
from llpmodel.coupling.llp.mesh import LLPMesh, llp_mesh
from llpmodel.coupling.run.output import (NamedWrites, claimed, failure_line, open_run, raise_if_failed, source_version,
                                         write_json)
from llpmodel.coupling.run.steptrackers import Progress, Series, Snapshots
from llpmodel.mech.quasistatic import QuasiStatic, StepFailed


@dataclass
class MechResult:
    case: MechCase
    summary: dict[str, Any]
    folder: Path | None


def run_mech(case: MechCase, out_root: Path | None, progress: bool = True, checkpoint_every: int | None = None,
             resume: bool = False, trackers: Sequence[StepTracker] = ()) -> MechResult:
    """Run one mechanics case; with ``out_root`` write (and checkpoint) ``out_root/<case name>``
    (checkpoints and ``trackers`` as in :func:`llpmodel.coupling.run.coupledrun.run_coupled`)."""
    start = time.perf_counter()
    if out_root is None:
        layout = case.geometry.layout()
        summary, _ = _simulate(case, layout, llp_mesh(layout, case.geometry.mesh_size), None, progress, start,
                               Checkpointing(), trackers)
        return MechResult(case, summary, None)
    target = Path(out_root) / case.name
    # claimed before any work and before the checkpoint is read: two runs of one folder shared it
    with claimed(target, checkpoint_path(Path(out_root), case.name)):
        layout = case.geometry.layout()
        mesh = llp_mesh(layout, case.geometry.mesh_size)
        plan = Checkpointing.beside(Path(out_root), case.name, checkpoint_every, case.run.checkpoint_every, resume)
        with open_run(target, case.source, case.resolved()) as folder:
            summary, frames = _simulate(case, layout, mesh, folder, progress, start, plan, trackers)
            if frames:                # a run that failed before its first snapshot has none
                figures_mech.deformed_png(folder / "deformed.png", mesh, frames, case.name)
            figures_mech.bow_png(folder / "bow.png", summary, case.name)
            summary["wall_s"] = time.perf_counter() - start
            write_json(folder / "summary.json", summary)
        plan.done()
    raise_if_failed(case.name, summary, target)
    return MechResult(case, summary, target)


class InertiaRatio(Attributes):
    """max rho |a| over max mu |v| per step: the two body forces of Eq. 5 (N/m³), to check dropping inertia."""

    CHECKPOINTED = ("u_old", "v_old", "ratios")

    def __init__(self, density: float, mu: float, dt: float) -> None:
        self.density, self.mu, self.dt = density, mu, dt
        self.u_old: np.ndarray | None = None
        self.v_old: np.ndarray | None = None
        self.ratios: list[float] = []

    def handle(self, view: StepView) -> None:
        u = view.qs.u
        if self.u_old is not None:
            v = (u - self.u_old).reshape(-1, 2) / self.dt
            if self.v_old is not None:
                dv = v - self.v_old
                a = np.hypot(dv[:, 0], dv[:, 1]).max() / self.dt * 1e-6          # m/s²
                speed = np.hypot(v[:, 0], v[:, 1]).max() * 1e-6                   # m/s
                self.ratios.append(self.density * a / (self.mu * 1e15 * speed) if speed > 0 else 0.0)
            self.v_old = v
        self.u_old = u.copy()

    def finalize(self) -> None:
        pass


def _simulate(case: MechCase, layout, mesh: LLPMesh, folder: Path | None, progress: bool,
              start: float, plan: Checkpointing, extra: Sequence[StepTracker]
              ) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    key = run_key(case.resolved() | {"run": case.resolved()["run"] | {"checkpoint_every": None}}, source_version())
    saved = plan.saved(key)
    qs = QuasiStatic(mesh.points, mesh.triangles, mesh.cell_id, mesh.cap, case.params, **case.newton())
    act = ActiveStrain(layout, case.activation)
    n = case.run.steps_per_cycle
    total = case.run.cycles * n
    snap_steps = set(np.linspace(0, total, case.run.snapshots + 1).round().astype(int).tolist()) - {0}
    chemistry = FixedChemistry(np.full(layout.n_cells, case.c4), 0.0 if case.mode == "coordinated" else None)
    series = Series(qs.body.axis_tips()[1], qs.body.X, mesh.areas, float(qs.centroid[0]))
    snapshots = Snapshots(None if folder is None else folder / "fields.xdmf", mesh.points, mesh.triangles,
                          mesh.cell_id, snap_steps)
    inertia = InertiaRatio(case.density, max(case.params.mu_front, case.params.mu_rear),
                           case.activation.period / n)
    clock = Schedule(case.activation.period, n, case.run.cycles, case.activation.period)
    weights = CellWeights(np.ones(layout.n_cells), np.zeros(layout.n_cells, bool))
    bar = Progress(total * clock.period / n, case.name, progress)
    parts = {"mechanics": qs, "chemistry": chemistry, "series": series, "snapshots": snapshots,
             "inertia": inertia, "progress": bar}
    first = 0 if saved is None else restore(saved, parts)
    writer = plan.tracker(key, parts, n, total, first)
    # BLAS on single threads for the whole loop (see QuasiStatic.step): its bookkeeping
    # dot products would otherwise keep OpenBLAS's worker spinning between steps
    failure = None
    with threadpool_limits(limits=1, user_api="blas"):
        try:
            co_simulate(clock, chemistry, qs, act, weights,
                        [series, snapshots, inertia, bar, *([NamedWrites(writer, writer.path)] if writer else []),
                         *extra], start=first)
        except StepFailed as err:
            failure = failure_line(err)
    snapshots.write(chemistry.latest()[C4], failure)      # prescribed activation: the case's c4 from t = 0
    bow_x = np.asarray(series.data["bow_x_um"])
    stress = np.asarray(series.data["mean_stress_pa"])
    summary = {
        "case": case.name,
        "mode": case.mode,
        "cycles": case.run.cycles,
        "steps": total,
        "dt_s": case.activation.period / n,
        **series.data,
        "per_cycle_bow_um": np.diff(bow_x[::n]).tolist(),
        "bow_displacement_um": float(bow_x[-1] - bow_x[0]),
        "mean_stress_last_cycle_pa": float(stress[-n:].mean()) if stress.size > 1 else None,
        "newton": series.newton(qs),
        "inertia_to_friction_max": float(np.max(inertia.ratios)) if inertia.ratios else None,
        "mesh": {"mesh_size_um": mesh.mesh_size, "triangles": mesh.n_triangles},
        "wall_s": time.perf_counter() - start,
        **({"status": "complete"} if failure is None else {"status": "failed", "error": failure}),
    }
    return summary, snapshots.frames
