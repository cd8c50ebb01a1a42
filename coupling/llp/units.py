"""Quantities in case files: a number followed by a unit, converted once on load.

Internal units are µm, s, 1/s and kPa (= nN/µm²; viscosities kPa·s; the
adhesion friction, a body-force coefficient, kPa·s/µm²), so linear systems
stay well scaled.  Case files may use the paper's SI units.
"""

from __future__ import annotations

import math

#: accepted unit spellings -> factor to the internal unit, per dimension
UNITS: dict[str, dict[str, float]] = {
    "length": {"um": 1.0, "µm": 1.0, "nm": 1e-3, "mm": 1e3, "m": 1e6},
    "diffusivity": {"um^2/s": 1.0, "µm^2/s": 1.0, "mm^2/s": 1e6, "cm^2/s": 1e8, "m^2/s": 1e12},
    "rate": {"1/s": 1.0, "s^-1": 1.0, "1/min": 1.0 / 60.0, "1/h": 1.0 / 3600.0},
    "time": {"s": 1.0, "min": 60.0, "h": 3600.0, "d": 86400.0},
    "stress": {"Pa": 1e-3, "kPa": 1.0, "MPa": 1e3},
    "viscosity": {"Pa s": 1e-3, "kPa s": 1.0},
    "friction": {"Pa s/m^2": 1e-15, "kPa s/um^2": 1.0},
    "density": {"kg/m^3": 1.0},
}

#: the day the paper's distances are over (h): the LLP's migration from 20 to 44 hpf (Sec. 3.2)
DAY_H = 24.0

INTERNAL = {"length": "um", "diffusivity": "um^2/s", "rate": "1/s", "time": "s",
            "stress": "kPa", "viscosity": "kPa s", "friction": "kPa s/um^2", "density": "kg/m^3"}


def parse_quantity(text: object, dimension: str) -> float:
    """``"1e-11 m^2/s"`` -> 10.0 (µm²/s).  Raises ValueError with the reason."""
    if not isinstance(text, str):
        raise ValueError(f"expected a quantity with a unit, such as \"1 {INTERNAL[dimension]}\"")
    parts = text.split()
    if len(parts) < 2:
        raise ValueError(f"expected '<number> <unit>', such as \"1 {INTERNAL[dimension]}\"")
    number, unit = parts[0], " ".join(parts[1:])
    try:
        value = float(number)
    except ValueError:
        raise ValueError(f"{number!r} is not a number") from None
    if not math.isfinite(value):
        raise ValueError("the number must be finite")
    factors = UNITS[dimension]
    if unit not in factors:
        raise ValueError(f"unit {unit!r} is not a {dimension}; use one of {', '.join(factors)}")
    return value * factors[unit]
