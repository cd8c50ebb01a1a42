"""The cxcr4b-cxcr7b polarity switch hc / huc (Sec. 2.4, Appendix Eq. 30).

Eq. 30 sets hc = 1 when c4 > cmax in the front and c4 < cmin in the rear, and
c7 > cmax in the rear and c7 < cmin in the front (cmax = 0.9, cmin = 0.2);
huc = 1 - hc.  The paper does not say whether the inequalities hold at every
point, on region averages or on part of a region, and its own wild type
cannot meet the literal thresholds (docs/interpretation.md, P1-P2).  Each
reading is a named function; the switch latches: once polarity is reached,
hc stays 1 (the coordinated wave, once started, is not undone).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class PolarityConfig:
    """Thresholds of Eq. 30 and of the alternative readings (all dimensionless)."""

    reading: str
    cmax: float = 0.9
    cmin: float = 0.2
    middle: float = 0.5
    contrast: float = 0.3
    fraction: float = 0.5


@dataclass(frozen=True)
class Regions:
    """Front mask and area weights of the mesh cells, for region statistics."""

    front: np.ndarray
    areas: np.ndarray

    def mean(self, u: np.ndarray, front: bool) -> float:
        sel = self.front if front else ~self.front
        return float(np.dot(u[sel], self.areas[sel]) / self.areas[sel].sum())

    def share(self, condition: np.ndarray, front: bool) -> float:
        """Area fraction of the region where ``condition`` holds."""
        sel = self.front if front else ~self.front
        return float(self.areas[sel & condition].sum() / self.areas[sel].sum())


Reading = Callable[[np.ndarray, np.ndarray, Regions, PolarityConfig], bool]


def pointwise(c4: np.ndarray, c7: np.ndarray, r: Regions, p: PolarityConfig) -> bool:
    """Eq. 30 literally, at every mesh cell of each region."""
    f, b = r.front, ~r.front
    return bool(c4[f].min() > p.cmax and c4[b].max() < p.cmin
                and c7[b].min() > p.cmax and c7[f].max() < p.cmin)


def mean(c4: np.ndarray, c7: np.ndarray, r: Regions, p: PolarityConfig) -> bool:
    """Eq. 30's thresholds on the region means."""
    return (r.mean(c4, True) > p.cmax and r.mean(c4, False) < p.cmin
            and r.mean(c7, False) > p.cmax and r.mean(c7, True) < p.cmin)


def fraction(c4: np.ndarray, c7: np.ndarray, r: Regions, p: PolarityConfig) -> bool:
    """Eq. 30 pointwise on at least ``fraction`` of each region's area."""
    front_ok = (c4 > p.cmax) & (c7 < p.cmin)
    rear_ok = (c4 < p.cmin) & (c7 > p.cmax)
    return r.share(front_ok, True) >= p.fraction and r.share(rear_ok, False) >= p.fraction


def mean_middle(c4: np.ndarray, c7: np.ndarray, r: Regions, p: PolarityConfig) -> bool:
    """Region means on either side of one threshold ``middle`` (0.5): high where expressed."""
    m = p.middle
    return (r.mean(c4, True) > m and r.mean(c4, False) < m
            and r.mean(c7, False) > m and r.mean(c7, True) < m)


def contrast(c4: np.ndarray, c7: np.ndarray, r: Regions, p: PolarityConfig) -> bool:
    """Front-rear differences of the means exceed ``contrast``: c4 higher in front, c7 in rear."""
    return (r.mean(c4, True) - r.mean(c4, False) > p.contrast
            and r.mean(c7, False) - r.mean(c7, True) > p.contrast)


READINGS: dict[str, Reading] = {
    "pointwise": pointwise,
    "mean": mean,
    "fraction": fraction,
    "mean_middle": mean_middle,
    "contrast": contrast,
}


class PolaritySwitch:
    """hc of Eq. 30 under one reading, latched at the first time it holds."""

    def __init__(self, config: PolarityConfig, regions: Regions, reading: str | None = None) -> None:
        self.name = config.reading if reading is None else reading
        if self.name not in READINGS:
            raise ValueError(f"unknown polarity reading {self.name!r}; choose from {', '.join(READINGS)}")
        self._test = READINGS[self.name]
        self.config = config
        self.regions = regions
        self.time: float | None = None

    @property
    def hc(self) -> int:
        return 0 if self.time is None else 1

    @property
    def huc(self) -> int:
        return 1 - self.hc

    def update(self, t: float, c4: np.ndarray, c7: np.ndarray) -> int:
        """Test polarity at time ``t`` (s) unless already reached; return hc."""
        if self.time is None and self._test(np.asarray(c4), np.asarray(c7), self.regions, self.config):
            self.time = float(t)
        return self.hc
