"""Space-filling designs on the unit cube (scipy.stats.qmc), and the cube's categorical coordinates."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.stats import qmc


@dataclass(frozen=True)
class Space:
    """The unit cube of a design: per coordinate its number of levels (0: continuous)."""

    names: tuple[str, ...]
    levels: tuple[int, ...]

    @property
    def d(self) -> int:
        return len(self.names)

    def level(self, u: np.ndarray, i: int) -> np.ndarray:
        """Coordinate ``i`` of points ``u`` read as a level index, 0 .. k - 1."""
        k = self.levels[i]
        return np.minimum((u[:, i] * k).astype(int), k - 1)

    def snapped(self, u: np.ndarray) -> np.ndarray:
        """``u`` with every categorical coordinate moved to the middle of its level's interval, so
        two points with the same levels are the same runs."""
        u = np.array(u, dtype=float, copy=True)
        for i, k in enumerate(self.levels):
            if k:
                u[:, i] = (self.level(u, i) + 0.5) / k
        return u

    def features(self, u: np.ndarray) -> np.ndarray:
        """The emulators' inputs: continuous coordinates as they are, each categorical one one-hot."""
        cols = []
        for i, k in enumerate(self.levels):
            if k:
                cols.append(np.eye(k)[self.level(u, i)])
            else:
                cols.append(u[:, i:i + 1])
        return np.hstack(cols) if cols else np.empty((len(u), 0))


def latin_hypercube(space: Space, n: int, seed: int) -> np.ndarray:
    """``n`` points of an optimised Latin hypercube (centred discrepancy), categorical levels snapped;
    the same points for the same ``seed``."""
    sampler = qmc.LatinHypercube(d=space.d, optimization="random-cd", rng=np.random.default_rng(seed))
    return space.snapped(sampler.random(n))


def cube_sample(space: Space, m: int, seed: int) -> np.ndarray:
    """``2**m`` points of a scrambled Sobol' sequence: where fractions of the cube are estimated."""
    return qmc.Sobol(d=space.d, scramble=True, rng=np.random.default_rng(seed)).random_base2(m)


def maximin(pool: np.ndarray, n: int, first: int = 0) -> np.ndarray:
    """Indices of ``n`` points of ``pool`` chosen greedily, each the farthest from those already
    chosen, starting at ``pool[first]``: a space-filling subset of a region given by its points."""
    if n >= len(pool):
        return np.arange(len(pool))
    chosen = [first]
    dist = np.linalg.norm(pool - pool[first], axis=1)
    for _ in range(n - 1):
        k = int(np.argmax(dist))
        chosen.append(k)
        dist = np.minimum(dist, np.linalg.norm(pool - pool[k], axis=1))
    return np.array(chosen)
