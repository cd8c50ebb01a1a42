"""How the cells read SDF-1 (ledger D5): each cell's signal s = c4 S, its c4 times its mean S.

Registered by name like the c4 readings (coupling/llp/c4reading.py):

- ``strain``: s scales the active strain of Eq. 31 in place of c4 (the
  case's c4 reading, ledger A5, then applies to s);
- ``leaders``: the cells whose s reaches the threshold are the ones the wave
  coordinates, and the wave starts at the row of highest s (latched when the
  wave starts, as polarity is, ledger P3); c4 keeps scaling the strain;
- ``strain_and_leaders``: both (the default: Cxcr4b signalling both drives the
  front cells' motility and marks them as the leaders, Dona et al. 2013;
  Venkiteswaran et al. 2013).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SDF1Reading:
    #: s in place of c4 in Eq. 31
    strain: bool
    #: the cells at or past the threshold coordinate; the wave starts at the row of highest s
    leaders: bool


SDF1_READINGS: dict[str, SDF1Reading] = {"strain": SDF1Reading(True, False), "leaders": SDF1Reading(False, True),
                                         "strain_and_leaders": SDF1Reading(True, True)}


def lead_row(s: np.ndarray, rows: np.ndarray, areas: np.ndarray) -> int:
    """The row (1-based) whose cells' area-mean signal is highest (the bow-most of equal ones)."""
    n = int(rows.max())
    total = np.bincount(rows - 1, weights=areas * s, minlength=n)
    mean = total / np.bincount(rows - 1, weights=areas, minlength=n)
    return int(n - np.argmax(mean[::-1]))
