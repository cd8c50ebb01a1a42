"""Sweep files: one base case, the runs made of it, and the seeds.

    [sweep]
    description = "wild-type distance against the ECM stiffness and alpha_c"
    base = "wt"                 # a case of cases/run (kind "run") or cases/mech (kind "mech"), or a path,
                                # or a list of them: every run is made of each
    ledger = "A5"               # optional: the ledger entry (docs/interpretation.md) the sweep reads
    note = "..."                # optional: what a reader of its results must know
    kind = "run"                # run (coupled, llp run) or mech (llp mech)
    hours = 24                  # optional: simulated hours of each run (kind run); cycles = N for kind mech
    seeds = 1                   # seeds 0 .. N-1 of the uncoordinated cells, or a list such as [0, 4, 7]
    [set]                       # optional: overrides of every run, not swept (e.g. a screening fidelity)
    "mech.geometry.mesh_size" = "1.5 um"
    [grid]                      # every combination of the listed values ...
    "mech.mechanics.E_ecm" = ["100 Pa", "1 kPa", "10 kPa"]
    "mech.activation.alpha_c" = ["1.5 um", "2 um"]
    # ... or, instead of [grid], a list of runs, each a table of overrides:
    # [[runs]]
    # "coupling.c4_reading" = "none"

A key is a dotted path into the base case file (``section.key``; for a
coupled case also ``mech.<section>.<key>`` and ``chem.<section>.<key>``, as
in its own override tables).  Every run is built and validated by the case
loader before anything starts, so a key the case does not have, or a value
it refuses, is one line naming the sweep file, the run and the key.
"""

from __future__ import annotations

import copy
import itertools
from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from llpmodel.coupling.cases.case import CaseError, check_command, read_toml
from llpmodel.coupling.cases.mechcase import MechCase, load_mech_case
from llpmodel.coupling.cases.runcase import CASES_DIR, RunCase, load_run_case

KINDS = {"run": CASES_DIR / "run", "mech": CASES_DIR / "mech"}
_KEYS = {"sweep": {"description", "base", "kind", "hours", "cycles", "seeds", "ledger", "note"}}


@dataclass(frozen=True)
class SweepRun:
    """One run of a sweep: its name, its base case (file stem), its overrides of the base, its seed
    and the case they make."""

    name: str
    base: str
    overrides: dict[str, Any]
    seed: int
    case: RunCase | MechCase


@dataclass(frozen=True)
class Sweep:
    name: str
    description: str
    source: Path
    kind: str
    bases: tuple[Path, ...]
    #: the swept keys; "base" first when the sweep has several bases
    swept: tuple[str, ...]
    runs: tuple[SweepRun, ...]
    fixed: dict[str, Any]
    ledger: str = ""
    note: str = ""

    @property
    def hours(self) -> float:
        """The simulated hours of the sweep's runs (the first run's: a sweep's runs share their duration)."""
        return self.runs[0].case.duration / 3600.0

    def runs_folder(self, out: Path) -> Path:
        """Where ``llp sweep --out OUT`` puts this sweep's run folders: OUT/<sweep>/runs."""
        return out / self.name / "runs"


def _fail(path: Path, key: str, value: Any, why: str) -> CaseError:
    return CaseError(f"{path}: {key} = {value!r}: {why}")


def with_overrides(raw: Mapping[str, Any], overrides: Mapping[str, Any]) -> dict[str, Any]:
    """The case file's tables with each dotted ``section.key`` (or ``mech.section.key``) set."""
    data = copy.deepcopy(dict(raw))
    for dotted, value in overrides.items():
        *tables, key = dotted.split(".")
        node = data
        for name in tables:
            node = node.setdefault(name, {})
            if not isinstance(node, dict):
                raise CaseError(f"{dotted}: {name} is a value in the base case, not a table")
        node[key] = value
    return data


def _bases(path: Path, kind: str, raw: Any) -> list[Path]:
    if isinstance(raw, list) and raw and len(set(map(str, raw))) == len(raw):
        return [_base(path, kind, r) for r in raw]
    return [_base(path, kind, raw)]


def _base(path: Path, kind: str, raw: Any) -> Path:
    if not isinstance(raw, str) or not raw:
        raise _fail(path, "sweep.base", raw, "must be a case name or a path ending .toml, or a list of distinct ones")
    base = (path.parent / raw) if raw.endswith(".toml") else KINDS[kind] / f"{raw}.toml"
    if not base.is_file():
        known = ", ".join(sorted(p.stem for p in KINDS[kind].glob("*.toml")))
        raise _fail(path, "sweep.base", raw, f"no such {kind} case ({base}; known: {known})")
    return base


def _seeds(path: Path, raw: Any) -> list[int]:
    if isinstance(raw, int) and not isinstance(raw, bool) and raw >= 1:
        return list(range(raw))
    if (isinstance(raw, list) and raw
            and all(isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in raw)
            and len(set(raw)) == len(raw)):
        return list(raw)
    raise _fail(path, "sweep.seeds", raw, "give a count >= 1 or a list of distinct whole numbers >= 0")


def _override_sets(path: Path, doc: dict[str, Any]) -> tuple[tuple[str, ...], list[dict[str, Any]]]:
    grid, runs = doc.get("grid"), doc.get("runs")
    if (grid is None) == (runs is None):
        raise CaseError(f"{path}: give either a [grid] table or a list of [[runs]], not {'both' if grid else 'neither'}")
    if grid is not None:
        if not isinstance(grid, dict) or not grid:
            raise _fail(path, "grid", grid, "must list at least one key with its values")
        for key, values in grid.items():
            if not isinstance(values, list) or not values:
                raise _fail(path, f"grid.{key}", values, "must be a non-empty list of values")
        keys = tuple(grid)
        return keys, [dict(zip(keys, combo)) for combo in itertools.product(*grid.values())]
    if not isinstance(runs, list) or not runs or not all(isinstance(r, dict) for r in runs):
        raise _fail(path, "runs", runs, "must be a non-empty list of tables of overrides")
    return tuple(dict.fromkeys(k for r in runs for k in r)), [dict(r) for r in runs]


def load_sweep(path: str | Path) -> Sweep:
    """Read a sweep file and build (and so validate) every one of its runs."""
    path = Path(path)
    doc = read_toml(path)
    check_command(path, doc, "llp sweep")
    return sweep_from(path, doc)


def sweep_from(path: Path, doc: dict[str, Any], name: str | None = None) -> Sweep:
    """The sweep of a parsed sweep file's tables ``doc``, named ``name`` (default: the file's stem) and
    its runs after it; relative bases are found beside ``path``, which errors name (a calibration's
    designs are sweeps of this kind, made in memory: coupling/studies/calibrate.py)."""
    name = path.stem if name is None else name
    unknown = set(doc) - {"sweep", "grid", "runs", "set"}
    if unknown:
        raise CaseError(f"{path}: unknown table(s) {sorted(unknown)}; a sweep file has [sweep], [grid] or [[runs]], "
                        "and optionally [set]")
    head = doc.get("sweep")
    if not isinstance(head, dict):
        raise CaseError(f"{path}: needs a [sweep] table naming the base case")
    for key in set(head) - _KEYS["sweep"]:
        raise _fail(path, f"sweep.{key}", head[key], f"unknown key (known: {', '.join(sorted(_KEYS['sweep']))})")
    kind = head.get("kind", "run")
    if not isinstance(kind, str) or kind not in KINDS:
        raise _fail(path, "sweep.kind", kind, f"must be one of {', '.join(KINDS)}")
    bases = _bases(path, kind, head.get("base"))
    if len({b.stem for b in bases}) < len(bases):
        raise _fail(path, "sweep.base", head.get("base"), "two bases with one file name")
    seeds = _seeds(path, head.get("seeds", 1))
    length = head.get("hours" if kind == "run" else "cycles")
    other = "cycles" if kind == "run" else "hours"
    if other in head:
        raise _fail(path, f"sweep.{other}", head[other], f"a {kind} sweep sets {'hours' if kind == 'run' else 'cycles'}")
    swept, sets = _override_sets(path, doc)
    fixed = doc.get("set", {})
    if not isinstance(fixed, dict):
        raise _fail(path, "set", fixed, "must be a table of overrides")
    for key in set(fixed) & set(swept):
        raise _fail(path, f"set.{key}", fixed[key], "is swept too: give it in [set] or in the sweep, not both")
    runs = []
    width = len(str(len(sets) * len(seeds) - 1))
    for base in bases:
        raw = read_toml(base)
        prefix = name if len(bases) == 1 else base.stem
        for i, (overrides, seed) in enumerate(itertools.product(sets, seeds)):
            run_name = f"{prefix}-{i:0{width}d}"
            where = f"{path} (run {run_name}: {overrides}, seed {seed})"
            try:
                data = with_overrides(raw, {**fixed, **overrides, "case.seed": seed})
                case = _case(kind, base, data, run_name, length)
            except CaseError as err:
                raise CaseError(f"{where}: {err}") from None
            runs.append(SweepRun(run_name, base.stem, overrides, seed, case))
    description, ledger, note = head.get("description", ""), head.get("ledger", ""), head.get("note", "")
    if not isinstance(description, str):
        raise _fail(path, "sweep.description", description, "must be text")
    if not isinstance(ledger, str):
        raise _fail(path, "sweep.ledger", ledger, "must be a ledger entry such as \"A5\"")
    if not isinstance(note, str):
        raise _fail(path, "sweep.note", note, "must be text")
    return Sweep(name, description, path, kind, tuple(bases),
                 ("base", *swept) if len(bases) > 1 else swept, tuple(runs), dict(fixed), ledger, note)


def _case(kind: str, base: Path, data: dict[str, Any], name: str, length: Any) -> RunCase | MechCase:
    if length is not None and (isinstance(length, bool) or not isinstance(length, (int, float))
                               or (kind == "mech" and not isinstance(length, int))):
        raise CaseError(f"sweep.{'hours' if kind == 'run' else 'cycles'} = {length!r}: must be a "
                        f"{'number of hours' if kind == 'run' else 'whole number of cycles'}")
    if kind == "run":
        case = load_run_case(base, data=data)
        case = case.with_overrides(hours=float(length)) if length is not None else case
    else:
        case = load_mech_case(base, data)
        case = case.with_overrides(cycles=int(length)) if length is not None else case
    return replace(case, name=name)
