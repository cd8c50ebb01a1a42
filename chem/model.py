"""Coefficients and equation variants of the chemistry (Eqs 1-4, 15-26, Table 2).

Every variant has the same four equations

    dW/dt  = Da ΔW + Sa W (1 - W) g_Sa - Ra W F g_Ra        (1, 15, 19, 23)
    dF/dt  = Db ΔF + Pb W (1 - F) g_Pb - Rb F W g_Rb        (2, 16, 20, 24)
    dc4/dt = Pc c4 (1 - c4) - Rc c4 F                       (3, 17, 21, 25)
    dc7/dt = Pd c7 (1 - c7) - Rd c7 W                       (4, 18, 22, 26)

and differs only in the gate g of each W/F term: the front indicator
h_front, the rear indicator h_rear = 1 - h_front, 1 (everywhere) or 0 (term
absent).  The mutants of the paper's appendix are named gate sets.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Literal

SPECIES: tuple[str, ...] = ("W", "F", "c4", "c7")

Region = Literal["front", "rear", "all", "none"]
REGIONS: tuple[str, ...] = ("front", "rear", "all", "none")


@dataclass(frozen=True)
class Coefficients:
    """Table 2 in internal units: diffusivities in µm²/s, rates in 1/s."""

    Da: float
    Db: float
    Sa: float
    Ra: float
    Pb: float
    Rb: float
    Pc: float
    Rc: float
    Pd: float
    Rd: float

    def __post_init__(self) -> None:
        require_nonnegative(self, "coefficient")


def require_nonnegative(coefficients, label: str) -> None:
    """Raise ValueError naming the first field of the dataclass ``coefficients`` that is not a finite
    number >= 0 (``label`` begins the message)."""
    for f in fields(coefficients):
        value = getattr(coefficients, f.name)
        if not (isinstance(value, (int, float)) and value >= 0 and value == value and value != float("inf")):
            raise ValueError(f"{label} {f.name} must be a finite number >= 0, got {value!r}")


@dataclass(frozen=True)
class Gates:
    """Where each W/F reaction term acts (see module docstring)."""

    Sa: Region
    Ra: Region
    Pb: Region
    Rb: Region

    def __post_init__(self) -> None:
        for f in fields(self):
            if getattr(self, f.name) not in REGIONS:
                raise ValueError(f"gate {f.name} must be one of {REGIONS}, got {getattr(self, f.name)!r}")


#: The paper's embryos.  wt: Eqs 1-4; apc: 15-18, no indicator functions;
#: SU5402: 19-22, no FGF production; dkk1: 23-26 as printed, Wnt degradation
#: everywhere.  ``dkk1_rear``: not the printed Eq. 23 but the wild-type
#: equations with only the dkk1 column of Table 2 (Sa = 1e-3), the reading
#: under which dkk1 polarises (docs/interpretation.md, C3).
VARIANTS: dict[str, Gates] = {
    "wt": Gates(Sa="front", Ra="rear", Pb="all", Rb="front"),
    "apc": Gates(Sa="all", Ra="all", Pb="all", Rb="all"),
    "su5402": Gates(Sa="front", Ra="rear", Pb="none", Rb="front"),
    "dkk1": Gates(Sa="front", Ra="all", Pb="all", Rb="front"),
    "dkk1_rear": Gates(Sa="front", Ra="rear", Pb="all", Rb="front"),
}
