"""SDF-1 as one more chemistry source of the coupled loop: the self-generated gradient, two-way coupled.

:class:`SDF1Source` wraps the four species' source (live or replayed; they
stay one-way, ledger X1) and advances S (chem/sdf1.py) on the stripe's grid
(coupling/llp/stripe.py) at every synchronisation time, by the resumable step
controller.  It is the loop's one exchange that runs both ways:

- mechanics -> S: the LLP's velocity v along the stripe, the centroid's
  displacement over the last synchronisation window (ledger D3), moves the
  stripe past the LLP in its frame; over [t_k, t_k+1] S sees the v of [t_k-1, t_k], the last one the
  mechanics has made (0 over the first window);
- chemistry -> S: the cells' c4 and c7 at t_k+1 take S up (Eq. D1);
- S -> mechanics: each cell's signal s = c4 S (its c4 times its area mean of
  S) at t_k+1, which the case's SDF-1 reading (ledger D5) puts in Eq. 31 in
  place of c4, or uses to choose the leaders, or both.

Its per-cell arrays are the four species' rows followed by S and s
(:data:`CHANNELS`); its fields at snapshot times add S on the chemistry's
triangles.
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from llpmodel.chem.model import SPECIES
from llpmodel.chem.sdf1 import SDF1
from llpmodel.chem.stepping import StepControl, Stepper
from llpmodel.coupling.cases.runcase import RunCase
from llpmodel.coupling.llp.mesh import LLPMesh
from llpmodel.coupling.llp.stripe import Stripe, stripe_grid
from llpmodel.coupling.llp.transfer import cell_mean_matrix
from llpmodel.coupling.run.chemsource import ChemistrySource

#: the rows of :meth:`SDF1Source.advance_to`'s per-cell arrays
CHANNELS: tuple[str, ...] = (*SPECIES, "S", "s")
#: the row of each cell's signal s = c4 S
SIGNAL = CHANNELS.index("s")
C4, C7 = SPECIES.index("c4"), SPECIES.index("c7")


class SDF1Source:
    """The four species of ``inner`` and S, on the stripe; ``centroid()`` is the LLP's centroid (µm) as
    the mechanics stands when the loop asks for the next synchronisation time."""

    field_names: tuple[str, ...] = (*SPECIES, "S")

    def __init__(self, inner: ChemistrySource, solver: SDF1, stripe: Stripe, control: StepControl,
                 centroid: Callable[[], np.ndarray], triangle_centroids: np.ndarray, cell_mean,
                 snapshot_times: np.ndarray) -> None:
        self.inner, self.solver, self.stripe = inner, solver, stripe
        self.snapshot_times = np.asarray(snapshot_times, float)
        self.centroid = centroid
        self._sample = stripe.sampler(triangle_centroids)
        self._cell_mean = cell_mean
        self.stepper = Stepper(solver, 0.0, control)
        #: the centroid (µm) and time (s) of the previous call, for v
        self._last: tuple[float, np.ndarray] | None = None
        self.velocity = np.zeros(2)
        #: per synchronisation time, the per-cell arrays (rows: :data:`CHANNELS`)
        self.cells: list[np.ndarray] = []
        self._fields: dict[float, np.ndarray] = {}
        #: per synchronisation time: t (s), v (µm/s, along the stripe) and S along the LLP's axis (:meth:`Stripe.axis`)
        self.history: list[tuple[float, np.ndarray, np.ndarray]] = []
        self._axis = stripe.axis()

    def advance_to(self, t: float) -> np.ndarray:
        cells = self.inner.advance_to(t)
        x = np.asarray(self.centroid(), float)
        if self._last is not None and t > self._last[0]:
            # the loop asks at the start of each window, the mechanics standing there; the last call found
            # it one window earlier, so this is the mean velocity over the window just crossed
            self.velocity = (x - self._last[1]) / (t - self._last[0])
            # the stripe slides along its own axis: the LLP's drift across it moves no chemokine
            self.velocity[1] = 0.0
        self._last = (float(t), x)
        if t > self.stepper.t:
            self.solver.expose(self.stripe.on_grid(cells[C4]), self.stripe.on_grid(cells[C7]), tuple(self.velocity))
            self.stepper.advance_to(t)
        S = np.asarray(self.solver.S.value)
        S_cells = self._cell_mean @ self._sample(S)
        out = np.vstack([cells, S_cells, cells[C4] * S_cells])
        self.cells.append(out)
        self.history.append((float(t), self.velocity.copy(), S[self._axis].copy()))
        if np.any(np.isclose(self.snapshot_times, t, rtol=0, atol=1e-6)):
            self._fields[float(t)] = self._sample(S)
        return out

    def latest(self) -> np.ndarray:
        return self.cells[-1]

    def signal_at(self, t0: float) -> np.ndarray:
        """s per cell at the first synchronisation time at or after ``t0`` (the wave's start): the lead
        row is chosen from it (ledger D5), the same on every call and after a resume."""
        return next(cells[SIGNAL] for (t, _, _), cells in zip(self.history, self.cells) if t >= t0 - 1e-6)

    def polarity_time(self) -> float | None:
        return self.inner.polarity_time()

    def fields(self, t: float) -> np.ndarray:
        return np.vstack([self.inner.fields(t), self._fields[next(k for k in self._fields if abs(k - t) <= 1e-6)]])

    def state(self) -> dict[str, Any]:
        return {"kind": "sdf1", "inner": self.inner.state(), "S": self.solver.state(),
                "stepper": self.stepper.state(), "last": copy.deepcopy(self._last),
                "velocity": self.velocity.copy(), "cells": list(self.cells), "fields": dict(self._fields),
                "history": list(self.history)}

    def restore(self, state: Mapping[str, Any]) -> None:
        self.inner.restore(state["inner"])
        self.solver.set_state(state["S"])
        self.stepper.restore(state["stepper"])
        self._last, self.velocity = copy.deepcopy(state["last"]), np.array(state["velocity"])
        self.cells, self._fields = list(state["cells"]), dict(state["fields"])
        self.history = list(state["history"])


def with_sdf1(case: RunCase, inner: ChemistrySource, chem_mesh: LLPMesh, n_cells: int,
              centroid: Callable[[], np.ndarray], snapshot_times: np.ndarray) -> SDF1Source:
    """``inner`` with the case's SDF-1 (``case.sdf1``) on its stripe, S at its initial value."""
    cfg = case.sdf1
    stripe = stripe_grid(case.mech.geometry.layout(), cfg.margin, cfg.mesh_size, cfg.width)
    solver = SDF1(stripe.mesh, cfg.coefficients, initial=cfg.initial, level=cfg.level, held=stripe.ends,
                  linear_tolerance=case.chem.linear_tolerance)
    return SDF1Source(inner, solver, stripe, cfg.control(case.coupling.sync_interval), centroid,
                      chem_mesh.centroids, cell_mean_matrix(chem_mesh.cell_id, chem_mesh.areas, n_cells),
                      snapshot_times)
