"""Error-controlled time stepping for :class:`llpmodel.chem.solver.ReactionDiffusion`.

The local error of a backward-Euler step is estimated for free from the
distance between the new solution and the linear extrapolation of the two
previous ones (the predictor):

    LTE ≈ dt / (dt + dt_prev) · max |u_new - u_pred|,
    u_pred = u_n + dt (u_n - u_prev) / dt_prev,

maximum over cells and species (all species are dimensionless in [0, 1], so
the tolerance is absolute).  A step whose estimate exceeds the tolerance is
redone with a smaller step; the next step is scaled by sqrt(tol / LTE) (the
local error of a first-order method is O(dt²)).  A step after which any
species lies outside [0, 1] by more than ``bound_tolerance`` is redone with
half the step; what remains (linear-solver rounding) is clipped and its
size reported.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from llpmodel.chem.solver import LinearSolveFailed, ReactionDiffusion


@dataclass(frozen=True)
class StepControl:
    """Step-size control; times in seconds."""

    dt_initial: float = 1.0
    dt_max: float = 600.0
    dt_min: float = 1e-6
    tolerance: float = 1e-4
    safety: float = 0.9
    bound_tolerance: float = 1e-8

    def __post_init__(self) -> None:
        for name in ("dt_initial", "dt_max", "dt_min", "tolerance", "safety", "bound_tolerance"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and np.isfinite(v) and v > 0):
                raise ValueError(f"step control {name} must be a positive number, got {v!r}")
        if self.dt_min > self.dt_initial or self.dt_initial > self.dt_max:
            raise ValueError("step control needs dt_min <= dt_initial <= dt_max")


@dataclass
class StepStats:
    accepted: int = 0
    rejected: int = 0
    max_error: float = 0.0
    dt_smallest: float = np.inf
    dt_largest: float = 0.0
    bound_rejections: int = 0
    max_excursion: float = 0.0


def integrate(system: ReactionDiffusion, t_start: float, t_end: float,
              control: StepControl, stops: Iterable[float] = (),
              on_step: Callable[[float, ReactionDiffusion], None] | None = None) -> StepStats:
    """Advance ``system`` from ``t_start`` to ``t_end`` (s), landing exactly on each stop.

    ``on_step(t, system)`` is called after every accepted step.
    """
    stepper = Stepper(system, t_start, control, on_step)
    for target in sorted({float(s) for s in stops if t_start < s < t_end} | {float(t_end)}):
        stepper.advance_to(target)
    return stepper.stats


class Stepper:
    """The controller of :func:`integrate`, resumable: :meth:`advance_to` one target after another.

    The step size and the predictor's history carry over from one target to
    the next, so a caller that needs the solution at many times (a coupled
    run's synchronisation points) gets the same error control as one long
    :func:`integrate`; only the steps are cut to land on each target.
    """

    def __init__(self, system: ReactionDiffusion, t_start: float, control: StepControl,
                 on_step: Callable[[float, ReactionDiffusion], None] | None = None) -> None:
        self.system = system
        self.control = control
        self.on_step = on_step
        self.stats = StepStats()
        self.t = float(t_start)
        self.dt = control.dt_initial
        self._previous: dict[str, np.ndarray] | None = None
        self._dt_previous = 0.0
        self._current = system.state()

    def state(self) -> dict[str, Any]:
        """What the next steps depend on besides the system's fields (for a checkpoint)."""
        return {"t": self.t, "dt": self.dt, "previous": self._previous, "current": self._current,
                "dt_previous": self._dt_previous, "stats": dataclasses.asdict(self.stats)}

    def restore(self, state: Mapping[str, Any]) -> None:
        """Continue from :meth:`state`; the system must hold the fields it had then."""
        self.t, self.dt, self._dt_previous = state["t"], state["dt"], state["dt_previous"]
        self._previous, self._current = state["previous"], state["current"]
        self.stats = StepStats(**state["stats"])

    def advance_to(self, target: float) -> None:
        """Take accepted steps until ``t`` equals ``target`` (s)."""
        control, system, stats = self.control, self.system, self.stats
        t, dt = self.t, self.dt
        previous, current, dt_previous = self._previous, self._current, self._dt_previous
        while t < target - 1e-9 * max(1.0, abs(target)):
            step = min(dt, control.dt_max, target - t)
            try:
                excursion = system.step(step)
            except LinearSolveFailed:
                if step <= control.dt_min:
                    raise
                excursion = np.inf
            if excursion > control.bound_tolerance and step > control.dt_min:
                stats.bound_rejections += 1
                system.set_state(current)
                dt = max(control.dt_min, 0.5 * step)
                continue
            if excursion > 0.0:
                stats.max_excursion = max(stats.max_excursion, excursion)
                system.set_state({k: np.clip(v, 0.0, 1.0) for k, v in system.state().items()})
            new = system.state()
            if previous is None:
                error = 0.0
            else:
                slope = step / dt_previous
                error = step / (step + dt_previous) * max(
                    float(np.abs(new[k] - current[k] - slope * (current[k] - previous[k])).max())
                    for k in new)
            if error > control.tolerance and step > control.dt_min:
                stats.rejected += 1
                system.set_state(current)
                dt = max(control.dt_min, step * max(0.2, control.safety * np.sqrt(control.tolerance / error)))
                continue
            t += step
            stats.accepted += 1
            stats.max_error = max(stats.max_error, error)
            stats.dt_smallest = min(stats.dt_smallest, step)
            stats.dt_largest = max(stats.dt_largest, step)
            previous, current, dt_previous = current, new, step
            growth = 2.0 if error == 0.0 else min(2.0, control.safety * np.sqrt(control.tolerance / error))
            # A step cut short to land on a target must not shrink the next one, nor
            # grow the proposal it did not test (repeated cuts would inflate it without bound).
            dt = min(control.dt_max, max(control.dt_min, max(dt, step * growth) if step < dt else step * growth))
            self.t, self.dt = t, dt
            self._previous, self._current, self._dt_previous = previous, current, dt_previous
            if self.on_step is not None:
                self.on_step(t, system)
        self.t, self.dt = t, dt
