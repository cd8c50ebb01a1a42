"""The stripe around the LLP on which SDF-1 lives, and its maps to the LLP's cells (ledger D4).

The fifth species (chem/sdf1.py) needs a domain larger than the primordium:
the LLP's ellipse and a margin of the stripe around it, in the LLP's frame
(the reference configuration, like the four species, ledger X1).  It is a
uniform FiPy grid of squares, so the two-point flux of its finite volumes is
exact in direction and the scheme second order in space.

- receptors on the grid: each grid cell takes the per-cell c4 and c7 of the
  LLP cell its centre lies in (Eqs 8, 9: a disc clipped by the ellipse), and
  0 outside the cells (the ECM between them and the stripe carry none);
- S on the LLP: S at the centroids of the chemistry's triangles, linear
  between the grid's cell centres (scipy's RegularGridInterpolator), whose
  area means per cell give each cell's S.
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
            return RegularGridInterpolator((ys, xs), np.asarray(S).reshape(self.ny, self.nx))(points)
        return sample


def stripe_grid(layout: LLPLayout, margin: float, h: float) -> Stripe:
    """The ellipse's bounding box grown by ``margin`` on every side, in squares of about ``h`` (µm)."""
    width, height = 2.0 * (layout.L + margin), 2.0 * (layout.l + margin)
    nx, ny = math.ceil(width / h), math.ceil(height / h)
    dx, dy = width / nx, height / ny
    mesh = Grid2D(dx=dx, dy=dy, nx=nx, ny=ny) + ((-width / 2.0,), (-height / 2.0,))
    centres = np.asarray(mesh.cellCenters).T
    inside = (centres[:, 0] / layout.L) ** 2 + (centres[:, 1] / layout.l) ** 2 <= 1.0
    cell = np.where(inside, layout.cell_of(centres), -1)
    return Stripe(mesh, cell, nx, ny)
