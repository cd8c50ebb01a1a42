"""A mechanics run under prescribed activation (no chemistry): the LLP crawls.

Writes, like ``llp chem``: ``case.toml``, ``config.json``, ``versions.json``,
``summary.json``, ``fields.xdmf`` + ``.h5`` (displacement, Cauchy stress,
von Mises stress, principal direction, at the snapshot times),
``deformed.png`` and ``bow.png``.
"""

from __future__ import annotations

import shutil
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from threadpoolctl import threadpool_limits
from tqdm import tqdm

from coupling import figures_mech
from coupling.activation import ActiveStrain
from coupling.chemrun import layout_of
from coupling.mechcase import MechCase
from coupling.mesh import LLPMesh, llp_mesh
from coupling.output import open_time_series, run_folder, versions, write_json
from mech.material import von_mises
from mech.quasistatic import QuasiStatic


@dataclass
class MechResult:
    case: MechCase
    summary: dict[str, Any]
    folder: Path | None


def stress_fields(qs: QuasiStatic) -> dict[str, np.ndarray]:
    """Cauchy stress per triangle (kPa) and derived scalars at the current state."""
    s = qs.sigma
    sxx, syy, sxy = s[:, 0, 0], s[:, 1, 1], s[:, 0, 1]
    angle = 0.5 * np.arctan2(2.0 * sxy, sxx - syy)       # direction of the largest principal stress
    return {"sigma": s, "von_mises": von_mises(s), "direction": np.column_stack(
        [np.cos(angle), np.sin(angle), np.zeros_like(angle)])}


def run_mech(case: MechCase, out_root: Path | None, progress: bool = True) -> MechResult:
    start = time.perf_counter()
    layout = layout_of(case)
    mesh = llp_mesh(layout, case.geometry.mesh_size)
    if out_root is None:
        summary, _ = _simulate(case, layout, mesh, None, progress, start)
        return MechResult(case, summary, None)
    target = Path(out_root) / case.name
    with run_folder(target) as folder:
        shutil.copyfile(case.source, folder / "case.toml")
        write_json(folder / "config.json", case.resolved())
        write_json(folder / "versions.json", versions())
        summary, frames = _simulate(case, layout, mesh, folder, progress, start)
        figures_mech.deformed_png(folder / "deformed.png", mesh, frames, case.name)
        figures_mech.bow_png(folder / "bow.png", summary, case.name)
        summary["wall_s"] = time.perf_counter() - start
        write_json(folder / "summary.json", summary)
    return MechResult(case, summary, target)


def _simulate(case: MechCase, layout, mesh: LLPMesh, folder: Path | None, progress: bool,
              start: float) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    qs = QuasiStatic(mesh.points, mesh.triangles, mesh.cell_id, mesh.cap, case.params, du_tol=case.du_tol)
    act = ActiveStrain(layout, case.activation)
    t0 = 0.0 if case.mode == "coordinated" else None
    c4 = np.full(layout.n_cells, case.c4)
    T, n = case.activation.period, case.run.steps_per_cycle
    dt = T / n
    total = case.run.cycles * n
    snap_steps = set(np.linspace(0, total, case.run.snapshots + 1).round().astype(int).tolist()) - {0}
    bow = qs.body.axis_tips()[1]          # the node at the bow tip (x = L, y = 0)
    areas = mesh.areas
    series: dict[str, list[float]] = {"t_s": [0.0], "bow_x_um": [float(qs.x[bow, 0])],
                                      "centroid_x_um": [float(qs.centroid[0])],
                                      "mean_stress_pa": [0.0]}
    its, residuals, frames = [], [], []
    writer = None
    if folder is not None:
        writer = open_time_series(folder / "fields.xdmf", mesh.points, mesh.triangles)
    velocity_prev = None
    ratio = []
    try:
        # BLAS on single threads for the whole loop (see QuasiStatic.step): its bookkeeping
        # dot products would otherwise keep OpenBLAS's worker spinning between steps
        with tqdm(total=total, desc=case.name, unit="step", disable=not progress, leave=False) as bar, \
                threadpool_limits(limits=1, user_api="blas"):
            for k in range(1, total + 1):
                t = (k - 1) * dt
                u_old = qs.u
                ea = act.strain(t + dt, c4, t0)
                info = qs.step(dt, ea, np.stack([act.rate(t, c4, t0), act.rate(t + dt, c4, t0)]))
                its.append(info.iterations)
                residuals.append(info.residual)
                series["t_s"].append(k * dt)
                series["bow_x_um"].append(float(qs.body.X[bow, 0] + qs.u[2 * bow]))
                series["centroid_x_um"].append(float(qs.centroid[0]))
                series["mean_stress_pa"].append(1e3 * float(qs.von_mises @ areas) / areas.sum())
                velocity = (qs.u - u_old).reshape(-1, 2) / dt
                if velocity_prev is not None:
                    ratio.append(_inertia_to_friction(case, velocity, velocity_prev, dt))
                velocity_prev = velocity
                if k in snap_steps:
                    fields = stress_fields(qs)
                    frames.append({"t_s": k * dt, "x": qs.x.copy(), "von_mises": fields["von_mises"].copy()})
                    if writer is not None:
                        s = fields["sigma"]
                        writer.write_data(k * dt, point_data={
                            "displacement_um": np.column_stack([qs.u.reshape(-1, 2), np.zeros(len(mesh.points))])},
                            cell_data={"sigma_xx_kPa": [s[:, 0, 0]], "sigma_yy_kPa": [s[:, 1, 1]],
                                       "sigma_xy_kPa": [s[:, 0, 1]], "von_mises_kPa": [fields["von_mises"]],
                                       "principal_direction": [fields["direction"]],
                                       "cell_id": [mesh.cell_id.astype(float)]})
                bar.update(1)
    finally:
        if writer is not None:
            writer.__exit__(None, None, None)
    bow_x = np.asarray(series["bow_x_um"])
    per_cycle = np.diff(bow_x[::n]).tolist()
    stress = np.asarray(series["mean_stress_pa"])
    summary = {
        "case": case.name,
        "mode": case.mode,
        "cycles": case.run.cycles,
        "steps": total,
        "dt_s": dt,
        **series,
        "per_cycle_bow_um": per_cycle,
        "bow_displacement_um": float(bow_x[-1] - bow_x[0]),
        "mean_stress_last_cycle_pa": float(stress[-n:].mean()),
        "newton": {"iterations_mean": float(np.mean(its)), "iterations_max": int(np.max(its)),
                   "residual_max": float(np.max(residuals)), "factorisations": qs.factorisations,
                   "retries": qs.retries},
        "inertia_to_friction_max": float(np.max(ratio)) if ratio else None,
        "mesh": {"mesh_size_um": mesh.mesh_size, "triangles": mesh.n_triangles},
        "wall_s": time.perf_counter() - start,
    }
    return summary, frames


def _inertia_to_friction(case: MechCase, v: np.ndarray, v_prev: np.ndarray, dt: float) -> float:
    """max rho |a| over max mu |v|: the two body forces of Eq. 5, in N/m³."""
    dv = v - v_prev
    a = np.hypot(dv[:, 0], dv[:, 1]).max() / dt * 1e-6              # m/s²
    speed = np.hypot(v[:, 0], v[:, 1]).max() * 1e-6                 # m/s
    mu = max(case.params.mu_front, case.params.mu_rear) * 1e15      # Pa s/m²
    return case.density * a / (mu * speed) if speed > 0 else 0.0
