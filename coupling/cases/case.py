"""Case files: one TOML file per experiment, validated and converted on load.

Every number with a dimension is written with its unit ("1e-11 m^2/s",
"24 h"); it is converted once, here, to µm and s.  Unknown sections or keys,
wrong types, negative or non-finite values and unknown names are rejected
with a :class:`CaseError` naming the file, the key and the value.  What is
read is bounded before it is parsed or used: a file's bytes
(``LLP_MAX_CASE_BYTES``, :mod:`llpmodel.coupling.limits`), its nesting
(:data:`NESTING`), the text of a title (:data:`TEXT_CHARS`), and the value a
message shows (:func:`shown`).
"""

from __future__ import annotations

import itertools
import math
import os
import reprlib
import stat
import tomllib
from dataclasses import asdict, dataclass, fields, replace
from pathlib import Path
from typing import Any

from llpmodel.chem.model import SPECIES, VARIANTS, Coefficients
from llpmodel.chem.stepping import StepControl
from llpmodel.coupling.llp.geometry import LLPLayout
from llpmodel.coupling.limits import LimitError, excess, limit
from llpmodel.coupling.llp.mesh import MeshSizeError, check_mesh_size
from llpmodel.coupling.llp.polarity import READINGS, PolarityConfig
from llpmodel.coupling.llp.units import parse_quantity


class CaseError(ValueError):
    """A case file that cannot be used; the message is one line for the user."""


#: the most characters of a description: it is every figure's title, one line at 10 pt, of which a 7-in
#: figure shows about 100; a 50-MB description was accepted and the day lost when the bow figure ran
#: out of memory
TEXT_CHARS = 300
#: the deepest nesting of tables and arrays a file may have: the shipped ones need 4 (a calibration
#: input's list of values in its table in [inputs]); deeper ones ended in a RecursionError traceback
#: (tomllib, or copy.deepcopy of a coupled case)
NESTING = 16


class _Shown(reprlib.Repr):
    """``repr`` cut to a few items and characters, saying how many more there are (file order kept)."""

    def __init__(self) -> None:
        super().__init__()
        self.maxlevel, self.maxdict, self.maxlist, self.maxstring, self.maxother = 3, 6, 6, 80, 80

    def _items(self, pieces: Any, n: int, most: int, level: int, opening: str, closing: str) -> str:
        if level <= 0:
            return f"{opening}...{closing}"
        more = f", ... and {n - most:,} more" if n > most else ""
        return f"{opening}{', '.join(itertools.islice(pieces, most))}{more}{closing}"

    def repr_dict(self, x: dict, level: int) -> str:
        pieces = (f"{self.repr1(k, level - 1)}: {self.repr1(v, level - 1)}" for k, v in x.items())
        return self._items(pieces, len(x), self.maxdict, level, "{", "}")

    def repr_list(self, x: list, level: int) -> str:
        return self._items((self.repr1(v, level - 1) for v in x), len(x), self.maxlist, level, "[", "]")

    def repr_str(self, x: str, level: int) -> str:
        if len(x) <= self.maxstring:
            return repr(x)
        return f"{x[:self.maxstring]!r} ... and {len(x) - self.maxstring:,} more characters"


_SHOWN = _Shown()
#: the most characters of a value in a message
SHOWN_CHARS = 400


def shown(value: Any) -> str:
    """``repr(value)`` for a message, cut to a few items ("... and N more") and :data:`SHOWN_CHARS`
    characters: an unknown section of 3.5 million keys was refused in one line of 71 MB."""
    text = _SHOWN.repr(value)
    # tables of tables of long strings still add up: the last cut bounds any shape
    return text if len(text) <= SHOWN_CHARS else f"{text[:SHOWN_CHARS]} ... (cut)"


@dataclass(frozen=True)
class GeometryConfig:
    """Table 1 lengths in µm; ``mesh_size`` is the target triangle size."""

    L: float
    l: float
    rc: float
    lf: float
    lr: float
    front_rows: int
    mesh_size: float

    def layout(self) -> LLPLayout:
        """The cells, rows, front and caps these lengths describe."""
        return LLPLayout(L=self.L, l=self.l, rc=self.rc, lf=self.lf, lr=self.lr, n_front_rows=self.front_rows)

    def with_mesh_size(self, mesh_size: float) -> GeometryConfig:
        """The same geometry with the command line's mesh size (µm)."""
        if not (math.isfinite(mesh_size) and mesh_size > 0):
            raise CaseError(f"--mesh-size: {mesh_size!r}: must be a positive number of µm")
        try:
            check_mesh_size(self, mesh_size)
        except MeshSizeError as err:
            raise CaseError(f"--mesh-size: {err}") from None
        return replace(self, mesh_size=float(mesh_size))


@dataclass(frozen=True)
class Initial:
    """Initial value of each species in the front and in the rear (dimensionless)."""

    front: dict[str, float]
    rear: dict[str, float]


@dataclass(frozen=True)
class RunConfig:
    """Run length and output interval in seconds."""

    duration: float
    output_interval: float


@dataclass(frozen=True)
class Case:
    name: str
    embryo: str
    description: str
    source: str
    geometry: GeometryConfig
    coefficients: Coefficients
    initial: Initial
    polarity: PolarityConfig
    run: RunConfig
    steps: StepControl
    linear_tolerance: float

    def with_overrides(self, mesh_size: float | None = None, hours: float | None = None) -> Case:
        """The same case with the command line's mesh size (µm) or run length (h)."""
        case = self
        if mesh_size is not None:
            case = replace(case, geometry=case.geometry.with_mesh_size(mesh_size))
        if hours is not None:
            if not (math.isfinite(hours) and hours > 0):
                raise CaseError(f"--hours: {hours!r}: must be a positive number of hours")
            case = replace(case, run=replace(case.run, duration=float(hours) * 3600.0))
            if why := case.too_long():
                raise CaseError(f"--hours: {hours!r}: {why}")
        return case

    def too_long(self) -> str | None:
        """Why this run's series cannot be held (:mod:`llpmodel.coupling.limits`): the fewest steps its
        ``dt_max`` allows and its output times; None when they can."""
        return excess(self.run.duration / self.steps.dt_max + self.run.duration / self.run.output_interval,
                      "steps and output times at the least", "LLP_MAX_STEPS")

    def resolved(self) -> dict[str, Any]:
        """The configuration as run, in internal units (named in each section)."""
        out = asdict(self)
        out["units"] = {"length": "um", "diffusivity": "um^2/s", "rate": "1/s", "time": "s"}
        return out


# --- schema --------------------------------------------------------------------------

_GEOMETRY_LENGTHS = ("L", "l", "rc", "lf", "lr", "mesh_size")
_DIFFUSIVITIES = ("Da", "Db")
_RATES = ("Sa", "Ra", "Pb", "Rb", "Pc", "Rc", "Pd", "Rd")
_SECTIONS = {
    "case": {"embryo", "description"},
    "geometry": set(_GEOMETRY_LENGTHS) | {"front_rows"},
    "chemistry": set(_DIFFUSIVITIES) | set(_RATES),
    "initial": set(SPECIES),
    "polarity": {f.name for f in fields(PolarityConfig)},
    "run": {"duration", "output_interval"},
    "solver": {"tolerance", "dt_initial", "dt_max", "linear_tolerance"},
}
_OPTIONAL_SECTIONS = {"solver"}


class Reader:
    """Pulls typed values out of one parsed file, failing with file/key/value.

    ``sections`` maps each allowed section to its allowed keys; ``optional``
    names the sections that may be absent.
    """

    def __init__(self, path: Path | str, data: dict[str, Any], sections: dict[str, set[str]],
                 optional: set[str]) -> None:
        self.path = path
        self.data = data
        self.sections = sections
        self.optional = optional
        for section, value in data.items():
            if section not in sections:
                raise self.fail(section, value, f"unknown section; expected {', '.join(sections)}")
            if isinstance(value, dict):
                for key in value:
                    if key not in sections[section]:
                        raise self.fail(f"{section}.{key}", value[key],
                                        f"unknown key; expected one of {', '.join(sorted(sections[section]))}")
        for section in sections:
            if section not in optional:
                self.section(section)

    def fail(self, key: str, value: Any, reason: str) -> CaseError:
        return CaseError(f"{self.path}: {key} = {shown(value)}: {reason}")

    def section(self, name: str) -> dict[str, Any]:
        value = self.data.get(name, {} if name in self.optional else None)
        if value is None:
            raise CaseError(f"{self.path}: [{name}]: missing section")
        if not isinstance(value, dict):
            raise self.fail(name, value, "must be a table")
        return value

    def get(self, section: str, key: str, default: Any = ...) -> Any:
        table = self.section(section)
        if key not in table:
            if default is ...:
                raise CaseError(f"{self.path}: {section}.{key}: missing key")
            return default
        return table[key]

    def quantity(self, section: str, key: str, dimension: str, default: str | None = None,
                 positive: bool = False) -> float:
        raw = self.get(section, key, ... if default is None else default)
        try:
            value = parse_quantity(raw, dimension)
        except ValueError as err:
            raise self.fail(f"{section}.{key}", raw, str(err)) from None
        if value < 0 or (positive and value == 0):
            raise self.fail(f"{section}.{key}", raw, "must be positive" if positive else "must be >= 0")
        return value

    def number(self, section: str, key: str, default: float | None = None, low: float = 0.0,
               high: float = math.inf, positive: bool = False) -> float:
        raw = self.get(section, key, ... if default is None else default)
        if isinstance(raw, bool) or not isinstance(raw, (int, float)):
            raise self.fail(f"{section}.{key}", raw, "must be a number")
        if not math.isfinite(raw) or raw < low or raw > high or (positive and raw == 0):
            bound = f"in [{low:g}, {high:g}]" if math.isfinite(high) else f">= {low:g}"
            raise self.fail(f"{section}.{key}", raw, f"must be a finite number {bound}"
                            + (" and not 0" if positive else ""))
        return float(raw)

    def text(self, section: str, key: str) -> str:
        """A title's string at ``section.key`` ("" when absent), of at most :data:`TEXT_CHARS` characters."""
        raw = self.get(section, key, "")
        if not isinstance(raw, str):
            raise self.fail(f"{section}.{key}", raw, "must be a string")
        if len(raw) > TEXT_CHARS:
            raise self.fail(f"{section}.{key}", raw, f"{len(raw):,} characters, past the {TEXT_CHARS} of a title")
        return raw

    def name(self, section: str, key: str, choices: Any, default: str | None = None) -> str:
        raw = self.get(section, key, ... if default is None else default)
        if not isinstance(raw, str) or raw not in choices:
            raise self.fail(f"{section}.{key}", raw, f"must be one of {', '.join(choices)}")
        return raw


def read_toml(path: Path) -> dict[str, Any]:
    """Parse a TOML file (a case, sweep or calibration file), turning every failure into a one-line
    CaseError: a file that is not a regular one, past ``LLP_MAX_CASE_BYTES`` or nested past
    :data:`NESTING` is refused before it is parsed or used."""
    try:
        most = limit("LLP_MAX_CASE_BYTES")
    except LimitError as err:
        raise CaseError(f"{path}: {err}") from None
    try:
        # non-blocking: opening a FIFO waits for a writer; a regular file reads as usual
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    except FileNotFoundError:
        raise CaseError(f"{path}: no such case file") from None
    except OSError as err:
        raise CaseError(f"{path}: cannot read: {err.strerror}") from None
    try:
        mode = os.fstat(fd).st_mode
        if stat.S_ISDIR(mode):
            raise CaseError(f"{path}: is a folder, not a case file")
        if not stat.S_ISREG(mode):
            raise CaseError(f"{path}: not a regular file (a device, FIFO or socket), not a case file")
        # one byte past the limit tells a file at the limit from a longer one, whatever size it reports
        content, left = b"", most + 1
        while left > 0 and (chunk := os.read(fd, left)):
            content, left = content + chunk, left - len(chunk)
    except OSError as err:
        raise CaseError(f"{path}: cannot read: {err.strerror}") from None
    finally:
        os.close(fd)
    if len(content) > most:
        raise CaseError(f"{path}: more than {most:,} bytes, past the limit of a case, sweep or calibration "
                        "file (LLP_MAX_CASE_BYTES; set it higher to read it)")
    try:
        data = tomllib.loads(content.decode("utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as err:
        raise CaseError(f"{path}: not valid TOML: {err}") from None
    except RecursionError:
        raise CaseError(f"{path}: not valid TOML: nested too deeply to parse (at most {NESTING} levels)") from None
    check_nesting(path, data)
    return data


def check_nesting(where: Path | str, data: dict[str, Any]) -> None:
    """A CaseError naming a key whose tables and arrays nest past :data:`NESTING` levels (the file's
    top table is the first), walked without recursion."""
    stack: list[tuple[Any, str, int]] = [(data, "", 1)]
    while stack:
        value, key, depth = stack.pop()
        if depth > NESTING:
            raise CaseError(f"{where}: {key} = {shown(value)}: nested past {NESTING} levels of tables and arrays")
        if isinstance(value, dict):
            children = ((v, f"{key}.{k}" if key else str(k)) for k, v in value.items())
        elif isinstance(value, list):
            children = ((v, f"{key}[{i}]") for i, v in enumerate(value))
        else:
            continue
        stack.extend((v, name, depth + 1) for v, name in children if isinstance(v, (dict, list)))


def read_geometry(r: Reader) -> GeometryConfig:
    """The [geometry] section; a mesh size past the triangle limit is refused here, before any run starts."""
    geometry = GeometryConfig(
        **{k: r.quantity("geometry", k, "length", positive=k not in ("lf", "lr"))
           for k in _GEOMETRY_LENGTHS},
        front_rows=read_integer(r, "geometry", "front_rows"),
    )
    try:
        check_mesh_size(geometry, geometry.mesh_size)
    except MeshSizeError as err:
        raise r.fail("geometry.mesh_size", r.get("geometry", "mesh_size"), str(err)) from None
    return geometry


#: what marks a file as a case of each command (tables, and keys of its [case]), checked in this order
_COMMANDS = (("llp sweep", {"sweep", "grid", "runs"}, set()),
             ("llp run", {"coupling", "chem", "mech"}, {"chemistry", "mechanics"}),
             ("llp mech", {"mechanics", "activation"}, set()),
             ("llp chem", {"chemistry", "initial", "polarity"}, {"embryo"}))


def check_command(path: str | Path, raw: Any, command: str) -> None:
    """A CaseError naming the command that takes ``raw`` when it is plainly another's case than
    ``command``'s (``llp run`` given a mechanics case said only "unknown section")."""
    if not isinstance(raw, dict):
        return
    head = raw.get("case") if isinstance(raw.get("case"), dict) else {}
    owners = [owner for owner, tables, keys in _COMMANDS if tables & set(raw) or keys & set(head)]
    # a file with marks of its own command is that command's, with a table too many: its loader says which
    if owners and command not in owners:
        noun = "sweep file" if owners[0] == "llp sweep" else "case"
        raise CaseError(f"{path}: a {noun} of {owners[0]}, not of {command}: run it with {owners[0]} {path}")


def load_case(path: str | Path, data: dict[str, Any] | None = None, where: str | None = None) -> Case:
    """Read and validate one chemistry case file.

    ``data``: the file's parsed content with overrides merged in (a coupled
    case's base); ``where`` then names it in error messages.
    """
    path = Path(path)
    raw = read_toml(path) if data is None else data
    check_command(where or path, raw, "llp chem")
    r = Reader(where or path, raw, _SECTIONS, _OPTIONAL_SECTIONS)

    description = r.text("case", "description")
    geometry = read_geometry(r)
    coefficients = Coefficients(
        **{k: r.quantity("chemistry", k, "diffusivity") for k in _DIFFUSIVITIES},
        **{k: r.quantity("chemistry", k, "rate") for k in _RATES},
    )
    steps = StepControl(
        dt_initial=r.quantity("solver", "dt_initial", "time", default="1 s", positive=True),
        dt_max=r.quantity("solver", "dt_max", "time", default="10 min", positive=True),
        tolerance=r.number("solver", "tolerance", default=1e-3, positive=True, high=1.0),
    )
    if steps.dt_initial > steps.dt_max:
        raise r.fail("solver.dt_initial", r.get("solver", "dt_initial", "1 s"), "must not exceed solver.dt_max")
    case = Case(
        name=path.stem,
        embryo=r.name("case", "embryo", VARIANTS),
        description=description,
        source=str(path),
        geometry=geometry,
        coefficients=coefficients,
        initial=_initial(r),
        polarity=PolarityConfig(
            reading=r.name("polarity", "reading", READINGS),
            **{k: r.number("polarity", k, default=getattr(PolarityConfig, k), high=1.0)
               for k in ("cmax", "cmin", "middle", "contrast", "fraction")},
        ),
        run=RunConfig(duration=r.quantity("run", "duration", "time", positive=True),
                      output_interval=r.quantity("run", "output_interval", "time", positive=True)),
        steps=steps,
        linear_tolerance=r.number("solver", "linear_tolerance", default=1e-10, positive=True, high=1e-6),
    )
    if why := case.too_long():
        raise r.fail("run.duration", r.get("run", "duration"), why)
    return case


def read_integer(r: Reader, section: str, key: str, default: Any = ...) -> Any:
    """A whole number >= 1 at ``section.key``; ``default`` when the key is absent (if one is given,
    as :meth:`Reader.get`)."""
    if default is not ... and key not in r.section(section):
        return default
    raw = r.get(section, key)
    if isinstance(raw, bool) or not isinstance(raw, int) or raw < 1:
        raise r.fail(f"{section}.{key}", raw, "must be a whole number >= 1")
    return raw


def _initial(r: Reader) -> Initial:
    front, rear = {}, {}
    for species in SPECIES:
        raw = r.get("initial", species)
        if isinstance(raw, dict):
            extra = set(raw) - {"front", "rear"}
            if extra or len(raw) != 2:
                raise r.fail(f"initial.{species}", raw, "give a number, or a table {front = .., rear = ..}")
            values = (raw["front"], raw["rear"])
        else:
            values = (raw, raw)
        for where, v in zip(("front", "rear"), values):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (0.0 <= v <= 1.0):
                raise r.fail(f"initial.{species}", raw, "values must be numbers in [0, 1]")
        front[species], rear[species] = float(values[0]), float(values[1])
    return Initial(front=front, rear=rear)
