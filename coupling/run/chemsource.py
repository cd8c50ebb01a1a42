"""The chemistry side of a coupled run: live (FiPy) or replayed from a recording.

The coupling is one-way (the chemistry stays on the reference configuration,
ledger X1), so the chemistry a coupled run needs is: the per-cell means of the
four species at every synchronisation time, the fields at the snapshot times,
and the polarity latch.  :class:`LiveChemistry` computes them with the
resumable step controller; :class:`Recording` keeps them, and is cached on
disk keyed by the chemistry's resolved configuration, the times, and the
source of the code that made it, so the eight leader runs that share the
wild-type chemistry compute it once.  A two-way option (chemistry on the
deforming domain) would be a third source with the same two methods.
"""

from __future__ import annotations

import copy
import hashlib
import json
import os
import tempfile
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from llpmodel.chem.fvmesh import fipy_mesh
from llpmodel.chem.model import SPECIES, VARIANTS
from llpmodel.chem.solver import ReactionDiffusion
from llpmodel.chem.stepping import Stepper
from llpmodel.coupling.cases.case import Case
from llpmodel.coupling.llp.mesh import LLPMesh, cache_dir
from llpmodel.coupling.files import shared, uncached
from llpmodel.coupling.run.output import source_version
from llpmodel.coupling.llp.polarity import Regions
from llpmodel.coupling.run.trackers import PolarityTimes, RegionMeans
from llpmodel.coupling.llp.transfer import cell_mean_matrix

#: files whose source decides a recording's numbers (part of the cache key)
_CODE = ("chem/*.py", "coupling/llp/polarity.py", "coupling/llp/transfer.py", "coupling/run/chemsource.py",
         "coupling/run/trackers.py", "coupling/llp/mesh.py", "coupling/cases/case.py", "coupling/llp/units.py")


class ChemistrySource(Protocol):
    #: the rows of :meth:`fields`
    field_names: tuple[str, ...]

    def advance_to(self, t: float) -> np.ndarray:
        """Per-cell means (species x cells, in SPECIES order) at time ``t`` (s), a synchronisation time."""

    def latest(self) -> np.ndarray:
        """The per-cell means of the last :meth:`advance_to` (what a resumed loop starts from)."""

    def polarity_time(self) -> float | None:
        """When the case's polarity reading first held (s), as far as the chemistry has run."""

    def fields(self, t: float) -> np.ndarray:
        """The species (species x chemistry triangles) at a snapshot time ``t`` already reached."""

    def state(self) -> dict[str, Any]:
        """Everything the next :meth:`advance_to` depends on (a checkpoint, coupling/run/checkpoint.py)."""

    def restore(self, state: Mapping[str, Any]) -> None:
        """Continue from :meth:`state`."""


@dataclass
class Recording:
    """What a coupled run takes from its chemistry; enough to replay it exactly."""

    sync_times: np.ndarray
    cell_means: np.ndarray                      # (n_sync, species, cells)
    snapshot_times: np.ndarray
    fields: np.ndarray                          # (n_snapshots, species, chemistry triangles)
    polarity_s: dict[str, float | None]         # latch time per reading
    region_means: dict[str, list[float]]
    stats: dict[str, Any] = field(default_factory=dict)

    def save(self, path: Path) -> None:
        """Atomically: written under a temporary name, then renamed."""
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".npz")
        try:
            shared(fd)
            os.close(fd)
            meta = json.dumps({"polarity_s": self.polarity_s, "region_means": self.region_means,
                               "stats": self.stats})
            np.savez(tmp, sync_times=self.sync_times, cell_means=self.cell_means,
                     snapshot_times=self.snapshot_times, fields=self.fields, meta=np.array(meta))
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise

    def cache(self, path: Path) -> None:
        """:meth:`save` into the cache: a write that fails (a full disk) is said in one line on stderr
        (:func:`llpmodel.coupling.files.uncached`) and the run goes on, as the cache only saves time."""
        try:
            self.save(path)
        except OSError as err:
            if err.errno is None:
                raise
            uncached(err, path)

    @classmethod
    def load(cls, path: Path) -> Recording:
        with np.load(path) as data:
            meta = json.loads(str(data["meta"]))
            return cls(data["sync_times"], data["cell_means"], data["snapshot_times"], data["fields"],
                       meta["polarity_s"], meta["region_means"], meta["stats"])


def code_version() -> str:
    return source_version(_CODE)


def recording_path(case: Case, mesh: LLPMesh, sync_times: np.ndarray, snapshot_times: np.ndarray) -> Path:
    key = {"case": case.resolved() | {"name": None, "source": None, "description": None},
           "mesh": [int(mesh.n_triangles), float(mesh.points.sum())],
           "sync": [float(sync_times[0]), float(sync_times[-1]), len(sync_times)],
           "snapshots": [float(t) for t in snapshot_times], "code": code_version()}
    h = hashlib.sha256(json.dumps(key, sort_keys=True, default=str).encode()).hexdigest()[:20]
    return cache_dir() / "chemistry" / f"chem-{h}.npz"


class LiveChemistry:
    """The case's chemistry on ``mesh``, advanced by the error-controlled steps of :class:`Stepper`.

    ``advance_to`` must be called at increasing synchronisation times; the
    steps land on each (they are never shortened to the mechanics' step).
    Records what :class:`Recording` holds as it goes.
    """

    field_names = SPECIES

    def __init__(self, case: Case, mesh: LLPMesh, n_cells: int, sync_times: np.ndarray,
                 snapshot_times: np.ndarray) -> None:
        front = mesh.front
        initial = {s: np.where(front, case.initial.front[s], case.initial.rear[s]) for s in SPECIES}
        self.system = ReactionDiffusion(fipy_mesh(mesh.points, mesh.triangles), front.astype(float),
                                        case.coefficients, VARIANTS[case.embryo], initial,
                                        case.linear_tolerance)
        self.case = case
        regions = Regions(front=front, areas=mesh.areas)
        self.means = RegionMeans(regions)
        self.polarity = PolarityTimes(case.polarity, regions)
        self._mean = cell_mean_matrix(mesh.cell_id, mesh.areas, n_cells)
        self.sync_times = np.asarray(sync_times, float)
        self.snapshot_times = np.asarray(snapshot_times, float)
        self._cells: list[np.ndarray] = []
        self._fields: dict[float, np.ndarray] = {}
        state = self.system.state()
        for obs in (self.means, self.polarity):
            obs.handle(0.0, state)
        self.stepper = Stepper(self.system, 0.0, case.steps, on_step=self._on_step)

    def _on_step(self, t: float, system: ReactionDiffusion) -> None:
        state = system.state()
        self.means.handle(t, state)
        self.polarity.handle(t, state)

    def advance_to(self, t: float) -> np.ndarray:
        if t > self.stepper.t:
            self.stepper.advance_to(t)
        state = self.system.state()
        cells = np.stack([self._mean @ state[s] for s in SPECIES])
        self._cells.append(cells)
        if np.any(np.isclose(self.snapshot_times, t, rtol=0, atol=1e-6)):
            self._fields[float(t)] = np.stack([state[s] for s in SPECIES])
        return cells

    def fields(self, t: float) -> np.ndarray:
        return next(v for k, v in self._fields.items() if abs(k - t) <= 1e-6)

    def latest(self) -> np.ndarray:
        return self._cells[-1]

    def polarity_time(self) -> float | None:
        return self.polarity.switches[self.case.polarity.reading].time

    def state(self) -> dict[str, Any]:
        return {"kind": "live", "species": self.system.state(), "stepper": self.stepper.state(),
                "region_means": copy.deepcopy(self.means.series),
                "polarity_s": {name: sw.time for name, sw in self.polarity.switches.items()},
                "cells": list(self._cells), "fields": dict(self._fields)}

    def restore(self, state: Mapping[str, Any]) -> None:
        self.system.set_state(state["species"])
        self.stepper.restore(state["stepper"])
        self.means.series = copy.deepcopy(state["region_means"])
        for name, t in state["polarity_s"].items():
            self.polarity.switches[name].time = t
        self._cells, self._fields = list(state["cells"]), dict(state["fields"])

    def recording(self) -> Recording:
        s = self.stepper.stats
        stats = {"accepted": s.accepted, "rejected": s.rejected, "dt_min_s": float(s.dt_smallest),
                 "dt_max_s": float(s.dt_largest), "max_local_error": float(s.max_error),
                 "bound_rejections": s.bound_rejections, "max_clipped_excursion": s.max_excursion}
        reached = np.array([t for t in self.snapshot_times if t <= self.stepper.t + 1e-6])
        n_species, n_triangles = len(SPECIES), self.system.state()["W"].size
        return Recording(self.sync_times[:len(self._cells)], np.stack(self._cells), reached,
                         np.stack([self.fields(t) for t in reached]) if reached.size
                         else np.empty((0, n_species, n_triangles)),
                         {k: self.polarity.switches[k].time for k in self.polarity.switches},
                         self.means.series, stats)


class FixedChemistry:
    """No chemistry: c4 held at given per-cell values and a polarity time set beforehand.

    What ``llp mech`` runs on (prescribed activation): the coupled loop with
    this source is the mechanics under Eq. 31 with constant c4.
    """

    field_names = SPECIES

    def __init__(self, c4: np.ndarray, polarity_time: float | None) -> None:
        self.cells = np.zeros((len(SPECIES), len(c4)))
        self.cells[SPECIES.index("c4")] = c4
        self.t = polarity_time

    def advance_to(self, t: float) -> np.ndarray:
        return self.cells

    def latest(self) -> np.ndarray:
        return self.cells

    def polarity_time(self) -> float | None:
        return self.t

    def state(self) -> dict[str, Any]:
        return {"kind": "fixed"}

    def restore(self, state: Mapping[str, Any]) -> None:
        pass

    def fields(self, t: float) -> np.ndarray:
        raise LookupError("prescribed activation has no chemistry fields")


class Replay:
    """A :class:`Recording` played back: the same numbers as the live chemistry that made it."""

    field_names = SPECIES

    def __init__(self, recording: Recording, reading: str) -> None:
        self.recording = recording
        self.reading = reading
        self._next = 0

    def advance_to(self, t: float) -> np.ndarray:
        k = self._next
        if not np.isclose(self.recording.sync_times[k], t, rtol=0, atol=1e-6):
            raise ValueError(f"the recording's synchronisation time {k} is "
                             f"{self.recording.sync_times[k]} s, not {t} s")
        self._next += 1
        return self.recording.cell_means[k]

    def latest(self) -> np.ndarray:
        return self.recording.cell_means[self._next - 1]

    def state(self) -> dict[str, Any]:
        return {"kind": "replay", "next": self._next}

    def restore(self, state: Mapping[str, Any]) -> None:
        self._next = int(state["next"])

    def polarity_time(self) -> float | None:
        """The latch, known only once the replay has reached it (as with the live chemistry)."""
        t = self.recording.polarity_s[self.reading]
        reached = self.recording.sync_times[max(self._next - 1, 0)]
        return t if t is not None and t <= reached + 1e-6 else None

    def fields(self, t: float) -> np.ndarray:
        k = int(np.flatnonzero(np.isclose(self.recording.snapshot_times, t, rtol=0, atol=1e-6))[0])
        return self.recording.fields[k]
