"""The fifth species S: SDF-1 (Cxcl12a) over the stripe under the LLP, a self-generated gradient.

Not in the paper (its Sec. 4 names SDF-1 as the signal it lacks); the form
and its sources are in docs/model.md (Sec. 8) and the ledger (D1-D6).  In the
LLP's co-moving frame the stripe of cells that make Cxcl12a moves backwards
at the LLP's velocity v, so

    dS/dt = D_S ΔS + v · ∇S + supply (1 - S) - k7 c7 S - k4 c4 S        (D1)

with S the chemokine relative to the wild-type stripe's free level (S = 1
where no receptor takes it up), and c4, c7 the receptor levels of the cells
(zero outside them).  The domain is the stripe: its far ends are held at the
stripe's free level (1, or 0 on a stripe that makes none: cxcl12a loss), its
long edges have zero flux (the chemokine stays on the stripe).

Scheme: finite volumes (FiPy), backward Euler.  The transport is written
conservatively, d S/dt + ∇ · (u S) with u = -v (uniform, so the same as
v · ∇S), by FiPy's exponential scheme, which gives an M-matrix for any cell
Péclet number; the losses are implicit and the supply explicit.  So S stays
in [0, 1] for any step: S >= 0 by the M-matrix, and 1 - S obeys the same
kind of equation with non-negative sources and 1 - level >= 0 on the boundary.

The class has the step-controller protocol of :class:`llpmodel.chem.solver.ReactionDiffusion`
(``step``, ``state``, ``set_state``), so :class:`llpmodel.chem.stepping.Stepper` advances it
with its error control; :meth:`expose` sets what S sees over the next steps.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from fipy import CellVariable, DiffusionTerm, ExponentialConvectionTerm, FaceVariable, ImplicitSourceTerm, \
    TransientTerm
from fipy.solvers.convergence import Divergence
from fipy.solvers.scipy import LinearLUSolver

from llpmodel.chem.model import require_nonnegative
from llpmodel.chem.solver import LinearSolveFailed


@dataclass(frozen=True)
class SDF1Coefficients:
    """Eq. D1 in internal units: D in µm²/s, rates in 1/s (ledger D2)."""

    D: float
    supply: float
    k7: float
    k4: float

    def __post_init__(self) -> None:
        require_nonnegative(self, "SDF-1 coefficient")
        if self.D == 0:
            raise ValueError("SDF-1 coefficient D must be > 0")

    def decay_length(self, c4: float, c7: float) -> float:
        """sqrt(D / (supply + k7 c7 + k4 c4)) (µm): how far a change of S reaches where v = 0."""
        return float(np.sqrt(self.D / (self.supply + self.k7 * c7 + self.k4 * c4)))


class SDF1:
    """S on a FiPy mesh (lengths in µm), advanced in place by :meth:`step`.

    Parameters
    ----------
    mesh : the stripe's FiPy mesh.
    coefficients : Eq. D1's.
    initial : S at the start, scalar or per cell, in [0, 1].
    level : the stripe's free level, at which the held faces are held.
    held : the boundary faces held at ``level``: True all, False none (a closed domain), or a mask of
        the mesh's faces; the others have zero flux, and the stripe does not cross them (the
        transport is 0 there).
    source : optional extra production rate (1/s) per cell (a manufactured solution's forcing).
    """

    def __init__(self, mesh, coefficients: SDF1Coefficients, initial: float | np.ndarray = 1.0,
                 level: float = 1.0, held: bool | np.ndarray = True, linear_tolerance: float = 1e-12,
                 source: np.ndarray | None = None) -> None:
        self.mesh = mesh
        self.coefficients = coefficients
        self.S = CellVariable(mesh=mesh, name="S", value=initial)
        exterior = np.asarray(mesh.exteriorFaces, bool)
        self.held = exterior & (held if not isinstance(held, bool) else np.full(exterior.shape, held))
        if self.held.any():
            self.S.constrain(level, np.asarray(self.held))
        v = np.asarray(self.S.value)
        if not (np.all(np.isfinite(v)) and v.min() >= 0.0 and v.max() <= 1.0):
            raise ValueError(f"initial S must lie in [0, 1], got range [{v.min():.3g}, {v.max():.3g}]")
        self._loss = CellVariable(mesh=mesh, value=coefficients.supply)
        self._gain = CellVariable(mesh=mesh, value=coefficients.supply
                                  + (0.0 if source is None else np.asarray(source, float)))
        self._u = FaceVariable(mesh=mesh, rank=1, value=0.0)
        self._terms()
        # the exponential scheme's matrix is not symmetric: LU, not conjugate gradients
        self.solver = LinearLUSolver(tolerance=linear_tolerance, criterion="RHS")

    def expose(self, c4: np.ndarray, c7: np.ndarray, v: tuple[float, float]) -> None:
        """Receptor levels per mesh cell and the LLP's velocity (µm/s) for the steps that follow."""
        c = self.coefficients
        self._loss.setValue(c.supply + c.k7 * np.asarray(c7, float) + c.k4 * np.asarray(c4, float))
        # the stripe moves at -v in the LLP's frame
        u = -np.asarray(v, float)[:, None] * np.ones(self.mesh.numberOfFaces)
        u[:, np.asarray(self.mesh.exteriorFaces, bool) & ~self.held] = 0.0
        self._u.setValue(u)
        self._terms()

    def _terms(self) -> None:
        """The equation's terms, made anew whenever v changes: FiPy's convection term keeps its boundary
        coefficients from its first use, which at a new velocity would break the M-matrix (S past 1)."""
        self._transport = DiffusionTerm(coeff=self.coefficients.D) - ExponentialConvectionTerm(coeff=self._u)
        self._equation = TransientTerm() == self._transport + self._gain - ImplicitSourceTerm(coeff=self._loss)

    def step(self, dt: float) -> float:
        """Advance S by ``dt`` seconds; return how far it left [0, 1] (0.0 inside)."""
        self._equation.solve(var=self.S, dt=dt, solver=self.solver)
        if isinstance(self.solver.convergence, Divergence):
            conv = self.solver.convergence
            raise LinearSolveFailed(f"S: {type(conv).__name__} after {conv.iterations} iterations, "
                                    f"residual {conv.residual:.3g}")
        return self.excursion()

    def excursion(self) -> float:
        v = np.asarray(self.S.value)
        return max(-float(v.min()), float(v.max()) - 1.0, 0.0)

    def mass(self) -> float:
        """The integral of S over the mesh (µm²)."""
        return float(np.dot(self.S.value, self.mesh.cellVolumes))

    def rates(self) -> dict[str, float]:
        """The terms of S's mass balance at the current S (µm²/s): the supply, the receptors' uptake
        and the inflow through the boundary (diffusion and transport; interior faces cancel)."""
        S, V = np.asarray(self.S.value), np.asarray(self.mesh.cellVolumes)
        gain, loss = np.asarray(self._gain.value), np.asarray(self._loss.value)
        supply = self.coefficients.supply
        # FiPy's residual of the transport alone at S, per cell: (operator applied to S) x volume
        inflow = float(np.sum(self._transport.justResidualVector(var=self.S)))
        return {"supply": float(np.dot(gain - supply * S, V)),
                "uptake": float(np.dot((loss - supply) * S, V)),
                "inflow": inflow}

    def state(self) -> dict[str, np.ndarray]:
        return {"S": np.array(self.S.value)}

    def set_state(self, state: Mapping[str, np.ndarray]) -> None:
        self.S.setValue(state["S"])
