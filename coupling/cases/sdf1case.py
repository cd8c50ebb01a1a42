"""The ``[sdf1]`` table of a coupled case: the fifth species and how the cells read it (ledger D1-D6).

    [sdf1]
    D = "1 um^2/s"              # S's diffusivity over the stripe (D2, free)
    supply = "2.8e-5 1/s"       # the stripe's production towards its free level (D2, free)
    k7 = "2.8e-4 1/s"           # uptake by Cxcr7b (D2, free)
    k4 = "2.8e-5 1/s"           # uptake by Cxcr4b (D2, free)
    level = 1.0                 # the stripe's free level on the far boundary (0: a stripe without Cxcl12a; D4)
    initial = 1.0               # S at t = 0, everywhere (D4)
    margin = "400 um"           # the stripe ahead of the bow and behind the stern (D4: converged)
    width = "60 um"             # the stripe's width, at least the LLP's 2 l (default: 2 l; D4)
    mesh_size = "2.5 um"        # the stripe grid's squares
    reading = "strain_and_leaders"   # strain, leaders or strain_and_leaders (D5)
    threshold = 0.5             # s a cell needs to lead (reading "leaders", D5)
    tolerance = 1e-3            # S's step control (as the four species')

A case without the table runs the paper's four species alone, exactly as before.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

from llpmodel.chem.sdf1 import SDF1Coefficients
from llpmodel.chem.stepping import StepControl
from llpmodel.coupling.cases.case import Reader
from llpmodel.coupling.llp.sdf1reading import SDF1_READINGS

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


def read_sdf1(r: Reader, llp_width: float) -> SDF1Config:
    """The ``[sdf1]`` table of ``r``'s file (present), with :data:`DEFAULTS` for missing keys and the LLP's
    width ``llp_width`` (µm, 2 l) for a missing ``width``."""
    q = {k: r.quantity("sdf1", k, dim, default=DEFAULTS[k])
         for k, dim in (("D", "diffusivity"), ("supply", "rate"), ("k7", "rate"), ("k4", "rate"))}
    if q["D"] == 0:
        raise r.fail("sdf1.D", r.get("sdf1", "D"), "must be positive")
    return SDF1Config(
        coefficients=SDF1Coefficients(**q),
        level=r.number("sdf1", "level", default=DEFAULTS["level"], high=1.0),
        initial=r.number("sdf1", "initial", default=DEFAULTS["initial"], high=1.0),
        margin=r.quantity("sdf1", "margin", "length", default=DEFAULTS["margin"], positive=True),
        width=_width(r, llp_width),
        mesh_size=r.quantity("sdf1", "mesh_size", "length", default=DEFAULTS["mesh_size"], positive=True),
        reading=r.name("sdf1", "reading", SDF1_READINGS, default=DEFAULTS["reading"]),
        threshold=r.number("sdf1", "threshold", default=DEFAULTS["threshold"], high=1.0),
        tolerance=r.number("sdf1", "tolerance", default=DEFAULTS["tolerance"], positive=True, high=1.0),
    )


def _width(r: Reader, llp_width: float) -> float:
    if "width" not in r.section("sdf1"):
        return llp_width
    width = r.quantity("sdf1", "width", "length", positive=True)
    if width < llp_width:
        raise r.fail("sdf1.width", r.get("sdf1", "width"), f"must be at least the LLP's width 2 l = {llp_width:g} um")
    return width
