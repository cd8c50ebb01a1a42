"""How cxcr4b scales each cell's active strain (Eq. 31; ledger A5).

Eq. 31 prints ea = c4 alpha sin(...) for the coordinated and the
uncoordinated law alike, with c4 the cxcr4b field.  Which c4 multiplies a
cell's strain is not said beyond that; the readings, each a function of the
per-cell area means of c4:

- ``per_cell``: each cell its own mean c4 (Eq. 31 as printed; the default);
- ``llp_mean``: every cell the area mean of c4 over all cells;
- ``front_mean``: every cell the area mean of c4 over the front cells;
- ``none``: c4 = 1 (the mechanics alone, as ``llp mech``).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

C4Reading = Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]


def per_cell(c4: np.ndarray, areas: np.ndarray, front: np.ndarray) -> np.ndarray:
    return np.asarray(c4, dtype=float)


def llp_mean(c4: np.ndarray, areas: np.ndarray, front: np.ndarray) -> np.ndarray:
    return np.full(len(c4), float(np.dot(c4, areas) / areas.sum()))


def front_mean(c4: np.ndarray, areas: np.ndarray, front: np.ndarray) -> np.ndarray:
    return np.full(len(c4), float(np.dot(c4[front], areas[front]) / areas[front].sum()))


def none(c4: np.ndarray, areas: np.ndarray, front: np.ndarray) -> np.ndarray:
    return np.ones(len(c4))


C4_READINGS: dict[str, C4Reading] = {"per_cell": per_cell, "llp_mean": llp_mean,
                                     "front_mean": front_mean, "none": none}
