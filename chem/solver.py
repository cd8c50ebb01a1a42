"""One time step of the four-species system with FiPy (Eqs 1-4 and variants).

Scheme, per step, in the order W, F, c4, c7 (each with the others' newest
values):

- W and F (reaction-diffusion, FiPy): linearised backward Euler, first order
  in time.  Each reaction rate is written as P - L u with P, L >= 0 from the
  latest values (the logistic term of W linearised by one Newton step, see
  :func:`_logistic_split`); L u is implicit (``ImplicitSourceTerm``), P
  explicit.  With the two-point-flux FV Laplacian the matrix is an M-matrix,
  so W, F cannot become negative, and F stays <= 1.  W stays <= 1 for
  Sa dt <= 1; longer steps can overshoot it (the linearised logistic term),
  which the step controller rejects.
- c4 and c7 do not diffuse: at each FiPy cell they obey a logistic ODE whose
  exact solution over the step, with F (resp. W) held at its new value, is
  used (:func:`_logistic_exact`).  Their dynamics are 1000x slower than those
  of W and F, and backward Euler on them at the steps W and F allow (up to
  15 min) was off by 4e-3 at 2 h; the exact update removes that error and
  keeps them in [0, 1] for any step.

:meth:`ReactionDiffusion.step` reports how far any value left [0, 1] so that
the step controller can reject such a step.

Zero-flux boundaries are FiPy's default (no boundary condition set).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from fipy import CellVariable, DiffusionTerm, ImplicitSourceTerm, TransientTerm
from fipy.meshes.mesh2D import Mesh2D
from fipy.solvers.convergence import Divergence
from fipy.solvers.scipy import LinearPCGSolver

from llpmodel.chem.model import SPECIES, Coefficients, Gates


class LinearSolveFailed(RuntimeError):
    """A linear solve did not reach its tolerance; the step must not be used."""


class ReactionDiffusion:
    """W, F, c4, c7 on a FiPy mesh, advanced in place by :meth:`step`.

    Parameters
    ----------
    mesh : FiPy mesh (lengths in µm).
    h_front : front indicator per FiPy cell (Eq. 14); h_rear = 1 - h_front.
    coefficients, gates : Table 2 column and equation variant.
    initial : initial value per species, scalar or per cell, in [0, 1].
    source : optional extra production rate (1/s) per cell added to the W and
        F equations, e.g. a manufactured-solution forcing or an external
        signal.  c4 and c7 take none.  A negative source voids the positivity
        guarantee (the step controller still rejects steps leaving [0, 1]).
    linear_tolerance : residual tolerance of each linear solve, relative to
        the right-hand side.  FiPy skips the solve when the old value already
        meets the tolerance; with FiPy's default (1e-5) the slow c4/c7
        dynamics freeze (docs/numerics.md, linear solves), so this must be tight.
    """

    def __init__(self, mesh: Mesh2D, h_front: np.ndarray, coefficients: Coefficients,
                 gates: Gates, initial: Mapping[str, float | np.ndarray],
                 linear_tolerance: float = 1e-12,
                 source: Mapping[str, np.ndarray] | None = None) -> None:
        self.coefficients = coefficients
        h_front = np.asarray(h_front, dtype=float)
        gate_value = {"front": h_front, "rear": 1.0 - h_front,
                      "all": np.ones_like(h_front), "none": np.zeros_like(h_front)}
        self.fields = {name: CellVariable(mesh=mesh, name=name, value=initial[name])
                       for name in SPECIES}
        self._check_initial()
        self.solver = LinearPCGSolver(tolerance=linear_tolerance, criterion="RHS", iterations=2000)
        unknown = set(source or {}) - {"W", "F"}
        if unknown:
            raise ValueError(f"a source may act on W and F only, not on {sorted(unknown)}")
        self._source = {k: np.asarray(v, dtype=float) for k, v in (source or {}).items()}
        self._gate = {k: gate_value[getattr(gates, k)] for k in ("Sa", "Ra", "Pb", "Rb")}
        # Source split P - L u per species; P and L are refreshed with numpy before
        # each solve, which keeps FiPy's expression trees (and their cost) small.
        self._P = {name: CellVariable(mesh=mesh, value=0.0) for name in ("W", "F")}
        self._L = {name: CellVariable(mesh=mesh, value=0.0) for name in ("W", "F")}
        diffusivity = {"W": coefficients.Da, "F": coefficients.Db}
        self._equations = {
            name: TransientTerm() == DiffusionTerm(coeff=D) + self._P[name]
            - ImplicitSourceTerm(coeff=self._L[name])
            for name, D in diffusivity.items()
        }

    def _check_initial(self) -> None:
        for name, var in self.fields.items():
            v = np.asarray(var.value)
            if not (np.all(np.isfinite(v)) and v.min() >= 0.0 and v.max() <= 1.0):
                raise ValueError(f"initial {name} must lie in [0, 1], got range "
                                 f"[{v.min():.3g}, {v.max():.3g}]")

    def step(self, dt: float) -> float:
        """Advance all species by ``dt`` seconds; return :meth:`excursion` afterwards."""
        for name in ("W", "F"):
            P, L = self._rates(name)
            self._P[name].setValue(P + self._source[name] if name in self._source else P)
            self._L[name].setValue(L)
            self._equations[name].solve(var=self.fields[name], dt=dt, solver=self.solver)
            if isinstance(self.solver.convergence, Divergence):
                conv = self.solver.convergence
                raise LinearSolveFailed(f"{name}: {type(conv).__name__} after {conv.iterations} "
                                        f"iterations, residual {conv.residual:.3g}")
        c, W, F = self.coefficients, self.fields["W"].value, self.fields["F"].value
        for name, rate, decay, driver in (("c4", c.Pc, c.Rc, F), ("c7", c.Pd, c.Rd, W)):
            var = self.fields[name]
            var.setValue(_logistic_exact(np.asarray(var.value), rate - decay * np.asarray(driver), rate, dt))
        return self.excursion()

    def excursion(self) -> float:
        """How far any species lies outside [0, 1] (0.0 when all are inside)."""
        return max(max(-float(np.min(v.value)), float(np.max(v.value)) - 1.0, 0.0)
                   for v in self.fields.values())

    def _rates(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """Production P >= 0 and loss rate L >= 0 of W or F at the newest values."""
        c, g = self.coefficients, self._gate
        W, F = np.asarray(self.fields["W"].value), np.asarray(self.fields["F"].value)
        if name == "F":    # Pb W (1 - F) g_Pb - Rb F W g_Rb: linear in F, split exactly
            grow = c.Pb * g["Pb"] * W
            return grow, grow + c.Rb * g["Rb"] * W
        return _logistic_split(W, c.Sa * g["Sa"], c.Ra * g["Ra"] * F)   # Sa W (1-W) g_Sa - Ra W F g_Ra

    def state(self) -> dict[str, np.ndarray]:
        """A copy of the current values."""
        return {name: np.array(var.value) for name, var in self.fields.items()}

    def set_state(self, state: Mapping[str, np.ndarray]) -> None:
        for name in SPECIES:
            self.fields[name].setValue(state[name])


def _logistic_split(u: np.ndarray, r: float | np.ndarray, s: float | np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray]:
    """P, L >= 0 for f(u) = r u (1 - u) - s u, linearised about u (one Newton step).

    Newton: f(v) ≈ P_N - L_N v with P_N = r u², L_N = r (2u - 1) + s.  Where
    L_N < 0 (early growth) the whole rate is taken explicitly (P = f(u) >= 0,
    L = 0) so P and L stay non-negative.  A plain split P = r u, L = r u + s
    would also be positive, but it slows the net rate by a factor
    1 / (1 + r dt), an O(dt) bias that the predictor error estimate cannot see
    (c7 at 24 h off by 6e-3 at dt = 15 min).
    """
    P = r * u * u
    L = r * (2.0 * u - 1.0) + s
    explicit = L < 0.0
    P = np.where(explicit, P - L * u, P)
    return P, np.where(explicit, 0.0, L)


def _logistic_exact(u: np.ndarray, alpha: np.ndarray, beta: float, dt: float) -> np.ndarray:
    """Exact solution after ``dt`` of u' = u (alpha - beta u), alpha held fixed (Eqs 3, 4).

    With v = 1/u the equation is linear, v' = -alpha v + beta, so
    v(dt) = v0 e^(-alpha dt) + beta (1 - e^(-alpha dt)) / alpha, i.e.
    u(dt) = u0 / (e^(-alpha dt) + beta u0 (1 - e^(-alpha dt)) / alpha), written so
    that u0 = 0 stays 0 and no 1/u0 is formed (a subnormal u0 would overflow it).
    With alpha <= beta (true for Eqs 3-4, as F, W >= 0) u <= 1 stays <= 1.
    """
    alpha = np.broadcast_to(np.asarray(alpha, dtype=float), u.shape)
    x = alpha * dt
    small = np.abs(x) < 1e-12
    growth = np.where(small, dt, -np.expm1(-x) / np.where(small, 1.0, alpha))
    return u / (np.exp(-x) + beta * growth * u)
