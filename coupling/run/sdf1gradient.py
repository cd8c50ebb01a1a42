"""What an SDF-1 run's gradient did: its series and the numbers docs/sdf1.md compares with the experiments.

The experiments' statements (Venkiteswaran et al. 2013; Dona et al. 2013):
the signalling gradient runs from high at the front to low at the rear, it is
linear across the primordium, and it forms within about 200 minutes and then
stays near steady state.  The numbers, from the per-synchronisation series
of :class:`llpmodel.coupling.run.sdf1source.SDF1Source`:

- front/rear ratio: the area mean over the front cells (Eq. 14) over the one
  over the rear cells, of S and of the signal s = c4 S (None where the rear
  has none);
- linearity: R² of the straight line through the row means of S (and of s)
  against the rows' x (1: linear; None where the rows are all alike);
- formation time: the first time after which the row means of S stay within
  10 % of their whole change (from t = 0 to the run's end) of their final
  values: 90 % formed.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from llpmodel.coupling.llp.geometry import LLPLayout
from llpmodel.coupling.run.sdf1source import SIGNAL, SDF1Source

S_ROW = SIGNAL - 1
#: the share of its whole change within which the gradient counts as formed
FORMED = 0.1


@dataclass(frozen=True)
class Series:
    t_s: np.ndarray             # (n,)
    velocity: np.ndarray        # (n, 2) µm/s, the v S saw up to each time
    x_axis: np.ndarray          # (nx,) µm
    S_axis: np.ndarray          # (n, nx): S along the LLP's axis
    S_cells: np.ndarray         # (n, cells)
    s_cells: np.ndarray         # (n, cells)

    @classmethod
    def of(cls, source: SDF1Source) -> Series:
        cells = np.stack(source.cells)
        return cls(np.array([h[0] for h in source.history]), np.array([h[1] for h in source.history]),
                   source.stripe.centres[source.stripe.axis(), 0], np.array([h[2] for h in source.history]),
                   cells[:, S_ROW], cells[:, SIGNAL])

    def save(self, path: Path) -> None:
        np.savez_compressed(path, **{k: getattr(self, k) for k in self.__dataclass_fields__})

    @classmethod
    def load(cls, path: Path) -> Series:
        with np.load(path) as data:
            return cls(**{k: data[k] for k in cls.__dataclass_fields__})


def row_means(values: np.ndarray, layout: LLPLayout, areas: np.ndarray) -> np.ndarray:
    """(n, rows): the area mean over each row's cells of per-cell ``values`` (n, cells)."""
    rows = layout.rows - 1
    w = np.bincount(rows, weights=areas, minlength=layout.n_rows)
    return np.stack([np.bincount(rows, weights=areas * v, minlength=layout.n_rows) / w for v in values])


def gradient(series: Series, layout: LLPLayout, areas: np.ndarray, threshold: float) -> dict[str, Any]:
    """The numbers of the module docstring, at the run's end (and the formation time over it)."""
    front = np.isin(layout.rows, list(layout.front_rows))

    def ratio(v: np.ndarray) -> float | None:
        """None where the rear has none (no SDF-1 at all)."""
        rear = np.dot(v[~front], areas[~front]) / areas[~front].sum()
        return float(np.dot(v[front], areas[front]) / areas[front].sum() / rear) if rear > 0 else None

    rows_S = row_means(series.S_cells, layout, areas)
    fit = np.polyfit(layout.row_x, rows_S[-1], 1)
    change = np.abs(rows_S - rows_S[-1]).max(axis=1)
    formed = change <= FORMED * max(change[0], 1e-12)
    # the first time after which it stays formed
    after = np.flatnonzero(~formed)
    first = 0 if after.size == 0 else min(after[-1] + 1, len(formed) - 1)
    leading = series.s_cells[-1] >= threshold
    return {"front_rear_S": ratio(series.S_cells[-1]), "front_rear_s": ratio(series.s_cells[-1]),
            "linearity_r2": _r2(layout.row_x, rows_S[-1]),
            "linearity_r2_s": _r2(layout.row_x, row_means(series.s_cells[-1:], layout, areas)[0]),
            "slope_per_100um": float(fit[0] * 100.0),
            "formation_h": float(series.t_s[first] / 3600.0),
            "S_front": float(rows_S[-1][list(layout.front_rows)[0] - 1:].mean()),
            "rows_at_threshold": sorted({int(r) for r in layout.rows[leading]}),
            "velocity_um_per_h": float(series.velocity[-1][0] * 3600.0)}


def _r2(x: np.ndarray, y: np.ndarray) -> float | None:
    """R² of the least-squares line through (x, y); None where y does not vary."""
    spread = y - y.mean()
    if spread @ spread <= 1e-24:
        return None
    residual = y - np.polyval(np.polyfit(x, y, 1), x)
    return float(1.0 - (residual @ residual) / (spread @ spread))
