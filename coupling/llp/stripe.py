"""The stripe under the LLP on which SDF-1 lives, and its maps to the LLP's cells (ledger D4).

The fifth species (chem/sdf1.py) needs a domain larger than the primordium:
the stripe under the LLP and a margin of it ahead and behind, in the LLP's
frame (the reference configuration, like the four species, ledger X1).  The
stripe runs along x, ``width`` wide (at least the LLP's 2 l, so that it
covers every cell); its ends are held at the stripe's free level and its long
edges have zero flux.  It is a uniform FiPy grid of squares, so the two-point
flux of its finite volumes is exact in direction and the scheme second order
in space.

- receptors on the grid: each grid cell takes the per-cell c4 and c7 of the
  LLP cell its centre lies in (Eqs 8, 9: a disc clipped by the ellipse), and
  0 outside the cells (the ECM between them and the stripe carry none);
- S on the LLP: S at the centroids of the chemistry's triangles, linear
  between the grid's cell centres (scipy's RegularGridInterpolator; extended
  over the half square between the outer centres and the stripe's edges),
  whose area means per cell give each cell's S.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from fipy import Grid2D
from scipy.interpolate import RegularGridInterpolator

from llpmodel.coupling.llp.geometry import LLPLayout


@dataclass(frozen=True)
class Stripe:
    """The grid (``mesh``, lengths in µm, the LLP's centre at the origin) and the LLP cell of each grid cell
    (``cell``, -1 outside the cells)."""

    mesh: Grid2D
    cell: np.ndarray
    nx: int
    ny: int

    @property
    def ends(self) -> np.ndarray:
        """The faces of the stripe's two ends (held at its free level)."""
        return np.asarray(self.mesh.facesLeft | self.mesh.facesRight, bool)

    @property
    def centres(self) -> np.ndarray:
        return np.asarray(self.mesh.cellCenters).T

    def on_grid(self, per_cell: np.ndarray) -> np.ndarray:
        """A per-cell value on every grid cell, 0 outside the cells."""
        return np.where(self.cell >= 0, np.asarray(per_cell, float)[np.maximum(self.cell, 0)], 0.0)

    def axis(self) -> np.ndarray:
        """The grid cells of the row nearest the LLP's axis (y = 0), stern to bow."""
        c = self.centres
        row = int(np.argmin(np.abs(c[::self.nx, 1])))
        return np.arange(row * self.nx, (row + 1) * self.nx)

    def sampler(self, points: np.ndarray):
        """A function of S per grid cell that returns S at ``points`` (n x 2, inside the grid)."""
        c = self.centres
        xs, ys = c[:self.nx, 0], c[::self.nx, 1]
        points = np.asarray(points, float)[:, ::-1]

        def sample(S: np.ndarray) -> np.ndarray:
            # within half a square of the stripe's edges (the ellipse's tips) the line is extended; the
            # clip keeps what that extension adds to S (at most half a square's change) inside [0, 1]
            grid = RegularGridInterpolator((ys, xs), np.asarray(S).reshape(self.ny, self.nx), bounds_error=False,
                                           fill_value=None)
            return np.clip(grid(points), 0.0, 1.0)
        return sample


def grid_shape(L: float, margin: float, h: float, width: float) -> tuple[int, int]:
    """The squares (along, across) of the stripe ``width`` wide under an LLP of semi-axis ``L``, ``margin``
    beyond its tips, in squares of at most ``h`` (all µm): what the case loader bounds before any grid is made."""
    return math.ceil(2.0 * (L + margin) / h), math.ceil(width / h)


def stripe_grid(layout: LLPLayout, margin: float, h: float, width: float) -> Stripe:
    """The stripe ``width`` wide (>= 2 l) from ``margin`` behind the LLP's stern to ``margin`` ahead of its
    bow, in squares of about ``h`` (all µm)."""
    if width < 2.0 * layout.l:
        raise ValueError(f"the stripe ({width:g} um) must be at least as wide as the LLP ({2.0 * layout.l:g} um)")
    nx, ny = grid_shape(layout.L, margin, h, width)
    width, height = 2.0 * (layout.L + margin), width
    dx, dy = width / nx, height / ny
    mesh = Grid2D(dx=dx, dy=dy, nx=nx, ny=ny) + ((-width / 2.0,), (-height / 2.0,))
    centres = np.asarray(mesh.cellCenters).T
    inside = (centres[:, 0] / layout.L) ** 2 + (centres[:, 1] / layout.l) ** 2 <= 1.0
    cell = np.where(inside, layout.cell_of(centres), -1)
    return Stripe(mesh, cell, nx, ny)
