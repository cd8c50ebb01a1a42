"""Global sensitivity: Sobol' first-order and total indices (SALib), with bootstrap confidence intervals.

The indices are those of a function of the unit cube, evaluated on Saltelli's
design (Saltelli 2002; Jansen's total-effect estimator as SALib implements it).
Categorical coordinates are uniform on [0, 1) and read as levels by the function,
so each level carries equal probability.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from SALib.analyze import sobol as sobol_analyze
from SALib.sample import sobol as sobol_sample


@dataclass(frozen=True)
class Indices:
    """Per input: first-order S1 and total ST, each with the half-width of its 95 % interval."""

    names: tuple[str, ...]
    first: np.ndarray
    first_conf: np.ndarray
    total: np.ndarray
    total_conf: np.ndarray


def sobol_indices(f: Callable[[np.ndarray], dict[str, np.ndarray]], names: tuple[str, ...], m: int = 12,
                  seed: int = 0, resamples: int = 200) -> dict[str, Indices]:
    """The indices of every output of ``f`` (points of [0, 1]^d -> named outputs), from 2**m base
    samples (2**m (d + 2) evaluations)."""
    problem = {"num_vars": len(names), "names": list(names), "bounds": [[0.0, 1.0]] * len(names)}
    x = sobol_sample.sample(problem, 2 ** m, calc_second_order=False, seed=seed)
    out = {}
    for name, y in f(x).items():
        if np.ptp(y) == 0:          # a constant output: no variance to apportion
            nan = np.full(len(names), np.nan)
            out[name] = Indices(tuple(names), nan, nan, nan, nan)
            continue
        si = sobol_analyze.analyze(problem, np.asarray(y, dtype=float), calc_second_order=False,
                                   num_resamples=resamples, conf_level=0.95, seed=seed)
        out[name] = Indices(tuple(names), np.asarray(si["S1"]), np.asarray(si["S1_conf"]),
                            np.asarray(si["ST"]), np.asarray(si["ST_conf"]))
    return out
