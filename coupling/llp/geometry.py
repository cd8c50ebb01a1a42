"""The LLP layout: ellipse, cells, rows, front/rear split, adhesion caps.

Paper: Sec. 2.1 and Appendix "LLP Geometry", Eqs 8-14, Table 1.

Cell rule (ledger item G1): disc centres sit on a lattice of spacing 2 rc with
x-centres at odd multiples of rc and y-centres at even multiples of rc from the
ellipse centre; every disc that overlaps the ellipse is a cell, clipped by the
ellipse boundary.  For L = 90, l = 30, rc = 5 µm this gives the paper's 106
cells in 18 rows (3, 5, 5, 5, 7, ..., 7, 5, 5, 5, 3), 68 of them wholly inside.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np


@dataclass(frozen=True)
class LLPLayout:
    """Immutable description of the primordium at the onset of migration.

    Lengths in µm.  Rows are numbered 1 (stern, -x) to n_rows (bow, +x); the
    front (leading edge, Eq. 14) is the ``n_front_rows`` rows nearest the bow.
    """

    L: float
    l: float
    rc: float
    lf: float
    lr: float
    n_front_rows: int
    centres: np.ndarray = field(init=False, repr=False, compare=False)
    rows: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        centres = _overlapping_lattice_centres(self.L, self.l, self.rc)
        xs = np.unique(centres[:, 0])
        rows = np.searchsorted(xs, centres[:, 0]) + 1
        if not 0 < self.n_front_rows < xs.size:
            raise ValueError(
                f"n_front_rows = {self.n_front_rows} must lie in 1..{xs.size - 1}"
            )
        for name, arr in (("centres", centres), ("rows", rows)):
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    @property
    def n_cells(self) -> int:
        return int(self.centres.shape[0])

    @property
    def n_rows(self) -> int:
        return int(self.rows.max())

    @property
    def area(self) -> float:
        return float(np.pi * self.L * self.l)

    @cached_property
    def row_x(self) -> np.ndarray:
        """x-centre of each row, index 0 is row 1."""
        return np.unique(self.centres[:, 0])

    @property
    def px0(self) -> float:
        """x of the front/rear boundary (Eq. 14): the rear edge of the first front row."""
        return float(self.row_x[self.n_rows - self.n_front_rows] - self.rc)

    @property
    def front_rows(self) -> range:
        return range(self.n_rows - self.n_front_rows + 1, self.n_rows + 1)

    @cached_property
    def wholly_inside(self) -> np.ndarray:
        """True for the cells whose disc lies entirely inside the ellipse."""
        d = _distance_to_ellipse(self.centres, self.L, self.l)
        inside = _inside_ellipse(self.centres, self.L, self.l)
        return inside & (d >= self.rc - 1e-9)

    def h_front(self, points: np.ndarray) -> np.ndarray:
        """Eq. 14: 1 where px > px0."""
        return (np.asarray(points)[:, 0] > self.px0).astype(float)

    def h_rear(self, points: np.ndarray) -> np.ndarray:
        """Eq. 14: 1 where px < px0."""
        return (np.asarray(points)[:, 0] < self.px0).astype(float)

    def cell_of(self, points: np.ndarray) -> np.ndarray:
        """Cell index (0-based) of each point, -1 for ECM (Eqs 8, 9, 11)."""
        p = np.asarray(points, dtype=float)
        d2 = ((p[:, None, :] - self.centres[None, :, :]) ** 2).sum(axis=2)
        nearest = d2.argmin(axis=1)
        inside = d2[np.arange(p.shape[0]), nearest] < self.rc**2
        return np.where(inside, nearest, -1)

    def cap_of(self, points: np.ndarray, cells: np.ndarray | None = None) -> np.ndarray:
        """Adhesion cap of each point (Eq. 12): +1 frontal, -1 rear, 0 neither."""
        p = np.asarray(points, dtype=float)
        cells = self.cell_of(p) if cells is None else np.asarray(cells)
        dx = p[:, 0] - self.centres[np.maximum(cells, 0), 0]
        cap = np.where(dx > self.lf, 1, np.where(dx < -self.lr, -1, 0))
        return np.where(cells >= 0, cap, 0)


def _inside_ellipse(p: np.ndarray, a: float, b: float) -> np.ndarray:
    p = np.asarray(p, dtype=float)
    return (p[:, 0] / a) ** 2 + (p[:, 1] / b) ** 2 <= 1.0


def _distance_to_ellipse(p: np.ndarray, a: float, b: float, n: int = 200_000) -> np.ndarray:
    """Distance from each point to the ellipse boundary, by dense sampling (error < 1e-3 µm)."""
    t = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    boundary = np.column_stack([a * np.cos(t), b * np.sin(t)])
    out = np.empty(len(p))
    for k, q in enumerate(np.asarray(p, dtype=float)):
        out[k] = np.sqrt(((boundary - q) ** 2).sum(axis=1).min())
    return out


def _overlapping_lattice_centres(a: float, b: float, rc: float) -> np.ndarray:
    """Lattice centres (odd multiples of rc in x, even in y) of discs overlapping the ellipse."""
    kx = int(np.ceil(a / (2.0 * rc))) + 1
    ky = int(np.ceil(b / (2.0 * rc))) + 1
    xs = rc * (2.0 * np.arange(-kx, kx) + 1.0)
    xs = xs[np.abs(xs) < a + rc]
    ys = 2.0 * rc * np.arange(-ky, ky + 1, dtype=float)
    ys = ys[np.abs(ys) < b + rc]
    grid = np.array([(x, y) for x in xs for y in ys])
    inside = _inside_ellipse(grid, a, b)
    near = _distance_to_ellipse(grid, a, b) < rc
    keep = inside | near
    order = np.lexsort((grid[keep, 1], grid[keep, 0]))
    return grid[keep][order]
