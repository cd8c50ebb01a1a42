"""The Python API: what the ``llp`` commands do, from a script or a notebook.

    import llpmodel.coupling.api as llp

    case = llp.load("wt", overrides={"mech.mechanics.E_ecm": "10 kPa"})   # cases/run/wt.toml, changed
    res = llp.run(case, hours=3.0)                 # no run folder: nothing is written
    res.bow_um[-1] - res.bow_um[0]                 # == res.summary["bow_displacement_um"]
    res = llp.run(case, hours=3.0, out="runs")     # the run folder runs/wt, as ``llp run`` writes it
    fields = llp.open_fields(res.folder)           # its fields.xdmf, on the deformed configuration too
    table = llp.sweep("cases/sweeps/wt_ecm_alpha.toml", out="runs/sweeps", workers=2)

Three kinds of case, as the three run commands take them: ``"chem"`` (the
reaction-diffusion system alone, Eqs 1-4 and 15-26, ``llp chem``), ``"mech"``
(the mechanics under prescribed activation, Eqs 5-7, 27-29 and 31, ``llp mech``)
and ``"run"`` (the coupled run, ``llp run``: the polarity switch of Eq. 30
decides the coordination, each cell's c4 scales its active strain, Eq. 31).
Every error of input (a case, an override, a length, a folder) is a
:class:`CaseError` of one line naming the file, the key and the value; the
command line prints it and exits with status 2.  A run whose mechanics leaves
equilibrium raises :class:`~llpmodel.coupling.run.output.RunFailed` (its folder,
when it has one, holds what was computed).  A run folder that another run is
writing, or a disk that cannot take a run, raises
:class:`~llpmodel.coupling.files.WriteError` (an OSError) of one line naming the
path, with nothing of the run left behind.  ``docs/api.md`` has a worked
example of each run type and the command each function stands behind.
"""

from __future__ import annotations

import json
import math
import numbers
import os
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager, nullcontext
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import meshio
import numpy as np

from llpmodel.coupling import DOCS
from llpmodel.coupling.cases.case import Case, CaseError, load_case, read_toml
from llpmodel.coupling.cases.mechcase import MechCase, load_mech_case
from llpmodel.coupling.cases.runcase import CASES_DIR, RunCase, load_run_case
from llpmodel.coupling.cases.sweepspec import KINDS, Sweep, load_sweep, with_overrides
from llpmodel.coupling.files import WriteError, remove_orphans_under, unwritable as unwritable_folder
from llpmodel.coupling.llp.mesh import unusable_cache

__all__ = ["CaseError", "Fields", "Result", "Sweep", "calibrate", "case_path", "case_paths", "compare_chem",
           "configure", "dask_client", "kind_of", "load", "load_calibration", "load_sweep", "open_fields", "report", "robustness", "run", "sdf1_report", "sweep",
           "unwritable", "WriteError"]

AnyCase = Case | MechCase | RunCase

#: where a case name of each kind is looked up
FOLDERS: dict[str, Path] = {"run": KINDS["run"], "mech": KINDS["mech"], "chem": CASES_DIR}
#: the case each command runs when given none
DEFAULT_CASES = {"run": "wt", "mech": "coordinated", "chem": "wt"}
_LOADERS = {"run": lambda path, data, where: load_run_case(path, data=data, where=where),
            "mech": load_mech_case, "chem": load_case}


# --- cases ---------------------------------------------------------------------------------------

def case_path(name: str | Path, kind: str = "run") -> Path:
    """The file of a case.  A bare name (no ``.toml``, no folder separator) is first the kind's
    shipped case ``<name>.toml`` (:data:`FOLDERS`), so that a folder ``wt`` in the working folder
    does not hide the wild type; a path is itself, or else relative to the shipped cases
    (``"variants/dkk1_polarised"``)."""
    folder = _folder(kind)
    path = Path(name)
    bare = path.suffix != ".toml" and os.sep not in str(name)
    candidate = folder / f"{name}.toml"
    if bare and candidate.is_file():
        return candidate
    if path.exists():
        return path
    if not bare:
        shipped = CASES_DIR / path.with_suffix(".toml")
        return shipped if shipped.is_file() else path        # the loader names a missing file
    known = ", ".join(sorted(p.stem for p in folder.glob("*.toml")))
    raise CaseError(f"{name}: no such case file, and {candidate}: no such case file either (known: {known})")


def case_paths(names: Sequence[str | Path], kind: str = "run") -> list[Path]:
    """The case files of several names (as :func:`case_path`), a folder standing for the case files
    it holds; no names: the kind's default case (:data:`DEFAULT_CASES`).  Two files of one name
    (``cases/run/wt.toml`` and ``cases/sdf1/wt.toml``, or one file twice) are refused: a case's run
    folder is ``<out>/<name>``, so the second run would replace the first."""
    paths: list[Path] = []
    for name in names or [DEFAULT_CASES[kind]]:
        path = case_path(name, kind)          # a shipped case before a folder of its name
        if path.is_dir():
            # not a hidden file: an editor's lock (emacs's .#wt.toml) or a temporary a killed write left
            found = sorted(p for p in path.glob("*.toml") if not p.name.startswith("."))
            if not found:
                raise CaseError(f"{path}: folder holds no case files (*.toml)")
            paths.extend(found)
        else:
            paths.append(path)
    first: dict[str, Path] = {}
    for path in paths:
        if path.stem in first:             # every loader names its case after the file's stem
            raise CaseError(f"{first[path.stem]} and {path}: two cases named {path.stem}, whose runs would "
                            f"write one folder <out>/{path.stem}: rename one, or run them into two output folders")
        first[path.stem] = path
    return paths


def load(name: str | Path | None = None, kind: str = "run", overrides: Mapping[str, Any] | None = None) -> AnyCase:
    """A case by name or file (:func:`case_path`; None: the kind's default), validated, with ``overrides``.

    ``overrides`` are the dotted keys of sweep files
    (:func:`llpmodel.coupling.cases.sweepspec.with_overrides`): ``"section.key"`` of the case file,
    and for a coupled case also ``"mech.section.key"`` and ``"chem.section.key"`` of its two bases;
    values are written as in the file, with their units (``{"mech.mechanics.E_ecm": "10 kPa",
    "coupling.c4_reading": "llp_mean"}``).  The case loader then validates the result as it does a
    file, so a key the case has not or a value it refuses is a CaseError naming the key.  A run
    folder's ``case.toml`` is the file as given; its ``config.json`` shows the overrides applied.
    """
    kind = _kind(kind)
    path = case_path(DEFAULT_CASES[kind] if name is None else name, kind)
    if not overrides:
        return _LOADERS[kind](path, None, None)
    if not isinstance(overrides, Mapping):
        raise CaseError(f"overrides = {overrides!r}: must be a mapping of dotted keys to values")
    for key in overrides:
        if not (isinstance(key, str) and "." in key and all(key.split("."))):
            raise CaseError(f"overrides: {key!r}: a key is a dotted path such as 'mech.mechanics.E_ecm'")
    where = f"{path} with overrides {dict(overrides)}"
    try:
        return _LOADERS[kind](path, with_overrides(read_toml(path), overrides), where)
    except CaseError as err:
        message = str(err)
        raise CaseError(message if message.startswith(where) else f"{where}: {message}") from None


def kind_of(case: AnyCase) -> str:
    """``"chem"``, ``"mech"`` or ``"run"``: which run ``case`` makes."""
    for kind, cls in (("run", RunCase), ("mech", MechCase), ("chem", Case)):
        if isinstance(case, cls):
            return kind
    raise CaseError(f"{type(case).__name__}: not a case (load one with load())")


def configure(case: AnyCase, hours: float | None = None, cycles: int | None = None,
              mesh_size: float | None = None) -> AnyCase:
    """``case`` with the run length and mesh of the command line: ``hours`` of simulated time
    (chemistry and coupled cases; a coupled run's rounded up to a whole number of synchronisation
    intervals, its ``duration`` saying what runs), ``cycles`` of activation (mechanics cases),
    ``mesh_size`` in µm (of the mechanics mesh in a coupled case).  Too long a run or too fine a
    mesh is refused here, before any work."""
    kind = kind_of(case)
    _check("hours", hours)
    _check("cycles", cycles, whole=True)
    _check("mesh_size", mesh_size)
    if kind == "mech":
        if hours is not None:
            raise CaseError(f"hours = {hours!r}: the mechanics case {case.name} runs for a number of cycles: "
                            "give cycles")
        return case.with_overrides(cycles=cycles, mesh_size=mesh_size)
    if cycles is not None:
        raise CaseError(f"cycles = {cycles!r}: the {'coupled' if kind == 'run' else 'chemistry'} case "
                        f"{case.name} runs for a time: give hours")
    return case.with_overrides(hours=hours, mesh_size=mesh_size)


def _check(name: str, value: Any, whole: bool = False) -> None:
    """A one-line CaseError unless ``value`` is None or a positive finite number (whole if ``whole``)."""
    if value is None:
        return
    number = isinstance(value, numbers.Integral if whole else numbers.Real) and not isinstance(value, bool)
    if not (number and math.isfinite(value) and value > 0):
        raise CaseError(f"{name} = {value!r}: must be a positive {'whole number' if whole else 'finite number'}")


def _kind(kind: Any) -> str:
    if kind not in FOLDERS:
        raise CaseError(f"kind = {kind!r}: must be one of {', '.join(FOLDERS)}")
    return kind


def _folder(kind: str) -> Path:
    return FOLDERS[_kind(kind)]


# --- runs ----------------------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class Result:
    """A finished run: its summary, its series as numpy arrays, its folder.

    The series are the summary's own (``summary.json``), one value per mechanics step
    (coupled and mechanics runs: ``t_h``, ``bow_um``, ``centroid_um``, ``stress_pa``) or
    per cycle (``per_cycle``, ``c4_per_cycle``); a series a run type has not is None.
    """

    #: ``"chem"``, ``"mech"`` or ``"run"``
    kind: str
    #: the case as run: after the overrides, hours, cycles and mesh size
    case: AnyCase
    #: exactly the content of the run's ``summary.json`` (also when no folder was written)
    summary: dict[str, Any]
    #: the run folder, ``<out>/<case name>``; None when run with ``out=None``
    folder: Path | None
    #: hours: of each mechanics step from t = 0 (coupled, mechanics); of the chemistry's output
    #: times, the snapshots of its ``fields.xdmf`` (chemistry)
    t_h: np.ndarray
    #: x of the bow (the LLP's front tip on the migration axis) at each step, µm
    bow_um: np.ndarray | None
    #: x of the LLP's centroid at each step, µm
    centroid_um: np.ndarray | None
    #: the area mean of the in-plane von Mises Cauchy stress (Eqs 5-7) over the LLP (cells and
    #: ECM) at each step, Pa: ``{"von_mises_llp": ...}`` in a coupled run (the one stress reading the
    #: summary holds per step; the four readings per cycle are in ``per_cycle``),
    #: ``{"von_mises": ...}`` in a mechanics run
    stress_pa: dict[str, np.ndarray] | None
    #: the coupled run's per-cycle series, at each cycle's end (``summary["per_cycle"]``): ``t_s``,
    #: the four stress readings (Pa), ``alignment_axis``, ``alignment_x``, ``coordinated_fraction``
    #: and ``c4_mean``
    per_cycle: dict[str, np.ndarray] | None
    #: the c4 the mechanics used, one value per cycle: the mean over the cells (unweighted) of the c4
    #: that scaled each cell's active strain (Eq. 31, after the case's c4 reading) at the cycle's end
    #: (``per_cycle["c4_mean"]``); coupled runs only
    c4_per_cycle: np.ndarray | None
    #: when the cxcr4b-cxcr7b switch (Eq. 30) polarised the LLP, h: the chemistry's, or in a coupled
    #: case with ``coupling.polarity_time`` that counterfactual time; None when it never did, and in
    #: mechanics runs
    polarity_h: float | None
    #: front and rear area means of each species at every accepted chemistry step, with their
    #: ``t_h`` (``summary["region_means"]``); chemistry runs only
    region_means: dict[str, np.ndarray] | None
    #: the run module's own result (a chemistry run's holds its mesh and final fields)
    run_result: Any = field(repr=False)


def run(case: AnyCase, *, hours: float | None = None, cycles: int | None = None, out: str | Path | None = None,
        progress: bool = False, mesh_size: float | None = None, use_cache: bool = True,
        checkpoint_every: int | None = None, resume: bool = False) -> Result:
    """Run ``case`` (after :func:`configure` with ``hours``, ``cycles`` and ``mesh_size``) and return its
    :class:`Result`.

    ``out``: the parent of the run folder, which is written as the commands write it (the folder
    appears whole when the run ends, or not at all); None writes nothing.  ``progress``: a bar in
    simulated hours on stderr.  Coupled runs only: ``use_cache`` replays a cached recording of the
    case's chemistry (``False`` computes it live, as ``--no-cache``).  Coupled and mechanics runs
    with ``out``: a checkpoint beside the folder every ``checkpoint_every`` cycles (default: the
    case's ``run.checkpoint_every``, else every few minutes of wall time), and ``resume`` continues
    from the one there.  A run whose mechanics leaves equilibrium raises
    :class:`~llpmodel.coupling.run.output.RunFailed` once its folder (if any) holds what was computed.
    """
    case = configure(case, hours, cycles, mesh_size)
    kind = kind_of(case)
    _check("checkpoint_every", checkpoint_every, whole=True)
    root = None if out is None else Path(out)
    if root is not None and (why := unwritable(root)) is not None:
        raise CaseError(f"out = {str(root)!r}: {why}")
    if (why := unusable_cache()) is not None:
        raise CaseError(why)
    # the run modules load the solvers (FiPy, numba, PARDISO): imported when a run starts, so that
    # loading cases and reading results stays quick
    from llpmodel.coupling.run.checkpoint import CheckpointError

    try:
        if kind == "chem":
            if checkpoint_every is not None or resume:
                raise CaseError(f"{case.name}: a chemistry run does not checkpoint (checkpoint_every, resume)")
            from llpmodel.coupling.run.chemrun import run_chem

            raw = run_chem(case, root, progress=progress)
        elif kind == "mech":
            from llpmodel.coupling.run.mechrun import run_mech

            raw = run_mech(case, root, progress=progress, checkpoint_every=checkpoint_every, resume=resume)
        else:
            from llpmodel.coupling.run.coupledrun import run_coupled

            raw = run_coupled(case, root, progress=progress, use_cache=use_cache,
                              checkpoint_every=checkpoint_every, resume=resume)
    except CheckpointError as err:
        raise CaseError(str(err)) from None
    return _result(kind, raw)


def _result(kind: str, raw: Any) -> Result:
    # what summary.json holds: JSON's types (lists, not tuples), whether or not a folder was written
    s = json.loads(json.dumps(raw.summary))
    if kind == "chem":
        from llpmodel.coupling.run.chemrun import output_times

        return Result(kind, raw.case, s, raw.folder, t_h=np.asarray(output_times(raw.case)) / 3600.0,
                      bow_um=None, centroid_um=None, stress_pa=None, per_cycle=None, c4_per_cycle=None,
                      polarity_h=s["polarity"]["time_h"], region_means=_arrays(s["region_means"]), run_result=raw)
    steps = {"t_h": np.asarray(s["t_s"]) / 3600.0, "bow_um": np.asarray(s["bow_x_um"]),
             "centroid_um": np.asarray(s["centroid_x_um"])}
    stress = np.asarray(s["mean_stress_pa"])
    if kind == "mech":
        return Result(kind, raw.case, s, raw.folder, **steps, stress_pa={"von_mises": stress}, per_cycle=None,
                      c4_per_cycle=None, polarity_h=None, region_means=None, run_result=raw)
    per_cycle = _arrays(s["per_cycle"])
    return Result(kind, raw.case, s, raw.folder, **steps, stress_pa={"von_mises_llp": stress}, per_cycle=per_cycle,
                  c4_per_cycle=per_cycle["c4_mean"], polarity_h=s["polarity"]["time_h"], region_means=None,
                  run_result=raw)


def _arrays(series: Mapping[str, list[float]]) -> dict[str, np.ndarray]:
    return {name: np.asarray(values) for name, values in series.items()}


def compare_chem(results: Sequence[Result], out: str | Path) -> Path:
    """The figure of several chemistry runs side by side (``llp chem`` with more than one case),
    ``<out>/comparison-chem.png``; the runs must share one mesh."""
    from llpmodel.coupling.run.chemrun import write_comparison

    if not results or any(r.kind != "chem" for r in results):
        raise CaseError("compare_chem: give one or more chemistry results")
    try:
        return write_comparison([r.run_result for r in results], Path(out))
    except ValueError as err:
        raise CaseError(str(err)) from None


def unwritable(out: str | Path) -> str | None:
    """Why ``out`` cannot hold run folders (None if it can): checked before any work."""
    return unwritable_folder(Path(out))


# --- fields --------------------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class Fields:
    """A run folder's ``fields.xdmf``, read with meshio: the mesh once, each snapshot when asked.

    Chemistry runs: the four species per triangle (W, F, c4, c7).  Mechanics and coupled runs, on
    the mechanics mesh: ``displacement_um`` per node, the Cauchy stress components, ``von_mises_kPa``,
    ``principal_direction``, ``cell_id`` and ``c4_active`` per triangle, and in a coupled run the four
    species carried from the chemistry mesh.  Per-triangle values belong to the material triangle,
    so they draw on :meth:`deformed` points as on :attr:`points`.
    """

    path: Path
    #: the snapshots' simulated times, s (as the run's summary has them)
    times: np.ndarray
    #: the reference (undeformed) node positions, x and y in µm, one row per node
    points: np.ndarray
    #: the triangles' node indices, one row per triangle
    triangles: np.ndarray
    #: the names of the fields each snapshot holds (per node, then per triangle)
    names: tuple[str, ...]

    def step(self, k: int) -> dict[str, np.ndarray]:
        """Every field of snapshot ``k`` (negative counts from the end): an array per node or per
        triangle, by name."""
        n = len(self.times)
        if isinstance(k, bool) or not isinstance(k, numbers.Integral) or not -n <= k < n:
            raise CaseError(f"{self.path}: step {k!r}: the file holds snapshots 0..{n - 1}")
        with meshio.xdmf.TimeSeriesReader(str(self.path)) as reader:
            reader.read_points_cells()
            _, point_data, cell_data = reader.read_data(int(k) % n)
        return {**point_data, **{name: blocks[0] for name, blocks in cell_data.items()}}

    def deformed(self, k: int) -> np.ndarray:
        """The node positions of snapshot ``k``, µm: the reference points moved by its displacement."""
        data = self.step(k)
        if "displacement_um" not in data:
            raise CaseError(f"{self.path}: holds no displacement_um (a chemistry run's mesh does not move)")
        return self.points + data["displacement_um"][:, :2]


def open_fields(folder: str | Path) -> Fields:
    """The fields of the run folder ``folder`` (its ``fields.xdmf`` and ``summary.json``)."""
    folder = Path(folder)
    path = folder / "fields.xdmf"
    if not path.is_file():
        raise CaseError(f"{folder}: holds no fields.xdmf (not a run folder)")
    try:
        summary = json.loads((folder / "summary.json").read_text())
    except (OSError, ValueError) as err:
        raise CaseError(f"{folder}: no readable summary.json ({err})") from None
    try:
        steps_s = (np.asarray(summary["t_s"], dtype=float) if "t_s" in summary
                   else np.asarray(summary["region_means"]["t_h"], dtype=float) * 3600.0)
    except (KeyError, TypeError, ValueError) as err:
        raise CaseError(f"{folder}: summary.json has no times of the run (t_s or region_means.t_h: "
                        f"{type(err).__name__}: {err})") from None
    try:
        with meshio.xdmf.TimeSeriesReader(str(path)) as reader:
            points, cells = reader.read_points_cells()
            stamps = [float(grid.find("Time").get("Value")) for grid in reader.collection]
            _, point_data, cell_data = reader.read_data(0)
        triangles = next(block.data for block in cells if block.type == "triangle")
    # a torn or edited XDMF (ParseError is a SyntaxError), its HDF5 file missing or damaged (OSError,
    # KeyError), a grid without its time or its triangles: the folder is damaged, whichever it is
    except (OSError, KeyError, ValueError, TypeError, AttributeError, IndexError, StopIteration, SyntaxError,
            meshio.ReadError) as err:
        why = " ".join(f"{type(err).__name__}: {err}".split())[:300]
        raise CaseError(f"{path}: not a readable fields file of a run ({why})") from None
    return Fields(path, _seconds(stamps, steps_s, path), points[:, :2], triangles,
                  (*point_data, *cell_data))


def _seconds(stamps: Sequence[float], steps_s: np.ndarray, path: Path) -> np.ndarray:
    """The file's time stamps in s.  Every run writes seconds; chemistry folders made before issue 24
    hold hours: the unit is the one in which every stamp is a time of the run's own series
    (``steps_s``)."""
    for unit in (1.0, 3600.0):
        matches = [np.flatnonzero(np.isclose(steps_s, t * unit, rtol=1e-9, atol=1e-6)) for t in stamps]
        if all(m.size for m in matches):
            return np.array([steps_s[m[0]] for m in matches])
    raise CaseError(f"{path}: its times {stamps} are not times of the run's summary, in seconds or in hours")


# --- studies -------------------------------------------------------------------------------------

@contextmanager
def dask_client(scheduler: str | None = None, workers: int | None = None,
                folder: str | Path | None = None) -> Iterator[Any]:
    """A dask.distributed client on the running ``scheduler`` (an address), or on a new LocalCluster
    of ``workers`` single-threaded processes (default: one per core), closed (with the cluster it
    made) on leaving.  Left by an exception (a Ctrl-C or SIGTERM among them), its own cluster's
    workers are killed within seconds, abandoning their runs, whose temporary folders are then
    removed from under ``folder`` (the study's)."""
    _check("workers", workers, whole=True)
    try:
        from distributed import Client
    except ImportError:
        raise CaseError("this needs dask.distributed (pip install 'dask[distributed]')") from None
    from llpmodel.coupling.studies.sweep import held_stops, hurry, local_cluster, scheduler_client, silenced

    if scheduler:
        client, release = scheduler_client(scheduler), None
    else:
        # a stop while the cluster starts (a second or more) is kept until it has started, and
        # delivered below, where the cluster is closed
        release = held_stops()
        try:
            client = Client(local_cluster(workers))
        except BaseException:
            release()
            raise
    cluster = None if scheduler else client.cluster
    stopped = False
    try:
        if release is not None:
            release()
        yield client
    except BaseException:
        stopped = True
        if cluster is not None:
            hurry(cluster)           # a stop or an error: the runs in progress are abandoned
        raise
    finally:
        # a stop's close is quiet: the command's one line says what happened
        with silenced() if stopped else nullcontext():
            client.close()           # the client first: closed after its cluster, it would retry it
            if cluster is not None:
                cluster.close()
        if cluster is not None and stopped and folder is not None:
            remove_orphans_under(Path(folder))


def sweep(spec: str | Path | Sweep, out: str | Path = Path("runs/sweeps"), workers: int | None = None,
          scheduler: str | None = None, log: Callable[[str], None] = print) -> list[dict[str, Any]]:
    """The runs of a sweep file (``llp sweep``) on a LocalCluster of ``workers`` or on ``scheduler``,
    in ``<out>/<sweep>/runs``; its table: one dict per run, in the sweep's order, keyed by the columns
    of ``<out>/<sweep>/sweep.csv`` (the swept keys, ``name``, ``seed``, ``status``, ``distance_um``,
    the stress readings, ``polarity_h``, ``wall_s``, ``reused``, ``error``), None where the CSV is
    empty.  Runs already complete there are reused; a run that fails is a row with status "failed".
    ``spec``: a sweep file, or one loaded with :func:`load_sweep`; ``log`` receives the progress lines."""
    from llpmodel.coupling.studies.sweep import FIELDS, run_sweep

    plan = spec if isinstance(spec, Sweep) else load_sweep(spec)
    out = Path(out)
    if (why := unwritable(out)) is not None:
        raise CaseError(f"out = {str(out)!r}: {why}")
    with dask_client(scheduler, workers, out / plan.name) as client:
        rows = run_sweep(plan, out, client, log)
    columns = [*plan.swept, *FIELDS]
    return [{name: row.get(name) for name in columns} for row in rows]


def report(runs: str | Path = Path("runs/report"), jobs: int = 1, hours: float | None = None,
           leader_hours: float | None = None, run_missing: bool = True, docs: str | Path = DOCS) -> Path:
    """The reproduction report (``llp report``): the paper's twelve experiments, ``jobs`` at a time, in
    ``runs`` (complete, current runs reused; none made unless ``run_missing``), ``hours`` each (default
    the cases' 24 h) and ``leader_hours`` for the eight Fig. 5 runs; writes ``reproduction.md`` with its
    figures into ``docs`` (default the project's docs/) and returns its path."""
    from llpmodel.coupling.studies import report as study

    _check("jobs", jobs, whole=True)
    return study.main(Path(runs), jobs, hours, leader_hours=leader_hours, run=run_missing, docs=Path(docs))


def sdf1_report(runs: str | Path = Path("runs/report"), jobs: int = 1, hours: float | None = None,
                run_missing: bool = True, docs: str | Path = DOCS) -> Path:
    """The SDF-1 page (``llp report --sdf1``): the cases of cases/sdf1, ``jobs`` at a time, into
    ``runs``/sdf1, beside the same cases without SDF-1 in ``runs`` (the report's own runs, made where
    missing unless not ``run_missing``), ``hours`` each (default 24 h); writes ``sdf1.md`` with its
    figures into ``docs`` and returns its path."""
    from llpmodel.coupling.studies import sdf1_report as study

    _check("jobs", jobs, whole=True)
    return study.main(Path(runs), jobs, hours, run=run_missing, docs=Path(docs))


def robustness(runs: str | Path = Path("runs/robustness"), docs: str | Path = DOCS,
               scheduler: str | None = None, workers: int | None = None, full: bool = True,
               run_missing: bool = True, log: Callable[[str], None] = print,
               report_runs: str | Path | None = Path("runs/report")) -> Path:
    """The robustness map (``llp robustness``): the paper's conclusions under every reading of the
    ledger, from the sweeps in ``runs`` (what is missing made on :func:`dask_client` unless not
    ``run_missing``; ``full``: with the full-fidelity days that check the screening, read from the
    report's runs in ``report_runs`` where those have the same numbers, None: never); writes
    ``robustness.md`` and its figure into ``docs`` and returns the page's path."""
    from llpmodel.coupling.studies import robustness as study

    study.load_sheets()          # every sheet validated before a cluster starts
    report = None if report_runs is None else Path(report_runs)
    if not run_missing:
        return study.main(Path(runs), Path(docs), None, full=full, log=log, report=report)
    with dask_client(scheduler, workers, runs) as client:
        return study.main(Path(runs), Path(docs), client, full=full, log=log, report=report)


def load_calibration(spec: str | Path) -> Any:
    """A calibration file (``llp calibrate SPEC``), validated: a path, or the name of one in
    ``cases/calibration`` (``"sec32"``)."""
    from llpmodel.coupling.cases.calibration import CALIBRATION_DIR, load_calibration as load_file

    path = Path(spec)
    shipped = CALIBRATION_DIR / f"{spec}.toml"
    if not path.exists() and path.suffix != ".toml" and shipped.is_file():
        path = shipped
    return load_file(path)


def calibrate(spec: str | Path | Any, out: str | Path = Path("runs/calibration"), waves: int = 2,
              scheduler: str | None = None, workers: int | None = None, run_missing: bool = True,
              docs: str | Path | None = DOCS, log: Callable[[str], None] = print) -> Any:
    """Designed runs, emulators, Sobol' indices and history matching (``llp calibrate``) of a calibration
    file, over ``waves`` waves, in ``<out>/<calibration>/wave<k>`` (what is missing made on
    :func:`dask_client` unless not ``run_missing``); writes ``calibration.md`` and its figures into
    ``docs`` (None: nothing written) and returns the study
    (:class:`llpmodel.coupling.studies.calibrate.Study`)."""
    from llpmodel.coupling.studies import calibrate as study

    _check("waves", waves, whole=True)
    cal = spec if hasattr(spec, "targets") else load_calibration(spec)
    cal.check_waves(waves)            # before a cluster starts
    # the calibrated variant beside the pages: the checkout's cases/variants, or ./cases/variants
    variants = None if docs is None else Path(docs).resolve().parent / "cases" / "variants"
    if run_missing:
        with dask_client(scheduler, workers, out) as client:
            result = study.calibrate(cal, Path(out), waves, client, log, variants)
    else:
        result = study.calibrate(cal, Path(out), waves, None, log, variants)
    if docs is not None:
        from llpmodel.coupling.studies import calibration_doc

        calibration_doc.write(result, Path(docs), Path(out))
    return result
