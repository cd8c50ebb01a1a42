"""The largest run and the largest file the loaders accept, checked before anything is built or written.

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
- ``LLP_MAX_TRIANGLES`` (default 1,000,000): the largest mesh made, in estimated
  triangles (:func:`llpmodel.coupling.llp.mesh.check_mesh_size`).
- ``LLP_MAX_CASE_BYTES`` (default 1,000,000): the largest case, sweep or
  calibration file read (:func:`llpmodel.coupling.cases.case.read_toml`), in
  bytes; the largest shipped is a few kB. A case file that was a link to
  /dev/zero used to end in MemoryError, and a 44-MB file of 3.5 million keys was
  parsed whole before it was refused.
- ``LLP_MAX_DESIGN_POINTS`` (default 1,000): the design points of a calibration
  (``llp calibrate``) over all its waves, checked on loading its file and
  for ``--waves``.  Each point is a run of every experiment (7 in the shipped
  file: 7,000 screening runs at the default), and each wave's emulators are
  Gaussian processes fitted to every run so far, whose likelihood's gradient
  holds n² floats per kernel parameter: 120 MB at 1,000 points for the shipped
  file's 15 parameters, 12 GB at 10,000.  A design of 10⁹ points used to be
  drawn in compiled code that neither ended nor heeded Ctrl-C.
- ``LLP_SCHEDULER_TIMEOUT`` (default 10): the seconds a study's ``--scheduler``
  has to answer as a dask scheduler (:func:`llpmodel.coupling.studies.sweep.scheduler_client`)
  before it is refused; a server that accepted and stayed silent hung the
  command for ever.

Each is a whole number >= 1, written as digits or in exponent form ("5e6").
"""

from __future__ import annotations

import math
import os

#: the settings and their defaults; the triangles' is about 10x the h = 0.5 µm mesh (94,480
#: triangles), where the finest mesh a shipped case or benchmark uses is h = 0.75 (44,620)
LIMITS = {"LLP_MAX_STEPS": 10_000_000, "LLP_MAX_SNAPSHOTS": 1_000, "LLP_MAX_TRIANGLES": 1_000_000,
          "LLP_MAX_CASE_BYTES": 1_000_000, "LLP_MAX_DESIGN_POINTS": 1_000, "LLP_SCHEDULER_TIMEOUT": 10}


class LimitError(ValueError):
    """A limit's setting that is not a whole number >= 1 (the message names it and its value)."""


def limit(setting: str) -> int:
    """The value of ``setting`` in the environment, else its default (:data:`LIMITS`).

    Read at each call, so a sweep's workers and a test's monkeypatch see the setting of the moment.
    """
    raw = os.environ.get(setting)
    if raw is None:
        return LIMITS[setting]
    try:
        value = float(raw)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value >= 1 and value.is_integer()):
        raise LimitError(f"${setting} = {raw!r}: must be a whole number >= 1, such as 5000000 or 5e6 "
                         f"(default {LIMITS[setting]:,})")
    return int(value)


def excess(count: float, noun: str, setting: str,
           why: str = "the series of a longer run may not fit in memory") -> str | None:
    """Why ``count`` ``noun`` cannot run (past the limit ``setting``, or the setting is not a
    number), for the caller's one-line error naming its file and key; None when they can.
    ``why``: what the limit protects."""
    try:
        most = limit(setting)
    except LimitError as e:
        return str(e)
    if count <= most:
        return None
    return f"{count:.3g} {noun}, past the limit of {most:,} ({setting}: {why}; set it higher to run this)"
