"""The step-size controller (chem/stepping.py) on systems whose answer is known.

A stand-in system with the interface of :class:`ReactionDiffusion` steps the
logistic equation u' = r u (1 - u) by backward Euler (solved exactly, a
quadratic), so every accepted step can be re-checked here against the
controller's stated rule (docstring of chem/stepping.py): the local error
estimate dt / (dt + dt_prev) max |u_new - u_pred| of each accepted step is
within the tolerance, steps that exceed it are redone, the step grows by at
most 2x, the stops are hit exactly and the answer approaches the exact
solution as the tolerance is tightened.
"""

from __future__ import annotations


import numpy as np
import pytest

from llpmodel.chem.solver import LinearSolveFailed
from llpmodel.chem.stepping import StepControl, Stepper, integrate

R = np.array([0.5, 2.0])     # two growth rates (1/s): the fast one sets the steps


def exact(t: float, u0: np.ndarray) -> np.ndarray:
    return u0 / (u0 + (1 - u0) * np.exp(-R * t))


class Logistic:
    """u' = r u (1 - u), backward Euler: dt r u_new² + (1 - dt r) u_new - u = 0."""

    def __init__(self, u0: np.ndarray, fail_above: float = np.inf, explicit: bool = False,
                 max_calls: int = 100_000) -> None:
        self.u = np.array(u0, dtype=float)
        self.calls: list[float] = []
        self.fail_above = fail_above
        self.explicit = explicit
        self.max_calls = max_calls

    def step(self, dt: float) -> float:
        self.calls.append(dt)
        if len(self.calls) > self.max_calls:       # a controller that retries forever fails, not hangs
            raise RuntimeError(f"{len(self.calls)} step attempts")
        if dt > self.fail_above:
            raise LinearSolveFailed("too long a step for this stand-in")
        u = self.u
        if self.explicit:       # forward Euler overshoots 1 for r dt > 1
            self.u = u + dt * R * u * (1 - u)
        else:
            b = 1 - dt * R
            self.u = (-b + np.sqrt(b * b + 4 * dt * R * u)) / (2 * dt * R)
        return max(float(-self.u.min()), float(self.u.max() - 1.0), 0.0)

    def state(self) -> dict[str, np.ndarray]:
        return {"u": self.u.copy()}

    def set_state(self, state: dict[str, np.ndarray]) -> None:
        self.u = np.array(state["u"], dtype=float)


def run(control: StepControl, u0=(1e-3, 1e-3), t_end: float = 12.0, stops=(), **kw):
    system = Logistic(np.array(u0), **kw)
    times, states = [0.0], [system.state()["u"]]
    stats = integrate(system, 0.0, t_end, control, stops=stops,
                      on_step=lambda t, s: (times.append(t), states.append(s.state()["u"])))
    return system, stats, np.array(times), np.array(states)


def error_estimates(times: np.ndarray, states: np.ndarray) -> np.ndarray:
    """The controller's estimate for every accepted step after the first, recomputed."""
    dt = np.diff(times)
    out = []
    for n in range(1, dt.size):
        predicted = states[n] + dt[n] * (states[n] - states[n - 1]) / dt[n - 1]
        out.append(dt[n] / (dt[n] + dt[n - 1]) * np.abs(states[n + 1] - predicted).max())
    return np.array(out)


@pytest.mark.parametrize("tolerance", [1e-2, 1e-3, 1e-4])
def test_every_accepted_step_is_within_the_tolerance_and_larger_errors_are_redone(tolerance: float) -> None:
    control = StepControl(dt_initial=0.01, dt_max=5.0, tolerance=tolerance)
    system, stats, times, states = run(control)
    est = error_estimates(times, states)
    assert est.max() <= tolerance * (1 + 1e-9)
    assert stats.max_error == pytest.approx(est.max(), rel=1e-9)
    # the growth phase of the logistic forces rejections: some tried steps were not kept
    assert stats.rejected >= 1
    assert len(system.calls) == stats.accepted + stats.rejected + stats.bound_rejections
    # the controller is not wastefully cautious: typical accepted errors are near the tolerance
    assert np.median(est) > 0.2 * tolerance


def test_steps_grow_by_at_most_twice_and_land_on_every_stop() -> None:
    stops = (0.37, 2.0, 5.5)
    _, stats, times, _ = run(StepControl(dt_initial=0.01, dt_max=5.0, tolerance=1e-3), stops=stops)
    for s in stops:
        assert np.any(times == s)
    assert times[-1] == 12.0
    dt = np.diff(times)
    cut = np.isin(times[1:-1], stops)          # a step cut short to land on a stop
    growth = dt[1:][~cut] / dt[:-1][~cut]
    assert growth.max() <= 2.0 + 1e-12
    assert stats.dt_largest == pytest.approx(dt.max()) and stats.dt_smallest == pytest.approx(dt.min())
    assert dt.max() <= 5.0 + 1e-12


def test_the_answer_converges_to_the_exact_solution_as_the_tolerance_tightens() -> None:
    """First order in time with a per-step error of O(dt²) held at the tolerance:
    dt ~ tol^(1/2), so the global error and the step count both scale as tol^(1/2)."""
    u0 = np.array([1e-3, 1e-3])
    tols = np.array([1e-3, 1e-4, 1e-5])
    errors, steps = [], []
    for tol in tols:
        system, stats, _, _ = run(StepControl(dt_initial=0.01, dt_max=5.0, tolerance=tol))
        errors.append(np.abs(system.u - exact(12.0, u0)).max())
        steps.append(stats.accepted)
    error_order = np.polyfit(np.log(tols), np.log(errors), 1)[0]
    step_order = np.polyfit(np.log(tols), np.log(steps), 1)[0]
    assert 0.4 < error_order < 0.6, errors        # measured 0.49
    assert -0.6 < step_order < -0.4, steps        # measured -0.48
    assert errors[-1] < 0.01


def test_a_step_that_leaves_the_unit_interval_is_halved_not_kept() -> None:
    """Forward Euler of the logistic overshoots 1 when r dt > 1: such steps are redone shorter."""
    control = StepControl(dt_initial=0.01, dt_max=5.0, tolerance=0.5, bound_tolerance=1e-8)
    system, stats, times, states = run(control, u0=(0.3, 0.3), explicit=True)
    assert stats.bound_rejections >= 1
    assert states.max() <= 1.0 and stats.max_excursion <= 1e-8
    rejected = [dt for dt in system.calls if dt * R.max() > 1.0 + 1e-9]
    assert rejected, "the test must provoke overshooting steps"


def test_at_dt_min_an_overshooting_step_is_clipped_and_kept() -> None:
    """Halving stops at dt_min: there the step is kept, clipped to [0, 1], and its excursion recorded."""
    control = StepControl(dt_initial=1.0, dt_min=1.0, dt_max=1.0, tolerance=10.0)
    system, stats, times, states = run(control, u0=(0.6, 0.6), t_end=4.0, explicit=True, max_calls=50)
    # forward Euler from 0.6 with r dt = 2: 0.6 + 2 * 0.6 * 0.4 = 1.08, clipped to 1 (a fixed point)
    assert stats.bound_rejections == 0 and stats.accepted == 4 and len(system.calls) == 4
    assert stats.max_excursion == pytest.approx(0.08, abs=1e-12)
    assert np.array_equal(times, [0.0, 1.0, 2.0, 3.0, 4.0])
    assert states[1, 1] == 1.0 and states[1, 0] == pytest.approx(0.6 + 0.5 * 0.6 * 0.4)


def test_a_failed_linear_solve_shortens_the_step() -> None:
    control = StepControl(dt_initial=0.5, dt_max=5.0, tolerance=1e-1)
    system, stats, times, _ = run(control, fail_above=0.8)
    assert np.diff(times).max() <= 0.8
    assert any(dt > 0.8 for dt in system.calls)
    assert times[-1] == 12.0
    # at dt_min a failing solve is not hidden
    with pytest.raises(LinearSolveFailed):
        run(StepControl(dt_initial=0.5, dt_min=0.5, dt_max=5.0), fail_above=0.1)


def test_default_control_and_its_validation() -> None:
    """The class's own defaults (case files set theirs on load: 1 s, 10 min, 1e-3; docs/numerics.md)."""
    import dataclasses

    c = StepControl()
    assert (c.dt_initial, c.dt_max, c.dt_min, c.tolerance, c.safety, c.bound_tolerance) == (
        1.0, 600.0, 1e-6, 1e-4, 0.9, 1e-8)
    with pytest.raises(dataclasses.FrozenInstanceError):
        c.tolerance = 1.0  # type: ignore[misc]
    for bad in (dict(tolerance=0.0), dict(dt_min=2.0), dict(dt_initial=700.0), dict(safety=float("nan"))):
        with pytest.raises(ValueError):
            StepControl(**bad)
    # the bounds are inclusive: a fixed step (dt_min = dt_initial = dt_max) is a valid control
    fixed = StepControl(dt_initial=600.0, dt_max=600.0, dt_min=600.0)
    assert fixed.dt_min == fixed.dt_initial == fixed.dt_max == 600.0


def test_the_resumable_stepper_takes_the_same_steps_as_one_integrate_with_stops() -> None:
    """Advancing target by target (a coupled run's synchronisation points) changes nothing."""
    control = StepControl(dt_initial=0.01, dt_max=5.0, tolerance=1e-3)
    stops = [0.7, 2.0, 2.05, 6.0, 9.5]
    one, stats_one, times_one, states_one = run(control, stops=stops)
    system = Logistic(np.array((1e-3, 1e-3)))
    times = [0.0]
    stepper = Stepper(system, 0.0, control, on_step=lambda t, s: times.append(t))
    for target in [*stops, 12.0]:
        stepper.advance_to(target)
        assert stepper.t == pytest.approx(target, abs=1e-12)
    assert np.array_equal(np.array(times), times_one)
    assert np.array_equal(system.u, one.u)
    assert (stepper.stats.accepted, stepper.stats.rejected) == (stats_one.accepted, stats_one.rejected)


def test_many_stops_do_not_inflate_the_proposed_step() -> None:
    """A coupled run stops the chemistry every 60 s: steps cut to each stop must not keep
    doubling the untested proposal (1,200 cuts would overflow it; RuntimeWarnings are errors here)."""
    control = StepControl(dt_initial=0.001, dt_max=5.0, tolerance=1e-3)
    system = Logistic(np.array((1e-3, 1e-3)))
    stepper = Stepper(system, 0.0, control)
    for k in range(1, 1201):
        stepper.advance_to(0.01 * k)
        assert stepper.dt <= control.dt_max
    assert np.allclose(system.u, exact(12.0, np.array((1e-3, 1e-3))), atol=0.02)


def test_the_stepper_resumes_from_its_state_with_the_same_steps(tmp_path) -> None:
    """The controller's state, written to a checkpoint file and read back, continues on another system
    holding the same fields with exactly the steps, fields and counts of the uninterrupted run."""
    from llpmodel.coupling.run.checkpoint import FORMAT, load, write

    control = StepControl(dt_initial=0.01, dt_max=5.0, tolerance=1e-3)
    whole, times = Logistic(np.array((1e-3, 1e-3))), []
    stepper = Stepper(whole, 0.0, control, on_step=lambda t, s: times.append(t))
    for target in (2.0, 12.0):
        stepper.advance_to(target)
    first = Logistic(np.array((1e-3, 1e-3)))
    early = Stepper(first, 0.0, control)
    early.advance_to(2.0)
    path = tmp_path / "stepper.checkpoint"
    write(path, {"format": FORMAT, "key": "k", "case": "stepper", "step": 0, "t_s": 2.0,
                 "parts": {"stepper": early.state()}})
    saved, fields = load(path, "k")["parts"]["stepper"], first.state()
    second, later = Logistic(np.array((0.5, 0.5))), []
    second.set_state(fields)
    resumed = Stepper(second, 0.0, control, on_step=lambda t, s: later.append(t))
    resumed.restore(saved)
    resumed.advance_to(12.0)
    assert later == [t for t in times if t > 2.0]
    assert np.array_equal(second.u, whole.u) and resumed.stats == stepper.stats


class Scripted:
    """A one-value system whose k-th step attempt lands on ``values[k]`` (0 after the script)
    and reports ``excursions[k]``: the controller's error estimates are then known by hand."""

    def __init__(self, values=(), excursions=()) -> None:
        self.values, self.excursions = list(values), list(excursions)
        self.u = np.zeros(1)
        self.calls: list[float] = []

    def step(self, dt: float) -> float:
        k = len(self.calls)
        self.calls.append(dt)
        if k > 50:
            raise RuntimeError(f"{k} step attempts")
        self.u = np.array([self.values[k] if k < len(self.values) else 0.0])
        return self.excursions[k] if k < len(self.excursions) else 0.0

    def state(self) -> dict[str, np.ndarray]:
        return {"u": self.u.copy()}

    def set_state(self, state: dict[str, np.ndarray]) -> None:
        self.u = np.array(state["u"], dtype=float)


def test_every_bound_rejection_is_counted_and_halves_the_step() -> None:
    system = Scripted(excursions=[1.0, 1.0])
    stepper = Stepper(system, 0.0, StepControl(dt_initial=1.0, dt_max=1.0, dt_min=0.01))
    stepper.advance_to(1.0)
    assert stepper.stats.bound_rejections == 2 and system.calls[:3] == [1.0, 0.5, 0.25]


def test_a_rejected_step_is_retried_at_the_safety_scaled_ratio() -> None:
    """Two zero steps of 1 s, then an attempt landing on 0.008: the predictor says 0, so the
    estimate is 1 / (1 + 1) * 0.008 = 4 x the tolerance and the retry is
    1 s * 0.9 * sqrt(1 / 4) = 0.45 s (never less than 0.2 of the step)."""
    system = Scripted(values=[0.0, 0.0, 0.008])
    stepper = Stepper(system, 0.0, StepControl(dt_initial=1.0, dt_max=1.0, tolerance=1e-3))
    stepper.advance_to(3.0)
    assert stepper.stats.rejected == 1 and system.calls[:4] == [1.0, 1.0, 1.0, pytest.approx(0.45)]


def test_an_accepted_step_near_the_tolerance_shrinks_the_next() -> None:
    """An accepted estimate of 0.9 x the tolerance: the next step is 0.9 * sqrt(1 / 0.9) = 0.949 of it."""
    system = Scripted(values=[0.0, 0.0, 0.0018])
    stepper = Stepper(system, 0.0, StepControl(dt_initial=1.0, dt_max=1.0, tolerance=1e-3))
    stepper.advance_to(3.0)
    assert stepper.stats.rejected == 0 and stepper.dt == pytest.approx(0.9 * np.sqrt(1 / 0.9))


def test_a_step_cut_to_a_target_may_still_grow_the_next() -> None:
    """A 0.7-s step cut from a 1-s proposal with no error: the next proposal is 2 x 0.7 = 1.4 s."""
    stepper = Stepper(Scripted(), 0.0, StepControl(dt_initial=1.0, dt_max=10.0))
    stepper.advance_to(0.7)
    assert stepper.dt == pytest.approx(1.4)


def test_at_dt_min_a_step_over_the_tolerance_is_kept() -> None:
    """Where the step cannot shrink, an estimate over the tolerance is accepted, not retried
    forever, and the next proposal does not fall below dt_min either (it did: 0.0025 s here)."""
    system = Scripted(values=[0.0, 0.0, 0.5, 0.0])
    stepper = Stepper(system, 0.0, StepControl(dt_initial=1.0, dt_min=1.0, dt_max=1.0, tolerance=1e-3))
    stepper.advance_to(4.0)
    assert stepper.stats.rejected == 0 and stepper.stats.accepted == 4 and len(system.calls) == 4
    # estimates 1/2 |0.5 - 0| = 0.25 at the third step, 1/2 |0 - (0.5 + 0.5)| = 0.5 at the fourth
    assert stepper.stats.max_error == pytest.approx(0.5) and stepper.stats.dt_smallest == 1.0
