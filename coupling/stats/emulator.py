"""Gaussian-process emulators of one output each (scikit-learn), and their validation on held-out runs.

An emulator is a constant mean plus a Gaussian process: a squared-exponential
kernel with one length per feature and a white-noise term, whose variance is
the scatter of the runs about a smooth mean (the uncoordinated cells' seeds,
and structure too fine for the runs).  No regression on the inputs: a linear
mean fitted to a first wave's few runs carried no uncertainty of its own, and
its emulators ruled out 15-40 % of the known region of the analytic test
problem (tests/test_stats.py) that the constant mean keeps whole.
:meth:`Emulator.predict` gives the mean and the variance of the emulator's
uncertainty about the simulator's mean output, the white-noise term left out:
the scatter enters the implausibility once, as the larger of the fitted noise
and the simulator's measured seed variance (coupling/stats/history.py).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from sklearn.exceptions import ConvergenceWarning
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel

from llpmodel.coupling.stats.design import Space

#: restarts of the likelihood's optimiser from random lengths (seeded): its optimum is not unique
RESTARTS = 4


@dataclass
class Emulator:
    space: Space
    mean: float
    gp: GaussianProcessRegressor
    n: int

    @classmethod
    def fit(cls, space: Space, u: np.ndarray, y: np.ndarray, seed: int = 0, restarts: int | None = None) -> Emulator:
        """Fit to the runs at ``u`` (unit coordinates) with outputs ``y``; points where y is NaN (failed
        runs) are left out."""
        import warnings

        ok = np.isfinite(y)
        u, y = u[ok], y[ok]
        if len(y) < 3:
            raise ValueError(f"{len(y)} finite outputs: too few to fit an emulator")
        mean = float(np.mean(y))
        resid = y - mean
        scale = float(np.var(resid)) or 1.0
        p = space.features(u).shape[1]
        kernel = (ConstantKernel(scale, (1e-4 * scale, 1e2 * scale)) * RBF(np.full(p, 0.5), (0.05, 100.0))
                  + WhiteKernel(1e-2 * scale, (1e-8 * scale, scale)))
        gp = GaussianProcessRegressor(kernel, n_restarts_optimizer=RESTARTS if restarts is None else restarts,
                                      random_state=seed,
                                      normalize_y=False)
        with warnings.catch_warnings():
            # a length at its bound is an input the output does not depend on: a finding, not a fault
            warnings.simplefilter("ignore", ConvergenceWarning)
            gp.fit(space.features(u), resid)
        return cls(space, mean, gp, len(y))

    @property
    def noise(self) -> float:
        """The fitted white-noise variance: the simulator's scatter as the runs show it."""
        return float(self.gp.kernel_.k2.noise_level)

    def predict(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Mean and variance of the simulator's mean output at ``u`` (the white noise excluded)."""
        mean, sd = self.gp.predict(self.space.features(u), return_std=True)
        var = np.maximum(sd ** 2 - self.noise, 1e-12 * max(self.noise, 1e-300))
        return self.mean + mean, var


@dataclass(frozen=True)
class Validation:
    """An emulator fitted without some runs, against them: standardised errors
    (y - mean) / sd with sd including the fitted noise, and the share within the 95 % interval."""

    n_train: int
    n_test: int
    errors: np.ndarray

    @property
    def coverage(self) -> float:
        return float(np.mean(np.abs(self.errors) <= 1.96)) if self.errors.size else float("nan")

    @property
    def largest(self) -> float:
        return float(np.max(np.abs(self.errors))) if self.errors.size else float("nan")


def validate(space: Space, u: np.ndarray, y: np.ndarray, test: np.ndarray, seed: int = 0) -> Validation:
    """Fit on the runs not in ``test`` (a boolean mask) and score the prediction of those in it."""
    em = Emulator.fit(space, u[~test], y[~test], seed)
    ok = test & np.isfinite(y)
    mean, var = em.predict(u[ok])
    errors = (y[ok] - mean) / np.sqrt(var + em.noise)
    return Validation(em.n, int(ok.sum()), errors)
