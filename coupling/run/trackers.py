"""Observers of a chemistry run, called after every accepted step.

Each tracker has ``handle(t, state)`` (t in s, state: species -> values per
mesh cell) and ``finalize()``; the run loop owns none of their logic.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from tqdm import tqdm

from llpmodel.chem.model import SPECIES
from llpmodel.coupling.run.output import close_time_series, open_time_series
from llpmodel.coupling.llp.polarity import READINGS, PolarityConfig, PolaritySwitch, Regions


class RegionMeans:
    """Front and rear area means of every species, at every accepted step."""

    def __init__(self, regions: Regions) -> None:
        self.regions = regions
        self.series: dict[str, list[float]] = {"t_h": []}
        for s in SPECIES:
            self.series[f"{s}_front"] = []
            self.series[f"{s}_rear"] = []

    def handle(self, t: float, state: dict[str, np.ndarray]) -> None:
        self.series["t_h"].append(t / 3600.0)
        for s in SPECIES:
            self.series[f"{s}_front"].append(self.regions.mean(state[s], True))
            self.series[f"{s}_rear"].append(self.regions.mean(state[s], False))

    def finalize(self) -> None:
        pass


class PolarityTimes:
    """One latched switch per reading; the case's reading is the one that counts."""

    def __init__(self, config: PolarityConfig, regions: Regions) -> None:
        self.config = config
        self.switches = {name: PolaritySwitch(config, regions, name) for name in READINGS}

    def handle(self, t: float, state: dict[str, np.ndarray]) -> None:
        for switch in self.switches.values():
            switch.update(t, state["c4"], state["c7"])

    def time_h(self, reading: str | None = None) -> float | None:
        t = self.switches[reading or self.config.reading].time
        return None if t is None else t / 3600.0

    def by_reading(self) -> dict[str, float | None]:
        return {name: self.time_h(name) for name in self.switches}

    def finalize(self) -> None:
        pass


class FieldWriter:
    """XDMF time series of the four species (cell data) at the output times, stamped in s (the
    internal unit, as every run's fields.xdmf)."""

    def __init__(self, path: Path, points: np.ndarray, triangles: np.ndarray,
                 times: list[float]) -> None:
        self.times = sorted(times)
        self.written: list[float] = []
        self._writer = open_time_series(path, points, triangles)

    def handle(self, t: float, state: dict[str, np.ndarray]) -> None:
        if self.written and t <= self.written[-1]:
            return
        if any(abs(t - s) <= 1e-6 * max(1.0, s) for s in self.times):
            self._writer.write_data(t, cell_data={s: [np.asarray(state[s])] for s in SPECIES})
            self.written.append(t)

    def finalize(self) -> None:
        close_time_series(self._writer)


class Progress:
    """A progress bar in simulated hours (quiet when disabled)."""

    def __init__(self, duration: float, label: str, enabled: bool) -> None:
        self._bar = tqdm(total=round(duration / 3600.0, 3), unit="h", desc=label,
                         disable=not enabled, leave=False,
                         bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.2f}/{total:.1f} h [{elapsed}<{remaining}]")
        self._last = 0.0

    def handle(self, t: float, state: dict[str, np.ndarray]) -> None:
        h = t / 3600.0
        self._bar.update(h - self._last)
        self._last = h

    def finalize(self) -> None:
        self._bar.close()
