"""The ``[sdf1]`` table of a coupled case: the fifth species and how the cells read it (ledger D1-D6).

    [sdf1]
    D = "1 um^2/s"              # S's diffusivity over the stripe (D2, free)
    supply = "2.8e-5 1/s"       # the stripe's production towards its free level (D2, free)
    k7 = "2.8e-4 1/s"           # uptake by Cxcr7b (D2, free)
    k4 = "2.8e-5 1/s"           # uptake by Cxcr4b (D2, free)
    level = 1.0                 # the stripe's free level on the far boundary (0: a stripe without Cxcl12a; D4)
    initial = 1.0               # S at t = 0, everywhere (D4)
    margin = "400 um"           # the stripe ahead of the bow and behind the stern, at least a square (D4: converged)
    width = "60 um"             # the stripe's width, at least the LLP's 2 l (default: 2 l; D4)
    mesh_size = "2.5 um"        # the stripe grid's squares, at most the cell radius rc
    reading = "strain_and_leaders"   # strain, leaders or strain_and_leaders (D5)
    threshold = 0.5             # s a cell needs to lead (reading "leaders", D5)
    tolerance = 1e-3            # S's step control (as the four species')

A case without the table runs the paper's four species alone, exactly as before.  The grid is bounded
on load: squares of at most rc resolve the cells (a square as large as the LLP gave a flat S and a
run that exited 0), a margin of at least a square keeps the held ends off the LLP, and the grid's
cells, 2 (L + margin) / mesh_size by width / mesh_size, are at most ``LLP_MAX_TRIANGLES``; past it,
the refusal names the key that most enlarges the grid over the defaults'.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

from llpmodel.chem.sdf1 import SDF1Coefficients
from llpmodel.chem.stepping import StepControl
from llpmodel.coupling.cases.case import CaseError, Reader, shown
from llpmodel.coupling.limits import LimitError, limit
from llpmodel.coupling.llp.mesh import Lengths
from llpmodel.coupling.llp.sdf1reading import SDF1_READINGS
from llpmodel.coupling.llp.stripe import grid_shape
from llpmodel.coupling.llp.units import parse_quantity

KEYS = {"D", "supply", "k7", "k4", "level", "initial", "margin", "width", "mesh_size", "reading", "threshold", "tolerance"}
#: the table's defaults, as a case file writes them (ledger D2-D5)
DEFAULTS: dict[str, Any] = {"D": "1 um^2/s", "supply": "2.8e-5 1/s", "k7": "2.8e-4 1/s", "k4": "2.8e-5 1/s",
                            "level": 1.0, "initial": 1.0, "margin": "400 um", "mesh_size": "2.5 um",
                            "reading": "strain_and_leaders", "threshold": 0.5, "tolerance": 1e-3}


@dataclass(frozen=True)
class SDF1Config:
    coefficients: SDF1Coefficients
    level: float
    initial: float
    margin: float
    #: the stripe's width (µm)
    width: float
    mesh_size: float
    reading: str
    threshold: float
    tolerance: float

    def control(self, sync_interval: float) -> StepControl:
        """S's step control: its steps land on the synchronisation times and never pass one."""
        return StepControl(dt_initial=min(60.0, sync_interval), dt_max=sync_interval, tolerance=self.tolerance)

    def resolved(self) -> dict[str, Any]:
        return asdict(self)


def read_sdf1(r: Reader, geometry: Lengths) -> SDF1Config:
    """The ``[sdf1]`` table of ``r``'s file (present), with :data:`DEFAULTS` for missing keys and the LLP's
    width 2 l of ``geometry`` (µm) for a missing ``width``; its grid bounded against ``geometry``."""
    q = {k: r.quantity("sdf1", k, dim, default=DEFAULTS[k])
         for k, dim in (("D", "diffusivity"), ("supply", "rate"), ("k7", "rate"), ("k4", "rate"))}
    if q["D"] == 0:
        raise r.fail("sdf1.D", r.get("sdf1", "D"), "must be positive")
    mesh_size = r.quantity("sdf1", "mesh_size", "length", default=DEFAULTS["mesh_size"], positive=True)
    if mesh_size > geometry.rc:
        raise _fail(r, "mesh_size", f"must be at most the cell radius rc = {geometry.rc:g} um, so that each cell "
                    "is two squares across (a coarser grid does not resolve the cells that take S up and read it)")
    margin = r.quantity("sdf1", "margin", "length", default=DEFAULTS["margin"], positive=True)
    if margin < mesh_size:
        raise _fail(r, "margin", f"must be at least one square of the grid (sdf1.mesh_size, {mesh_size:g} um), "
                    "so that the ends held at the free level lie off the LLP")
    width = _width(r, 2.0 * geometry.l)
    _check_grid(r, geometry, margin, width, mesh_size)
    return SDF1Config(
        coefficients=SDF1Coefficients(**q),
        level=r.number("sdf1", "level", default=DEFAULTS["level"], high=1.0),
        initial=r.number("sdf1", "initial", default=DEFAULTS["initial"], high=1.0),
        margin=margin,
        width=width,
        mesh_size=mesh_size,
        reading=r.name("sdf1", "reading", SDF1_READINGS, default=DEFAULTS["reading"]),
        threshold=r.number("sdf1", "threshold", default=DEFAULTS["threshold"], high=1.0),
        tolerance=r.number("sdf1", "tolerance", default=DEFAULTS["tolerance"], positive=True, high=1.0),
    )


def _check_grid(r: Reader, geometry: Lengths, margin: float, width: float, h: float) -> None:
    """Refuse a grid of more cells than ``LLP_MAX_TRIANGLES``, naming the key that enlarges it most over
    the defaults' (the default of a key the file leaves out says so): a huge margin or width was blamed on
    the mesh size."""
    try:
        most = limit("LLP_MAX_TRIANGLES")
    except LimitError as err:
        raise CaseError(f"{r.path}: {err}") from None
    nx, ny = grid_shape(geometry.L, margin, h, width)
    if nx * ny <= most:
        return
    h0, margin0 = (parse_quantity(DEFAULTS[k], "length") for k in ("mesh_size", "margin"))
    # the grid grows as (L + margin) along, width across and 1 / h^2: each key's factor over its default's
    growth = {"mesh_size": (h0 / h) ** 2, "margin": (geometry.L + margin) / (geometry.L + margin0),
              "width": width / (2.0 * geometry.l)}
    key = max(growth, key=growth.__getitem__)
    raise _fail(r, key, f"{nx * ny:.3g} cells of the stripe's grid, past the limit of {most:,} "
                f"({2.0 * (geometry.L + margin):g} by {width:g} um in squares of {h:g} um; LLP_MAX_TRIANGLES: "
                "set it higher to run this)", default=f"{2.0 * geometry.l:g} um")


def _fail(r: Reader, key: str, reason: str, default: str | None = None) -> CaseError:
    """``r.fail`` at ``sdf1.key`` as the file writes it, or its default (``default`` where
    :data:`DEFAULTS` has none) marked as such when the file leaves it out."""
    table = r.section("sdf1")
    if key in table:
        return r.fail(f"sdf1.{key}", table[key], reason)
    return CaseError(f"{r.path}: sdf1.{key} = {shown(DEFAULTS.get(key, default))} (the default): {reason}")


def _width(r: Reader, llp_width: float) -> float:
    if "width" not in r.section("sdf1"):
        return llp_width
    width = r.quantity("sdf1", "width", "length", positive=True)
    if width < llp_width:
        raise r.fail("sdf1.width", r.get("sdf1", "width"), f"must be at least the LLP's width 2 l = {llp_width:g} um")
    return width
