"""Active strain of each cell: the coordinated wave and the uncoordinated law (Eq. 31).

Eq. 31 as extracted reads

    ea_c  = c4 alpha_c sin(2 pi t/T - 2 (imax - i) / T) h_ri h_wave(p, t),
    ea_uc = c4 alpha_uc_ij sin(2 pi t / T_uc_ij),

with alpha_c = 2, T = 60 s, alpha_uc_ij in [0, 1], T_uc_ij in [60, 120] s and a
wave that switches rows on from the bow at "2 rc / T" (one row per period).
Our reading (docs/interpretation.md, A1-A4):

- amplitudes are lengths in µm over the 2 rc = 10 µm cell, so the strain
  amplitudes are alpha_c / (2 rc) = 0.2 and alpha_uc / (2 rc) in [0, 0.1];
- row i, once reached by the wave, follows sin(2 pi (t - t0)/T - phi (n - i))
  with n the leading row and phi the phase lag per row (case parameter,
  default 2 pi / 18: one wavelength over the primordium);
- a row not (yet) coordinated moves uncoordinated (huc = 1 there), or, under
  the two other readings of A3 (``idle_rows``), once the LLP has polarised:
  ``passive`` (no active strain and so no grip) or ``anchored`` (no active
  strain, both caps gripping);
- reversed polarity puts the leaders at the stern: the wave starts at row 1
  and the lag counts from it; the adhesion rule (Eq. 6) still moves cells
  toward +x.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field

import numpy as np

from llpmodel.coupling.llp.geometry import LLPLayout

#: what a row that the wave does not coordinate does once the LLP has polarised (ledger A3)
IDLE_ROWS = ("uncoordinated", "passive", "anchored")


@dataclass(frozen=True)
class ActivationConfig:
    """Eq. 31 parameters in internal units (strains, s, rad)."""

    strain_c: float = 0.2
    strain_uc_max: float = 0.1
    period: float = 60.0
    period_uc: tuple[float, float] = (60.0, 120.0)
    phase_lag: float = 2.0 * np.pi / 18.0
    rows_per_period: float = 1.0
    coordinated_rows: tuple[int, ...] = field(default_factory=tuple)
    reversed: bool = False
    idle_rows: str = "uncoordinated"
    seed: int = 0

    def __post_init__(self) -> None:
        lo, hi = self.period_uc
        if not (0 < lo <= hi):
            raise ValueError(f"period_uc must satisfy 0 < low <= high, got {self.period_uc}")
        for name in ("strain_c", "strain_uc_max"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"{name} must be >= 0")
        if self.idle_rows not in IDLE_ROWS:
            raise ValueError(f"idle_rows must be one of {', '.join(IDLE_ROWS)}, got {self.idle_rows!r}")
        for name in ("period", "rows_per_period"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0")


class ActiveStrain:
    """ea per cell at time t, for a layout, given the coordination switch hc and c4 per cell."""

    def __init__(self, layout: LLPLayout, config: ActivationConfig) -> None:
        self.config = config
        rng = np.random.default_rng(config.seed)
        n = layout.n_cells
        self.alpha_uc = rng.uniform(0.0, config.strain_uc_max, n)
        self.period_uc = rng.uniform(*config.period_uc, n)
        rows = layout.rows
        self.rows = rows
        lead = 1 if config.reversed else layout.n_rows
        #: rows behind the leading row, 0 for the leading row
        self.rank = np.abs(rows - lead)
        chosen = set(config.coordinated_rows) if config.coordinated_rows else set(range(1, layout.n_rows + 1))
        unknown = chosen - set(range(1, layout.n_rows + 1))
        if unknown:
            raise ValueError(f"coordinated rows {sorted(unknown)} do not exist (1..{layout.n_rows})")
        self.coordinated = np.isin(rows, sorted(chosen))

    def led_by(self, passes: np.ndarray, lead: int) -> ActiveStrain:
        """The same cells, with only those that ``passes`` of the coordinated ones coordinated and the wave
        starting at row ``lead`` (SDF-1's reading "leaders", ledger D5); the uncoordinated law unchanged."""
        other = copy.copy(self)
        other.coordinated = self.coordinated & np.asarray(passes, bool)
        other.rank = np.abs(self.rows - lead)
        return other

    def strain(self, t: float, c4: np.ndarray, t0: float | None) -> np.ndarray:
        """ea per cell at time t (s); ``t0`` is when polarity was reached (None: never)."""
        return self._evaluate(t, c4, t0, np.sin)

    def rate(self, t: float, c4: np.ndarray, t0: float | None) -> np.ndarray:
        """d(ea)/dt per cell at time t (1/s), c4 held fixed over a cycle."""
        return self._evaluate(t, c4, t0, np.cos, derivative=True)

    def _evaluate(self, t: float, c4: np.ndarray, t0: float | None, wave, derivative: bool = False
                  ) -> np.ndarray:
        cfg = self.config
        omega_uc = 2.0 * np.pi / self.period_uc
        uc = c4 * self.alpha_uc * wave(omega_uc * t) * (omega_uc if derivative else 1.0)
        if t0 is None:
            return uc
        on = self.coordinated & self.reached(t, t0)
        omega = 2.0 * np.pi / cfg.period
        phase = omega * (t - t0) - cfg.phase_lag * self.rank
        idle = uc if cfg.idle_rows == "uncoordinated" else np.zeros_like(uc)
        return np.where(on, c4 * cfg.strain_c * wave(phase) * (omega if derivative else 1.0), idle)

    def anchored(self, t: float, t0: float | None) -> np.ndarray | None:
        """Cells gripping with both caps at time t (1.0, else 0.0): the rows the wave does not
        coordinate, once polarised, under ``idle_rows = "anchored"``; None when there are none."""
        if self.config.idle_rows != "anchored" or t0 is None:
            return None
        return (~(self.coordinated & self.reached(t, t0))).astype(float)

    def reached(self, t: float, t0: float) -> np.ndarray:
        """Cells whose row the coordinating wave has reached by time t."""
        cfg = self.config
        return (t - t0) >= self.rank * cfg.period / cfg.rows_per_period
