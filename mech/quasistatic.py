"""One quasi-static step of the cell/ECM body with switching adhesion (Eqs 5-7).

Inertia is dropped (docs/mechanics.md; earlier measurements: inertial force density 5.5e-6 against
friction 5.2 and elastic 2e8 N/m³ at amplitude 0.1).  Friction is then 1e-8
of the elastic forces, which has two consequences this solver is built on:

1. the deformation is the free-body equilibrium f_int(u) = 0 (friction
   changes it by about 1e-8): it is solved by Newton with three DOFs pinned,
   which removes the three rigid modes the stiffness matrix cannot hold;
2. the rigid-body motion is what the friction alone selects: the total
   friction force and torque must vanish (internal forces have none).  With
   friction -mu h_grip (x - x_n)/dt on the gripping caps (Eq. 6) this is a
   3x3 problem with a closed-form answer about the friction-weighted centroid.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sp
from numba import njit, prange
from threadpoolctl import ThreadpoolController

from llpmodel.mech.body import body_stress, constants
from llpmodel.mech.fem import P1Body
from llpmodel.mech.linear import SymmetricSolver
from llpmodel.mech.material import Elastic, cauchy, stress_invariants


@dataclass(frozen=True)
class MechParams:
    """Table 1 in internal units (kPa, kPa·s, friction kPa·s/µm²)."""

    solid: Elastic
    fluid: Elastic
    mu_fv: float
    ecm: Elastic
    mu_ecm: float
    mu_front: float
    mu_rear: float


class _NotConverged(RuntimeError):
    pass


class StepFailed(RuntimeError):
    """A step that no Newton strategy could take: its message gives the reason (the run loop,
    which knows the run's step, adds it); ``t``, where known, the simulated time at its end, s."""

    def __init__(self, message: str, t: float | None = None) -> None:
        super().__init__(message)
        self.t = t


@dataclass
class StepInfo:
    iterations: int
    translation: np.ndarray
    rotation: float
    #: the relative residual of the accepted state itself, on the steps :attr:`QuasiStatic.audit_every`
    #: picks (None on the others)
    audited: float | None = None


class QuasiStatic:
    """Cells (solid + Maxwell fluid in parallel) in a Kelvin-Voigt ECM.

    ``cell_id`` per triangle (-1 = ECM), ``cap`` per triangle (+1 frontal,
    -1 rear, 0).  :meth:`step` takes per-cell active strain and grip flags.
    ``period``: the period (s) of the active strain's wave, if it has one; Newton's
    predictor then extrapolates it exactly (:meth:`predictor`).  ``single_factor``: the
    reused tangent factorised in single precision (mech/linear.py); the residual that
    decides convergence stays in double.  ``threads``: the linear solver's thread count
    (mech/linear.py: the iterates depend on it in their last bits).  ``ecm_order``: the order
    of the BDF formula for the ECM's strain rate (:meth:`ecm_rate`).  ``cycle_predictor``
    (with a period): Newton may start from the last cycle's state instead (:meth:`cycle_prediction`).
    ``audit_every``: every so many steps the accepted state is evaluated once more, its stresses
    kept and its own residual reported (:attr:`StepInfo.audited`).  ``residual_tol``: a correction
    below ``du_tol`` ends Newton only where the relative residual it corrected
    (:meth:`relative_residual`) is below this too; else Newton goes on, on a fresh tangent if it
    was reusing one (None: the correction alone decides, as before).
    """

    def __init__(self, points: np.ndarray, triangles: np.ndarray, cell_id: np.ndarray,
                 cap: np.ndarray, params: MechParams, du_tol: float = 1e-6,
                 max_iterations: int = 25, refresh_ratio: float = 0.6, solver: str = "auto",
                 period: float | None = None, single_factor: bool = False, threads: int = 1,
                 ecm_order: int = 2, cycle_predictor: bool = False, audit_every: int | None = None,
                 residual_tol: float | None = None) -> None:
        if ecm_order not in range(1, 7):
            raise ValueError(f"ecm_order must be 1 to 6 (BDF formulas beyond 6 are unstable), got {ecm_order!r}")
        self.body = P1Body(points, triangles)
        self.cell_id = np.asarray(cell_id)
        self.cap = np.asarray(cap)
        self.params = params
        self.is_cell = self.cell_id >= 0
        #: row of each triangle in the fluid state (-1: ECM)
        self._fluid_row = np.where(self.is_cell, np.cumsum(self.is_cell) - 1, -1)
        self._constants = constants(params.solid, params.fluid, params.mu_fv, params.ecm, params.mu_ecm)
        self.du_tol = du_tol
        self.max_iterations = max_iterations
        self.refresh_ratio = refresh_ratio
        self.period = period
        self.ecm_order = ecm_order
        self.audit_every = audit_every
        self.residual_tol = residual_tol
        self.cycle_predictor = cycle_predictor and period is not None
        #: the states after the last steps of equal length ``_cycle_dt``, oldest first (one cycle and one)
        self._cycle: list[np.ndarray] = []
        self._cycle_dt = 0.0
        #: whether the last cycle's state predicted the last step better than the wave's extrapolation
        self._prefer_cycle = False
        ne = self.body.triangles.shape[0]
        self.u = np.zeros(self.body.n_dofs)
        self.u_prev = self.u.copy()
        self.u_prev2 = self.u.copy()
        self.steps = 0
        self.factorisations = 0
        #: steps whose Newton loop had to be restarted with a fresh tangent from the last state
        self.retries = 0
        self._F = np.broadcast_to(np.eye(2), (ne, 2, 2)).copy()
        self._P = np.zeros((ne, 2, 2))
        self._rotation = 0.0
        self._factorised = False
        self._K: sp.csr_matrix | None = None
        #: inverse viscous metric of the fluid branch, per cell triangle
        self.Cv_inv = np.broadcast_to(np.eye(3), (int(self.is_cell.sum()), 3, 3)).copy()
        #: the ECM's Green strain of the last ``ecm_order`` steps, a ring: E_n at row ``_E_newest``,
        #: E_n-j at row (_E_newest + j) % ecm_order
        self._E_history = np.zeros((ecm_order, ne, 2, 2))
        self._E_newest = 0
        #: the last steps' lengths, the latest first
        self._gaps = np.zeros(ecm_order)
        self._ecm_rate_of: tuple[int, float] | None = None
        # Pin the stern-most node (x, y) and the bow-most node (y): on the LLP mesh both
        # lie on the symmetry axis, so the pinned solve keeps the mirror symmetry.
        stern, bow = self.body.axis_tips()
        self.pinned = np.array([2 * stern, 2 * stern + 1, 2 * bow + 1])
        pattern = self.body.matrix(np.zeros((ne, 36)))
        self.linear = SymmetricSolver(pattern, solver, single_factor, threads)
        pattern = pattern.tocoo()
        on_pin = np.isin(pattern.row, self.pinned) | np.isin(pattern.col, self.pinned)
        self._pin_entries = np.flatnonzero(on_pin)
        self._pin_diagonal = np.flatnonzero(on_pin & (pattern.row == pattern.col))
        self._grip = _GripMap(self.body, self.cell_id, self.cap)
        self._node_area = self.body.lumped_area(np.ones(ne))[::2] / self.body.area.sum()
        self._blas = ThreadpoolController().select(internal_api="openblas")
        #: the force of the residual's unit: the cells' modulus over the body's size
        self._force_scale = params.solid.E * np.sqrt(self.body.area.sum())

    @property
    def sigma(self) -> np.ndarray:
        """Cauchy stress per triangle (kPa) at the end of the last step."""
        sig = cauchy(self._F, self._P)
        _rotate(sig, np.cos(self._rotation), np.sin(self._rotation))
        return sig

    @property
    def invariants(self) -> tuple[np.ndarray, np.ndarray]:
        """In-plane von Mises stress and trace of sigma per triangle (kPa) at the end of the last
        step (invariant: the rigid rotation drops out, so :attr:`sigma` need not be formed)."""
        return stress_invariants(self._F, self._P)

    @property
    def von_mises(self) -> np.ndarray:
        """In-plane von Mises stress per triangle (kPa) at the end of the last step."""
        return self.invariants[0]

    @property
    def x(self) -> np.ndarray:
        """Current node positions (n, 2)."""
        return self.body.X + self.u.reshape(-1, 2)

    @property
    def centroid(self) -> np.ndarray:
        """Area-weighted centroid of the current configuration (P1 nodes carry a third of each triangle)."""
        return self._node_area @ self.x

    def stresses(self, u: np.ndarray, ea_element: np.ndarray, dt: float, tangent: bool = True,
                 F: np.ndarray | None = None
                 ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray, np.ndarray]:
        """P, tangent (None without ``tangent``), new fluid Cv^-1 and Green strain (ECM rows), per element.

        ``F`` may be passed when the caller already has Grad u of ``u``.
        """
        F = self.body.deformation_gradient(u) if F is None else F
        P = np.empty_like(F)
        A = np.empty(F.shape + (2, 2)) if tangent else np.empty((1, 2, 2, 2, 2))
        Cv_new = np.empty_like(self.Cv_inv)
        E = np.empty((F.shape[0], 2, 2))
        weight, E_ref = self.ecm_rate(dt)
        inverted = body_stress(F, np.ascontiguousarray(ea_element, dtype=float), self._fluid_row, self.Cv_inv,
                               E_ref, *self._constants, dt, weight, P, A, Cv_new, E, tangent)
        if inverted:
            raise FloatingPointError(f"{inverted} triangles inverted")
        return P, A if tangent else None, Cv_new, E

    def ecm_rate(self, dt: float) -> tuple[float, np.ndarray]:
        """Weight w and reference E_ref of the ECM strain rate dE/dt = w (E - E_ref) / dt.

        The BDF formula of order k = min(:attr:`ecm_order`, steps + 1) on the last k states
        (variable-step weights, :func:`bdf_weights`): BDF2 reads
        dE/dt = [(1 + 2 omega)/(1 + omega) E - (1 + omega) E_n + omega²/(1 + omega) E_n-1] / dt
        with omega = dt / dt_n.  Order 2 or more, since backward Euler leaves a first-order
        error of the ECM's viscous stress in the per-cycle displacement (measured:
        docs/benchmarks.md); the first step is backward Euler.
        """
        if self._ecm_rate_of == (self.steps, dt):
            return self._ecm_rate
        order = min(self.ecm_order, self.steps + 1)
        w = bdf_weights(np.concatenate([[dt], self._gaps[:order - 1]])) * dt
        rows = (self._E_newest + np.arange(order)) % self.ecm_order
        E_ref = np.empty(self._E_history.shape[1:])
        _combine(self._E_history, rows, -w[1:] / w[0], E_ref)
        # the Newton loop asks for it at every stress evaluation of the step
        self._ecm_rate_of, self._ecm_rate = (self.steps, dt), (float(w[0]), E_ref)
        return self._ecm_rate

    def _record_ecm(self, E: np.ndarray, dt: float) -> None:
        """Keep the ECM strain ``E`` reached by a step of length ``dt`` for the next steps' rates."""
        self._E_newest = (self._E_newest - 1) % self.ecm_order
        self._E_history[self._E_newest] = E
        self._gaps = np.concatenate([[dt], self._gaps[:-1]])

    def step(self, dt: float, ea_cell: np.ndarray, ea_rate: np.ndarray,
             anchored: np.ndarray | None = None) -> StepInfo:
        # The step calls BLAS only on tiny products, where OpenBLAS's spinning worker
        # threads would take the core the compiled loops and PARDISO need (20 cycles
        # at h = 1 µm through the run loop: 21.9 against 11.9 s, docs/mechanics.md).
        with self._blas.limit(limits=1):
            return self._step(dt, ea_cell, ea_rate, anchored)

    def _step(self, dt: float, ea_cell: np.ndarray, ea_rate: np.ndarray,
              anchored: np.ndarray | None = None) -> StepInfo:
        """Advance by ``dt`` (s) to the per-cell active strain ``ea_cell`` (Eq. 7).

        ``ea_rate`` is d(ea)/dt of each cell: the frontal cap grips while it is
        negative, the rear cap while it is positive (Eq. 6).  Either one value
        per cell (its sign holds for the whole step) or two rows, the rates at
        the start and at the end of the step: where they differ in sign the cap
        switches inside the step, at the zero of the rate taken linear in between
        (:func:`grip_schedule`, :meth:`_rigid_step`).  ``anchored`` (per cell, 1 or 0)
        marks cells gripping with both caps for the whole step whatever their rate
        (a reading of the rows the wave leaves idle, not Eq. 6 itself).

        Newton starts from :meth:`predictor` and
        reuses the factorisation of an earlier tangent while it converges
        fast (contraction < ``refresh_ratio`` per iteration); otherwise the
        tangent is refactorised, unless the correction is already below
        ``du_tol`` (the step is then done: a fresh solve would not change it).  Should that fail within ``max_iterations``,
        the step is redone by full Newton from the last state (counted in
        :attr:`retries`).  Converged when the largest displacement
        correction is below ``du_tol`` µm; the stresses and internal variables
        kept are those of the last evaluated iterate (that final correction is
        below ``du_tol`` and not re-evaluated: one stress evaluation per step less),
        except on the steps :attr:`audit_every` picks, where the accepted state is
        evaluated and its own residual reported.
        """
        bounds, front, rear = grip_schedule(ea_rate)
        if anchored is not None:
            front, rear = np.maximum(front, anchored), np.maximum(rear, anchored)
        ea_element = np.where(self.is_cell, np.asarray(ea_cell)[np.maximum(self.cell_id, 0)], 0.0)
        u_wave = self.predictor(dt)
        u_cycle = self.cycle_prediction(dt) if self.cycle_predictor else None
        # Newton corrects its start in place: where both predictions are made, both are kept for
        # the choice of the next step's
        u = u_wave if u_cycle is None else (u_cycle if self._prefer_cycle else u_wave).copy()
        try:
            try:
                u, F, P, Cv_new, E, iteration = self._newton(u, ea_element, dt, self.steps >= 1, False)
            except _NotConverged:
                # rare (a sliver near inversion at a long step): full Newton from the last state
                self.retries += 1
                u, F, P, Cv_new, E, iteration = self._newton(self.u.copy(), ea_element, dt, False, True)
        except _NotConverged as error:
            raise StepFailed(f"{error}, also by full Newton from the last state") from None
        except FloatingPointError as error:
            raise StepFailed(f"{error} from the last state") from None
        audited = None
        if self.audit_every and (self.steps + 1) % self.audit_every == 0:
            try:
                F = self.body.deformation_gradient(u)
                P, _, Cv_new, E = self.stresses(u, ea_element, dt, tangent=False, F=F)
            except FloatingPointError as error:
                raise StepFailed(f"{error} at the accepted state") from None
            r = self.body.internal_force(P)
            r[self.pinned] = 0.0
            audited = self.relative_residual(r)
        translation, rotation, u = self._rigid_step(u, bounds, front, rear, dt)
        self._F, self._P, self._rotation = F, P, rotation
        self.u_prev2, self.u_prev, self.u = self.u_prev, self.u, u
        self.Cv_inv = Cv_new
        self._record_ecm(E, dt)
        if self.cycle_predictor:
            if u_cycle is not None:
                self._prefer_cycle = bool(np.abs(u - u_cycle).max() < np.abs(u - u_wave).max())
            self._remember(u, dt)
        self.steps += 1
        return StepInfo(iteration, translation, rotation, audited)

    def relative_residual(self, r: np.ndarray) -> float:
        """The largest nodal force of ``r`` over the cells' modulus times the body's size: the
        measure of :attr:`StepInfo.audited` and of ``residual_tol``."""
        return float(np.abs(r).max()) / self._force_scale

    def predictor(self, dt: float) -> np.ndarray:
        """Newton's start: u_n+1 = a (u_n - u_n-1) + u_n-2 from the last three states.

        a = 3 (quadratic extrapolation) without a period; with a period T,
        a = 1 + 2 cos(2 pi dt / T), exact for a constant plus any sinusoid of
        period T: the state's response to the wave at first order.  Its error
        is then that of the harmonics and the drift, not dt³ u''' of the wave:
        the first Newton correction of the all-rows wave falls from 0.14-0.27
        to 0.03-0.06 µm at 20 steps per cycle (docs/benchmarks.md).
        """
        if self.steps >= 2:
            a = 3.0 if self.period is None else 1.0 + 2.0 * np.cos(2.0 * np.pi * dt / self.period)
            return a * (self.u - self.u_prev) + self.u_prev2
        if self.steps == 1:
            return 2.0 * self.u - self.u_prev
        return self.u.copy()

    def cycle_prediction(self, dt: float) -> np.ndarray | None:
        """u_n+1 = u_n+1-N + (u_n - u_n-N), N = T / dt steps a cycle: exact for any T-periodic state
        plus a linear drift, harmonics included, where :meth:`predictor` is exact for the fundamental
        only; None unless the last N + 1 steps all had this ``dt`` and N is whole.

        At 10 steps per cycle the all-rows wave's first Newton correction is 0.014 µm from it against
        0.25 from the wave's extrapolation, but 0.96 against 0.12 for uncoordinated cells, whose
        periods are their own; so :meth:`step` starts from whichever of the two predicted the last
        step better (docs/benchmarks.md).
        """
        N = int(round(self.period / dt))
        if (N < 2 or abs(N * dt - self.period) > 1e-9 * self.period or len(self._cycle) < N + 1
                or dt != self._cycle_dt):
            return None
        h = self._cycle
        return h[-N] + (h[-1] - h[-N - 1])

    def _remember(self, u: np.ndarray, dt: float) -> None:
        if dt != self._cycle_dt:
            self._cycle, self._cycle_dt = [], dt
        self._cycle = (self._cycle + [u])[-(int(round(self.period / dt)) + 1):]

    def _newton(self, u: np.ndarray, ea_element: np.ndarray, dt: float, predicted: bool, fresh: bool
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, int]:
        """Equilibrium from ``u``: u, F, P, Cv^-1 and E of the last evaluation, and the iterations.

        ``fresh``: a new tangent at every iteration (full Newton) instead of the
        reused factorisation.
        """
        previous = np.inf
        du = None
        size = np.inf
        for iteration in range(1, self.max_iterations + 1):
            F = self.body.deformation_gradient(u)
            try:
                P, _, Cv_new, E = self.stresses(u, ea_element, dt, tangent=False, F=F)
            except FloatingPointError:
                if du is None:
                    if predicted:
                        # the extrapolated start inverted a sliver: start from the last state
                        u, predicted = self.u.copy(), False
                        continue
                    raise
                # The correction inverted a triangle: take back half of it and
                # continue with a fresh tangent (a large jump in ea, e.g. at the start).
                du *= 0.5
                u += du
                previous = np.inf
                self._factorised = False
                continue
            r = self.body.internal_force(P)
            r[self.pinned] = 0.0
            exact = fresh or not self._factorised          # the tangent of this iterate
            if exact:
                self._factorise(self.stresses(u, ea_element, dt, F=F)[1])
            du = self.linear.solve(r)
            size = float(np.abs(du).max())
            if (size > self.refresh_ratio * previous and size >= self.du_tol
                    and iteration < self.max_iterations and not fresh):
                self._factorise(self.stresses(u, ea_element, dt, F=F)[1])
                exact = True
                du = self.linear.solve(r)
                size = float(np.abs(du).max())
            u -= du
            previous = size
            if size < self.du_tol:
                if self.residual_tol is None or self.relative_residual(r) < self.residual_tol:
                    return u, F, P, Cv_new, E, iteration
                # a small correction of a large residual: the tangent is far stiffer than the body is
                # (a reused one after a step that jumped; one of a nearly folded ECM element); on from
                # the corrected state, with its own tangent if this one was reused
                if not exact:
                    self._factorised = False
                previous = np.inf
        raise _NotConverged(f"Newton did not converge in {self.max_iterations} iterations "
                            f"(last correction {size:.3g} µm)")

    def _factorise(self, A: np.ndarray) -> None:
        K = self.body.stiffness(A)
        K.data[self._pin_entries] = 0.0
        K.data[self._pin_diagonal] = 1.0
        self.linear.factorise(K)
        self._factorised = True
        self._K = K           # the tangent in use: a checkpoint keeps it, so a resumed run reuses it too
        self.factorisations += 1

    #: what the next step depends on (the reused tangent aside): :meth:`state`
    _STATE = ("u", "u_prev", "u_prev2", "steps", "factorisations", "retries", "_F", "_P", "_rotation",
              "Cv_inv", "_E_history", "_E_newest", "_gaps", "_cycle", "_cycle_dt", "_prefer_cycle")

    def state(self) -> dict[str, Any]:
        """The body's state after the last step, with the factorised tangent that Newton reuses."""
        out = {name: copy.copy(getattr(self, name)) for name in self._STATE}
        out["tangent"] = self._K.copy() if self._factorised else None
        return out

    def restore(self, state: Mapping[str, Any]) -> None:
        """Continue from :meth:`state`: the same iterates as if the run had never stopped."""
        for name in self._STATE:
            setattr(self, name, copy.copy(state[name]))
        self._ecm_rate_of = None
        self._factorised = state["tangent"] is not None
        if self._factorised:
            self._K = state["tangent"].copy()
            self.linear.factorise(self._K)

    def _rigid_step(self, u: np.ndarray, bounds: np.ndarray, front: np.ndarray, rear: np.ndarray,
                    dt: float) -> tuple[np.ndarray, float, np.ndarray]:
        """Rigid motion making total friction force and torque vanish over the step (Eq. 6).

        Within each part of the step (:func:`grip_schedule`) the gripping caps are fixed and the balance
        is exact whatever path the nodes take; where caps switch inside the step the
        parts are balanced one after another along the quadratic path through the
        last two states and the new one.  (Balancing the whole step with grip shares
        as weights instead leaves an O(dt²) error per switch: -4.9 % per cycle at
        10 steps per cycle when every cell switches mid-step; docs/benchmarks.md.)
        """
        p = self.params
        rho = self._gaps[0] / dt if self.steps >= 1 and bounds.size > 2 else 0.0
        weights = self._grip.weights(p.mu_front * front, p.mu_rear * rear)
        R_total, shift = _balance_parts(self.body.X, self.u, self.u_prev, u, rho, self._grip.nodes, bounds, weights)
        x_end = self.body.X + u.reshape(-1, 2)
        centre = self._node_area @ x_end
        translation = R_total @ centre + shift - centre
        return translation, float(np.arctan2(R_total[1, 0], R_total[0, 0])), _moved(self.body.X, u, R_total, shift)


def bdf_weights(gaps: Sequence[float]) -> np.ndarray:
    """Weights w_j of the BDF derivative at t_n+1, dE/dt = sum_j w_j E_n+1-j (j = 0..k), from the
    k gaps t_n+1 - t_n, t_n - t_n-1, ...: the derivative at t_n+1 of the polynomial through the
    k + 1 states (Lagrange), of order k."""
    x = -np.concatenate([[0.0], np.cumsum(gaps)])
    w = np.empty(x.size)
    w[0] = np.sum(1.0 / (x[0] - x[1:]))
    for j in range(1, x.size):
        others = np.delete(x, j)
        w[j] = np.prod(x[0] - others[1:]) / np.prod(x[j] - others)
    return w


@njit(cache=True)
def _combine(history, rows, coefficients, out):
    """out = sum_j coefficients[j] history[rows[j]] in one pass (numpy's temporaries: 0.3 ms a step
    at h = 1 µm)."""
    h, o = history.reshape(history.shape[0], -1), out.reshape(-1)
    for i in range(o.size):
        v = 0.0
        for j in range(rows.size):
            v += coefficients[j] * h[rows[j], i]
        o[i] = v


@njit(cache=True)
def _rotate(sigma, c, s):
    """sigma <- R sigma R^T in place, R the rotation by (c, s) = (cos, sin) of the superposed rigid
    motion: one compiled pass (numpy's temporaries cost 0.7 ms a step at h = 1 µm)."""
    for e in range(sigma.shape[0]):
        xx, yy, xy = sigma[e, 0, 0], sigma[e, 1, 1], sigma[e, 0, 1]
        sigma[e, 0, 0] = c * c * xx - 2.0 * c * s * xy + s * s * yy
        sigma[e, 1, 1] = s * s * xx + 2.0 * c * s * xy + c * c * yy
        sigma[e, 0, 1] = sigma[e, 1, 0] = c * s * (xx - yy) + (c * c - s * s) * xy


@njit(cache=True)
def _moved(X, u, R, shift):
    """Displacements after the rigid map x -> R x + shift of the positions X + u."""
    out = np.empty_like(u)
    for i in range(X.shape[0]):
        x0, x1 = X[i, 0] + u[2 * i], X[i, 1] + u[2 * i + 1]
        out[2 * i] = R[0, 0] * x0 + R[0, 1] * x1 + shift[0] - X[i, 0]
        out[2 * i + 1] = R[1, 0] * x0 + R[1, 1] * x1 + shift[1] - X[i, 1]
    return out


@njit(cache=True, inline="always")
def _on_path(x_n, A, B, i, d, s):
    """Component d of node i at s on the quadratic path x_n + s A + s² B of :func:`_balance_parts`."""
    return x_n[i, d] + s * A[i, d] + s * s * B[i, d]


@njit(cache=True, parallel=True)
def _balance_parts(X, u_n, u_m, u_e, rho, nodes, bounds, weights):
    """Compose the friction balances of the parts [bounds[k], bounds[k+1]] of the step.

    ``nodes`` move from X + u_n along the quadratic x(s) = x_n + s A + s² B
    through the previous state X + u_m (at s = -rho, rho = dt_n / dt) and the
    new one X + u_e (s = 1); straight (B = 0) when rho = 0.  ``weights[k]``
    are the nodes' friction weights in part k; each part starts where the
    rigid motion of the earlier ones left the body.  Within a part the
    nodes go from y0 to y1 and the rigid map y1 -> R (y1 - c1) + c0 (c: the
    weighted centroids) leaves no net friction force; its torque about c0,
    -sum w (R p) x q with p = y1 - c1 and q = y0 - c0, vanishes for
    tan(theta) = sum w p x q / sum w p . q: the weighted Procrustes rotation, in closed form.
    Cross and dot products do not change under the rigid motion of the earlier parts,
    so every part's angle and centroids are found from the unmoved path, all parts at
    once (each sums its nodes in order: the same bits on any thread count), and only
    their composition runs in sequence.
    """
    n = nodes.size
    x_n, A, B = np.empty((n, 2)), np.empty((n, 2)), np.zeros((n, 2))
    for i in range(n):
        for d in range(2):
            j = 2 * nodes[i] + d
            x_n[i, d] = X[nodes[i], d] + u_n[j]
            A[i, d] = u_e[j] - u_n[j]
            if rho > 0.0:
                B[i, d] = (u_m[j] - u_n[j] + rho * A[i, d]) / (rho * (1.0 + rho))
                A[i, d] -= B[i, d]
    parts = bounds.size - 1
    theta = np.zeros(parts)
    c = np.zeros((parts, 2, 2))          # part, bound (start, end), component: centroids on the unmoved path
    total = np.zeros(parts)
    for k in prange(parts):
        w = weights[k]
        s0, s1 = bounds[k], bounds[k + 1]
        W, a0, a1, b0, b1 = 0.0, 0.0, 0.0, 0.0, 0.0
        for i in range(n):
            if w[i] == 0.0:        # a cap not gripping in this part: no friction, no say
                continue
            W += w[i]
            a0 += w[i] * _on_path(x_n, A, B, i, 0, s0)
            a1 += w[i] * _on_path(x_n, A, B, i, 1, s0)
            b0 += w[i] * _on_path(x_n, A, B, i, 0, s1)
            b1 += w[i] * _on_path(x_n, A, B, i, 1, s1)
        total[k] = W
        if W <= 0.0:
            continue
        c[k, 0, 0], c[k, 0, 1], c[k, 1, 0], c[k, 1, 1] = a0 / W, a1 / W, b0 / W, b1 / W
        cross, dot = 0.0, 0.0
        for i in range(n):
            if w[i] == 0.0:
                continue
            q0 = _on_path(x_n, A, B, i, 0, s0) - c[k, 0, 0]
            q1 = _on_path(x_n, A, B, i, 1, s0) - c[k, 0, 1]
            p0 = _on_path(x_n, A, B, i, 0, s1) - c[k, 1, 0]
            p1 = _on_path(x_n, A, B, i, 1, s1) - c[k, 1, 1]
            cross += w[i] * (p0 * q1 - p1 * q0)
            dot += w[i] * (p0 * q0 + p1 * q1)
        theta[k] = np.arctan2(cross, dot)
    R_total, shift = np.eye(2), np.zeros(2)
    for k in range(parts):
        if total[k] <= 0.0:
            continue
        # the centroids where the earlier parts moved the body: y = R_total x + shift
        y = np.empty((2, 2))
        for j in range(2):
            for d in range(2):
                y[j, d] = R_total[d, 0] * c[k, j, 0] + R_total[d, 1] * c[k, j, 1] + shift[d]
        R = np.array([[np.cos(theta[k]), -np.sin(theta[k])], [np.sin(theta[k]), np.cos(theta[k])]])
        R_total = R @ R_total
        shift = R @ (shift - y[1]) + y[0]
    return R_total, shift


class _GripMap:
    """Lumped (area/3 per vertex) cap areas: node weights of the friction from per-cell grips."""

    def __init__(self, body: P1Body, cell_id: np.ndarray, cap: np.ndarray) -> None:
        on_cap = (cell_id >= 0) & (cap != 0)
        tri = np.flatnonzero(on_cap)
        self.nodes, local = np.unique(body.triangles[tri], return_inverse=True)
        local = local.reshape(-1, 3)
        n_cells = int(cell_id.max()) + 1
        def matrix(which: int) -> sp.csr_matrix:
            keep = cap[tri] == which
            rows = local[keep].ravel()
            cols = np.repeat(cell_id[tri][keep], 3)
            vals = np.repeat(body.area[tri][keep] / 3.0, 3)
            return sp.csr_matrix((vals, (rows, cols)), shape=(self.nodes.size, n_cells))
        self.front, self.rear = matrix(1), matrix(-1)

    def weights(self, front: np.ndarray, rear: np.ndarray) -> np.ndarray:
        """Friction weights (parts, nodes) of :attr:`nodes` for per-cell coefficients (parts, cells) of the two caps."""
        n = self.front.shape[1]
        out = np.zeros((front.shape[0], self.nodes.size))
        for caps, coefficient in ((self.front, front), (self.rear, rear)):
            _add_rows(caps.indptr, caps.indices, caps.data, np.ascontiguousarray(coefficient[:, :n], dtype=float), out)
        return out


@njit(cache=True, parallel=True)
def _add_rows(indptr, indices, data, coefficient, out):
    """out[k] += M @ coefficient[k] for the CSR matrix M (scipy's product, compiled: 0.13 against 0.18 ms
    for 9 parts at h = 1 µm, the same bits)."""
    for k in prange(coefficient.shape[0]):
        for i in range(indptr.size - 1):
            v = 0.0
            for j in range(indptr[i], indptr[i + 1]):
                v += data[j] * coefficient[k, indices[j]]
            out[k, i] += v


def grip_schedule(ea_rate: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cuts of the step and, per part, the cells whose frontal and rear caps grip.

    Returns ``bounds`` (parts + 1 fractions of the step, 0 to 1) and two
    (parts, cells) arrays of 0/1.  One rate per cell: its sign holds for the
    whole step.  Two rows (start, end of the step): the rate is taken linear in
    between and the step is cut where any cell's rate changes sign.
    """
    rate = np.asarray(ea_rate, dtype=float)
    if rate.ndim == 1:
        return np.array([0.0, 1.0]), (rate < 0.0).astype(float)[None], (rate > 0.0).astype(float)[None]
    r0, r1 = rate
    with np.errstate(divide="ignore", invalid="ignore"):
        crossing = np.where(r0 * r1 < 0.0, r0 / (r0 - r1), np.nan)
    bounds = np.concatenate([[0.0], np.unique(crossing[np.isfinite(crossing)]), [1.0]])
    middle = r0 + 0.5 * (bounds[:-1] + bounds[1:])[:, None] * (r1 - r0)
    return bounds, (middle < 0.0).astype(float), (middle > 0.0).astype(float)
