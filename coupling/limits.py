"""The largest run the loaders accept, checked before anything is built or written.

A run keeps its series (one entry per mechanics step, or per chemistry step and
output time) and its snapshots' frames in memory until it ends. A run too long
for them used to start and die part-way (``llp run --hours 1e9`` allocated
44.7 GiB and ended in a traceback, leaving an empty ``--out``); it is now one
line naming the size, the count and the limit. The limits are settings, read
from the environment at each check:

- ``LLP_MAX_STEPS`` (default 10,000,000): mechanics steps of a ``llp mech`` or
  ``llp run`` (a year at 10 steps per 60-s cycle is 5.3 million), and for
  ``llp chem`` the fewest steps its ``dt_max`` allows plus its output times.
  Measured with tracemalloc on the summary's four per-step series: 137 B a
  step held in lists, 551 B a step at the peak of writing them as JSON, so
  about 5.5 GB at the default.
- ``LLP_MAX_SNAPSHOTS`` (default 1,000): field snapshots of a ``llp mech`` or
  ``llp run``, each held until the run ends as a frame for the figures and a
  record for the XDMF: about 3.5 MB at h = 1 µm (28,064 triangles: positions,
  stresses, principal directions and the four species), 3.5 GB at the default.
"""

from __future__ import annotations

import os

#: the settings and their defaults
LIMITS = {"LLP_MAX_STEPS": 10_000_000, "LLP_MAX_SNAPSHOTS": 1_000}


def excess(count: float, noun: str, setting: str) -> str | None:
    """Why ``count`` ``noun`` cannot run (past the limit ``setting``, or the setting is not a
    number), for the caller's one-line error naming its file and key; None when they can."""
    raw = os.environ.get(setting)
    most = LIMITS[setting] if raw is None else int(raw) if raw.strip().isdigit() else 0
    if most < 1:
        return f"${setting} = {raw!r}: must be a whole number >= 1 (default {LIMITS[setting]:,})"
    if count <= most:
        return None
    return (f"{count:.3g} {noun}, past the limit of {most:,} ({setting}: the series of a longer run "
            "may not fit in memory; set it higher to run this)")
