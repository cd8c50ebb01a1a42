"""Trackers of a coupled run, one idea each: series, stress readings, snapshots, movie frames, progress.

Each sees every mechanics step through :class:`llpmodel.coupling.run.coupled.StepView`
(``handle``) and closes what it holds in ``finalize``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from llpmodel.coupling.run.checkpoint import Attributes
from llpmodel.coupling.run.chemsource import ChemistrySource
from llpmodel.coupling.run.coupled import StepView
from llpmodel.coupling.run.output import close_time_series, open_time_series
from llpmodel.coupling.llp.transfer import P0Transfer


def on_triangles(per_cell: np.ndarray, cell_id: np.ndarray, ecm: float = np.nan) -> np.ndarray:
    return np.where(cell_id >= 0, np.asarray(per_cell)[np.maximum(cell_id, 0)], ecm)


class Series(Attributes):
    """Per step: bow and centroid x (µm), area-mean von Mises (Pa); counts of Newton iterations."""

    CHECKPOINTED = ("data", "iterations", "audits")

    def __init__(self, bow_node: int, X: np.ndarray, areas: np.ndarray, centroid_x: float) -> None:
        self.bow, self.X, self.areas = bow_node, X, areas
        self.data: dict[str, list[float]] = {"t_s": [0.0], "bow_x_um": [float(X[bow_node, 0])],
                                             "centroid_x_um": [centroid_x], "mean_stress_pa": [0.0]}
        self.iterations: list[int] = []
        #: the accepted states' own residuals, where audited (once a cycle)
        self.audits: list[float] = []

    def handle(self, v: StepView) -> None:
        d = self.data
        d["t_s"].append(v.t)
        d["bow_x_um"].append(float(self.X[self.bow, 0] + v.qs.u[2 * self.bow]))
        d["centroid_x_um"].append(float(v.qs.centroid[0]))
        d["mean_stress_pa"].append(1e3 * float(v.von_mises @ self.areas) / self.areas.sum())
        self.iterations.append(v.info.iterations)
        if v.info.audited is not None:
            self.audits.append(v.info.audited)

    def newton(self, qs) -> dict[str, Any]:
        """The Newton counts of the steps taken (none when the first step failed) and the largest
        audited residual of the states kept (a state past :data:`llpmodel.coupling.run.coupled.SUSPECT_RESIDUAL`
        fails the run instead)."""
        done = bool(self.iterations)
        return {"iterations_mean": float(np.mean(self.iterations)) if done else None,
                "iterations_max": int(np.max(self.iterations)) if done else None,
                "residual_max": float(np.max(self.audits)) if self.audits else None,
                "factorisations": qs.factorisations, "retries": qs.retries}

    def finalize(self) -> None:
        pass


class StressReadings(Attributes):
    """The named readings of "average stress" (ledger S1), in Pa.

    Area means over the LLP, the cells or the ECM of the in-plane von Mises
    Cauchy stress, and of the in-plane pressure -(σxx + σyy)/2; each as its
    time mean over the run, over the last cycle, and at the end.  Per cycle
    also the alignment of the principal stresses with the migration axis:
    ``alignment_axis`` = Σ a |σxx - σyy| / Σ a (σ1 - σ2) (1: principal axes
    along x and y, 0: at 45°) and ``alignment_x`` = Σ a (σxx - σyy) / Σ a (σ1 - σ2)
    (+1: the largest principal stress along x everywhere, -1: along y).
    """

    NAMES = ("von_mises_llp", "von_mises_cells", "von_mises_ecm", "pressure_llp")
    CHECKPOINTED = ("sums", "cycle", "steps", "per_cycle", "last")

    def __init__(self, areas: np.ndarray, is_cell: np.ndarray, steps_per_cycle: int) -> None:
        # area weights of the LLP, the cells and the ECM, rows summing to one: a mean is one product
        weights = np.stack([areas, areas * is_cell, areas * ~is_cell])
        self.weights = 1e3 * weights / weights.sum(axis=1, keepdims=True)        # kPa -> Pa
        self.areas = areas
        self.n = steps_per_cycle
        self.sums = {name: 0.0 for name in self.NAMES}
        self.cycle = {name: 0.0 for name in self.NAMES}
        self.steps = 0
        self.per_cycle: dict[str, list[float]] = {"t_s": [], **{name: [] for name in self.NAMES},
                                                  "alignment_axis": [], "alignment_x": [],
                                                  "coordinated_fraction": [], "c4_mean": []}
        self.last: dict[str, float] = {}

    def handle(self, v: StepView) -> None:
        llp, cells, ecm = (self.weights @ v.von_mises).tolist()
        now = {"von_mises_llp": llp, "von_mises_cells": cells, "von_mises_ecm": ecm,
               "pressure_llp": -0.5 * float(self.weights[0] @ v.trace)}
        for name, value in now.items():
            self.sums[name] += value
            self.cycle[name] += value
        self.steps += 1
        self.last = now
        if v.end_of_cycle:
            pc = self.per_cycle
            pc["t_s"].append(v.t)
            for name in self.NAMES:
                pc[name].append(self.cycle[name] / self.n)
                self.cycle[name] = 0.0
            s = v.sigma          # once a cycle: the alignment is not invariant under the rigid rotation
            diff = s[:, 0, 0] - s[:, 1, 1]
            spread = np.sqrt(diff**2 + 4.0 * s[:, 0, 1] ** 2) @ self.areas
            pc["alignment_axis"].append(float(np.abs(diff) @ self.areas / spread) if spread > 0 else 0.0)
            pc["alignment_x"].append(float(diff @ self.areas / spread) if spread > 0 else 0.0)
            pc["coordinated_fraction"].append(float(v.coordinated.mean()))
            pc["c4_mean"].append(float(v.c4.mean()))

    def summary(self) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for name in self.NAMES:
            out[name] = {"run_mean_pa": self.sums[name] / max(self.steps, 1),
                         "last_cycle_pa": self.per_cycle[name][-1] if self.per_cycle[name] else None,
                         "end_pa": self.last.get(name)}
        return out

    def finalize(self) -> None:
        pass


def principal_angle(sigma: np.ndarray) -> np.ndarray:
    """The angle of the first principal direction of each in-plane stress (rad, from x)."""
    return 0.5 * np.arctan2(2.0 * sigma[:, 0, 1], sigma[:, 0, 0] - sigma[:, 1, 1])


class Snapshots(Attributes):
    """Fields on the mechanics mesh at the snapshot times: XDMF (ParaView) and frames for the figures.

    Without a chemistry (``llp mech``): displacement and stress only.  The XDMF is
    written by :meth:`write` once the run has ended, from the records kept (a resumed
    run has them all): first t = 0, the reference configuration with the initial
    chemistry, then every snapshot, stamped in s.  An interrupted run writes none (its
    folder is removed); a failed run's ends at its last snapshot before the failure.

    The four species are carried from the chemistry mesh by the conservative
    P0 transfer, on the reference configuration; as the material triangles
    move, they carry their values onto the deformed configuration
    (ledger X1), which is where the figures draw them.
    """

    def __init__(self, path: Path | None, points: np.ndarray, triangles: np.ndarray, cell_id: np.ndarray,
                 steps: set[int], chemistry: ChemistrySource | None = None,
                 transfer: P0Transfer | None = None) -> None:
        self.steps = steps
        self.cell_id = cell_id
        self.chemistry = chemistry
        self.transfer = transfer
        self.frames: list[dict[str, Any]] = []
        self.records: list[tuple[float, dict[str, np.ndarray], dict[str, list[np.ndarray]]]] = []
        self.path, self.points, self.triangles = path, points, triangles

    CHECKPOINTED = ("frames", "records")

    def handle(self, v: StepView) -> None:
        if v.k not in self.steps:
            return
        on_mech = self._species(v.t)
        frame = {"t_s": v.t, "x": v.qs.x.copy(), "von_mises": v.von_mises.copy(), "angle": principal_angle(v.sigma),
                 "c4_cell": v.c4.copy(), "polarity_time": v.polarity_time, **on_mech}
        self.frames.append(frame)
        if self.path is not None:
            self.records.append(self._record(v.t, v.qs.u, v.sigma, v.von_mises, v.c4, on_mech))

    def _species(self, t: float) -> dict[str, np.ndarray]:
        """The four species at ``t`` on the mechanics mesh (none under prescribed activation, llp mech)."""
        if self.chemistry is None:
            return {}
        species = self.chemistry.fields(t)
        return {name: self.transfer(species[i]) for i, name in enumerate(self.chemistry.field_names)}

    def _record(self, t: float, u: np.ndarray, s: np.ndarray, von_mises: np.ndarray, c4: np.ndarray,
                on_mech: dict[str, np.ndarray]) -> tuple[float, dict[str, np.ndarray], dict[str, list[np.ndarray]]]:
        """One time of the XDMF: displacement (point data) and the cell data, from the step's state."""
        angle = principal_angle(s)
        return (t, {"displacement_um": np.column_stack([u.reshape(-1, 2), np.zeros(len(self.points))])},
                {"sigma_xx_kPa": [s[:, 0, 0]], "sigma_yy_kPa": [s[:, 1, 1]],
                 "sigma_xy_kPa": [s[:, 0, 1]], "von_mises_kPa": [von_mises],
                 "principal_direction": [np.column_stack([np.cos(angle), np.sin(angle), np.zeros_like(angle)])],
                 "cell_id": [self.cell_id.astype(float)],
                 "c4_active": [on_triangles(c4, self.cell_id, 0.0)],
                 **{name: [values] for name, values in on_mech.items()}})

    def write(self, c4_start: np.ndarray, failure: str | None = None) -> None:
        """Write the XDMF (with a path): t = 0, then the records.  ``c4_start``: the c4 that scales
        each cell at t = 0 (after the case's reading); ``failure``: the failed run's error line.

        At t = 0 the LLP is in its reference configuration, unstressed (no step taken yet: the
        series' mean stress at t = 0 is 0 too), under the initial chemistry.  The file says how its
        run ended, as summary.json does: an XDMF ``Information`` ``status`` (complete or failed)
        and, for a failed run, ``error``.
        """
        if self.path is None:
            return
        n = len(self.triangles)
        start = self._record(0.0, np.zeros(2 * len(self.points)), np.zeros((n, 2, 2)), np.zeros(n),
                             np.asarray(c4_start, float), self._species(0.0))
        writer = open_time_series(self.path, self.points, self.triangles)
        try:
            for t, point_data, cell_data in [start, *self.records]:
                writer.write_data(t, point_data=point_data, cell_data=cell_data)
        finally:
            close_time_series(writer, {"status": "complete"} if failure is None
                              else {"status": "failed", "error": failure})

    def finalize(self) -> None:
        pass


class MovieFrames(Attributes):
    """Node positions and per-cell c4 every ``every`` steps, for the movie."""

    CHECKPOINTED = ("frames",)

    def __init__(self, every: int) -> None:
        self.every = every
        self.frames: list[tuple[float, np.ndarray, np.ndarray, float | None]] = []

    def handle(self, v: StepView) -> None:
        if v.k % self.every == 0:
            self.frames.append((v.t, v.qs.x.astype(np.float32), v.c4.copy(), v.polarity_time))

    def finalize(self) -> None:
        pass


class Progress:
    """A bar in simulated hours; shows the polarity time once it is known."""

    def __init__(self, duration: float, label: str, enabled: bool) -> None:
        self.bar = tqdm(total=round(duration / 3600.0, 4), unit="h", desc=label, disable=not enabled,
                        leave=False, bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.2f}/{total:.1f} h "
                                                "[{elapsed}<{remaining}{postfix}]")
        self.shown: float | None = None
        self.last = 0.0

    def handle(self, v: StepView) -> None:
        if not v.end_of_cycle:
            return
        h = v.t / 3600.0
        self.bar.update(h - self.last)
        self.last = h
        if v.polarity_time is not None and self.shown is None and v.polarity_time <= v.t:
            self.shown = v.polarity_time
            self.bar.set_postfix_str(f"polarity at {v.polarity_time / 3600:.2f} h")

    def state(self) -> dict[str, Any]:
        return {"last": self.last, "shown": self.shown}

    def restore(self, state: dict[str, Any]) -> None:
        self.last, self.shown = state["last"], state["shown"]
        self.bar.update(self.last)
        if self.shown is not None:
            self.bar.set_postfix_str(f"polarity at {self.shown / 3600:.2f} h")

    def finalize(self) -> None:
        self.bar.close()
