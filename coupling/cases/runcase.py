"""Coupled case files: a chemistry base, a mechanics base, and only what differs.

    [case]
    description = "Fig. 5: only the bow row r18 coordinated"
    chemistry = "wt"            # cases/wt.toml (or a path ending .toml, relative to this file)
    mechanics = "coupled"       # cases/mech/coupled.toml (or a path)
    [coupling]
    c4_reading = "per_cell"     # per_cell, llp_mean, front_mean, none (Eq. 31; ledger A5)
    sync_interval = "600 s"     # both solvers meet this often (a whole number of cycles; ledger X2)
    polarity_time = "2 h"       # optional counterfactual: polarity at this time, not the chemistry's
    [run]
    duration = "24 h"           # a whole number of activation periods
    snapshots = 8               # field snapshots (XDMF, figures, movie frames: 4 per snapshot)
    checkpoint_every = 60       # optional: checkpoint every 60 cycles (default: every 5 min of wall time)
    [sdf1]                      # optional: the fifth species, SDF-1 (coupling/cases/sdf1case.py; ledger D1-D6)
    [mech.activation]           # overrides of the mechanics base, section by section
    coordinated_rows = [18]

``[chem.<section>]`` and ``[mech.<section>]`` tables are merged into the
bases key by key and then validated by the bases' own loaders, so an
unknown key is still an error; messages name this file.  The two bases must
describe one geometry.  In a coupled run the mechanics base's
``activation.mode``, ``activation.c4`` and ``run.cycles`` are not used: the
polarity switch decides the coordination, the chemistry gives c4, and the
duration gives the cycles.
"""

from __future__ import annotations

import copy
import math
import os
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

from llpmodel.coupling import ROOT
from llpmodel.coupling.llp.c4reading import C4_READINGS
from llpmodel.coupling.cases.case import (Case, CaseError, Reader, check_command, check_nesting, load_case,
                                          read_integer, read_toml)
from llpmodel.coupling.limits import excess
from llpmodel.coupling.cases.mechcase import MechCase, load_mech_case
from llpmodel.coupling.cases.sdf1case import KEYS as SDF1_KEYS, SDF1Config, read_sdf1

CASES_DIR = Path(os.environ.get("LLP_CASES_DIR", ROOT / "cases"))

_SECTIONS = {
    "case": {"description", "chemistry", "mechanics", "seed"},
    "coupling": {"c4_reading", "sync_interval", "polarity_time"},
    "run": {"duration", "snapshots", "checkpoint_every"},
    "sdf1": SDF1_KEYS,
}
#: tables of overrides of the two bases, checked by the bases' own loaders
_OVERRIDES = ("chem", "mech")
_SHARED_GEOMETRY = ("L", "l", "rc", "lf", "lr", "front_rows")
#: keys of the mechanics base that a coupled run replaces
UNUSED_MECH_KEYS = ("activation.mode", "activation.c4", "run.cycles")


@dataclass(frozen=True)
class CouplingConfig:
    """How the chemistry drives the mechanics; times in s."""

    c4_reading: str = "per_cell"
    sync_interval: float = 600.0
    #: counterfactual polarity time (s); None: the chemistry's own
    polarity_time: float | None = None


@dataclass(frozen=True)
class RunCase:
    name: str
    description: str
    source: str
    chem: Case
    mech: MechCase
    coupling: CouplingConfig
    duration: float
    snapshots: int
    #: cycles between checkpoints (None: every few minutes of wall time; coupling/run/checkpoint.py)
    checkpoint_every: int | None = None
    #: the fifth species and its reading (None: the paper's four species alone)
    sdf1: SDF1Config | None = None

    @property
    def cycles(self) -> int:
        return round(self.duration / self.mech.activation.period)

    @property
    def counterfactual(self) -> bool:
        return self.coupling.polarity_time is not None

    def with_overrides(self, hours: float | None = None, mesh_size: float | None = None) -> RunCase:
        """The command line's run length (h), rounded up to a whole number of synchronisation
        intervals (:func:`rounded_up`), and mechanics mesh size (µm)."""
        case = self
        if hours is not None:
            if not (math.isfinite(hours) and hours > 0):
                raise CaseError(f"--hours: {hours!r}: must be a positive number of hours")
            duration = rounded_up(hours * 3600.0, case.coupling.sync_interval)
            if case.coupling.polarity_time is not None and case.coupling.polarity_time > duration:
                raise CaseError(f"--hours: {hours!r}: shorter than {case.source}'s "
                                f"coupling.polarity_time ({case.coupling.polarity_time / 3600:g} h)")
            case = replace(case, duration=duration, chem=replace(case.chem, run=replace(case.chem.run,
                                                                                          duration=duration)))
            if why := case.too_long():
                raise CaseError(f"--hours: {hours!r}: {why}")
        if mesh_size is not None:
            case = replace(case, mech=case.mech.with_overrides(mesh_size=mesh_size))
        return case

    def too_long(self) -> str | None:
        """Why this run's series cannot be held (:mod:`llpmodel.coupling.limits`): its mechanics steps; None
        when they can."""
        return excess(self.cycles * self.mech.run.steps_per_cycle, "mechanics steps", "LLP_MAX_STEPS")

    def resolved(self) -> dict[str, Any]:
        return {"name": self.name, "description": self.description, "source": self.source,
                "duration_s": self.duration, "cycles": self.cycles, "snapshots": self.snapshots,
                "checkpoint_every": self.checkpoint_every,
                "coupling": asdict(self.coupling), "counterfactual_polarity": self.counterfactual,
                "chemistry": self.chem.resolved(), "mechanics": self.mech.resolved(),
                "mechanics_keys_not_used": list(UNUSED_MECH_KEYS),
                # absent, not None, without SDF-1: a four-species run's configuration is as it was
                **({} if self.sdf1 is None else {"sdf1": self.sdf1.resolved()})}


def rounded_up(duration: float, sync: float) -> float:
    """``duration`` (s) as the smallest whole number of synchronisation intervals ``sync`` (s) that
    holds it: a user asks for a time, the loop runs whole windows (a sync interval is a whole number
    of activation periods).  Within 1e-9 of a whole number is that number, not one more."""
    n = duration / sync
    return max(1, math.ceil(n - 1e-9 * max(1.0, n))) * sync


def _whole_periods(duration: float, period: float, sync: float, where: str) -> float:
    n = duration / sync
    if abs(n - round(n)) > 1e-9 * max(1.0, n) or round(n) < 1:
        raise CaseError(f"{where}: must be a whole number of synchronisation intervals ({sync:g} s)")
    return round(n) * sync


def _base(r: Reader, file: Path, key: str, folder: Path) -> Path:
    raw = r.get("case", key)
    if not isinstance(raw, str) or not raw:
        raise r.fail(f"case.{key}", raw, "must be a case name or a path ending .toml")
    path = (file.parent / raw) if raw.endswith(".toml") else folder / f"{raw}.toml"
    if not path.is_file():
        known = ", ".join(sorted(p.stem for p in folder.glob("*.toml")))
        raise r.fail(f"case.{key}", raw, f"no such base case ({path}; known: {known})")
    return path


def _merged(r: Reader, prefix: str, base: Path, overrides: Any) -> dict[str, Any]:
    data = copy.deepcopy(read_toml(base))
    if not isinstance(overrides, dict):
        raise r.fail(prefix, overrides, "must be a table of sections")
    for section, table in overrides.items():
        if not isinstance(table, dict):
            raise r.fail(f"{prefix}.{section}", table, "must be a table of keys of the base's section")
        data.setdefault(section, {})
        if not isinstance(data[section], dict):
            raise r.fail(f"{prefix}.{section}", table, f"the base {base} has no such section")
        data[section].update(table)
    return data


def load_run_case(path: str | Path, cases_dir: Path | None = None, data: dict[str, Any] | None = None,
                  where: str | None = None) -> RunCase:
    """Read and validate one coupled case file and its two bases (``data``: the file's tables
    as already read, e.g. with a sweep's overrides; ``where``: how messages name it)."""
    path = Path(path)
    folder = CASES_DIR if cases_dir is None else cases_dir
    if data is not None:
        check_nesting(where or path, data)        # before the deepcopy, which recurses (a file's is checked on read)
    raw = copy.deepcopy(read_toml(path) if data is None else data)
    check_command(where or path, raw, "llp run")
    overrides = {k: raw.pop(k) for k in _OVERRIDES if k in raw}
    r = Reader(where or path, raw, _SECTIONS, {"coupling", "sdf1"})
    chem_base = _base(r, path, "chemistry", folder)
    mech_base = _base(r, path, "mechanics", folder / "mech")
    chem_data = _merged(r, "chem", chem_base, overrides.get("chem", {}))
    mech_data = _merged(r, "mech", mech_base, overrides.get("mech", {}))
    seed = r.get("case", "seed", None)
    if seed is not None:
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise r.fail("case.seed", seed, "must be a whole number >= 0")
        mech_data.setdefault("case", {})["seed"] = seed
    chem = load_case(chem_base, chem_data, where=f"{path} (chem base {chem_base})")
    mech = load_mech_case(mech_base, mech_data, where=f"{path} (mech base {mech_base})")
    for key in _SHARED_GEOMETRY:
        a, b = getattr(chem.geometry, key), getattr(mech.geometry, key)
        if a != b:
            raise CaseError(f"{path}: geometry.{key}: the chemistry base says {a!r}, the mechanics "
                            f"base {b!r}; a coupled run needs one geometry")
    description = r.text("case", "description")
    reading = r.name("coupling", "c4_reading", C4_READINGS, default="per_cell")
    period = mech.activation.period
    sync = r.quantity("coupling", "sync_interval", "time", default=f"{period} s", positive=True)
    if abs(sync / period - round(sync / period)) > 1e-9 or round(sync / period) < 1:
        raise r.fail("coupling.sync_interval", r.get("coupling", "sync_interval"),
                     f"must be a whole number of activation periods ({period:g} s)")
    duration = r.quantity("run", "duration", "time", positive=True)
    try:
        duration = _whole_periods(duration, period, sync, f"{path}: run.duration = {r.get('run', 'duration')!r}")
    except CaseError:
        raise r.fail("run.duration", r.get("run", "duration"),
                     f"must be a whole number of synchronisation intervals ({sync:g} s)") from None
    polarity_time = None
    if r.get("coupling", "polarity_time", None) is not None:
        polarity_time = r.quantity("coupling", "polarity_time", "time")
        if polarity_time > duration:
            raise r.fail("coupling.polarity_time", r.get("coupling", "polarity_time"),
                         f"lies past the end of the run ({duration / 3600:g} h)")
    chem = replace(chem, run=replace(chem.run, duration=duration))
    snapshots = read_integer(r, "run", "snapshots")
    if why := excess(snapshots, "snapshots", "LLP_MAX_SNAPSHOTS"):
        raise r.fail("run.snapshots", snapshots, why)
    sdf1 = read_sdf1(r, chem.geometry) if "sdf1" in raw else None
    case = RunCase(name=path.stem, description=description, source=str(path), chem=chem, mech=mech,
                   coupling=CouplingConfig(reading, sync, polarity_time), duration=duration,
                   snapshots=snapshots, checkpoint_every=read_integer(r, "run", "checkpoint_every", default=None),
                   sdf1=sdf1)
    if why := case.too_long():
        raise r.fail("run.duration", r.get("run", "duration"), why)
    return case
