"""The polarity readings of Eq. 30 and the latch."""

import numpy as np
import pytest

from coupling.polarity import READINGS, PolarityConfig, PolaritySwitch, Regions

FRONT = np.array([True, True, False, False, False])
REGIONS = Regions(front=FRONT, areas=np.array([1.0, 3.0, 1.0, 1.0, 2.0]))
CFG = PolarityConfig(reading="pointwise")


def fields(c4_front, c4_rear, c7_front, c7_rear):
    """Values on the 2 front then 3 rear cells."""
    return np.array([*c4_front, *c4_rear], float), np.array([*c7_front, *c7_rear], float)


def test_fully_polarised_state_satisfies_every_reading() -> None:
    c4, c7 = fields([0.95, 0.97], [0.1, 0.05, 0.1], [0.1, 0.0], [0.95, 1.0, 0.92])
    assert all(test(c4, c7, REGIONS, CFG) for test in READINGS.values())


def test_uniform_state_satisfies_none() -> None:
    c4 = np.full(5, 0.9)
    c7 = np.full(5, 0.16)
    assert not any(test(c4, c7, REGIONS, CFG) for test in READINGS.values())


def test_readings_differ_where_the_paper_is_ambiguous() -> None:
    # one front point misses cmax but the area mean passes; rear c4 misses cmin entirely
    c4, c7 = fields([0.85, 0.99], [0.1, 0.1, 0.1], [0.1, 0.1], [0.95, 0.95, 0.95])
    r = {name: test(c4, c7, REGIONS, CFG) for name, test in READINGS.items()}
    assert r == {"pointwise": False, "mean": True, "fraction": True, "mean_middle": True, "contrast": True}
    # the wild type's real state at 24 h: c4 0.84 / 0.30, c7 0.12 / 0.91 (region means)
    c4, c7 = fields([0.84, 0.84], [0.30, 0.30, 0.30], [0.12, 0.12], [0.91, 0.91, 0.91])
    r = {name: test(c4, c7, REGIONS, CFG) for name, test in READINGS.items()}
    assert r == {"pointwise": False, "mean": False, "fraction": False, "mean_middle": True, "contrast": True}


def test_switch_latches() -> None:
    sw = PolaritySwitch(PolarityConfig(reading="contrast"), REGIONS)
    low = fields([0.5, 0.5], [0.5, 0.5, 0.5], [0.5, 0.5], [0.5, 0.5, 0.5])
    high = fields([0.9, 0.9], [0.2, 0.2, 0.2], [0.1, 0.1], [0.9, 0.9, 0.9])
    assert sw.update(10.0, *low) == 0 and sw.huc == 1
    assert sw.update(20.0, *high) == 1 and sw.time == 20.0
    assert sw.update(30.0, *low) == 1 and sw.time == 20.0 and sw.huc == 0


def test_unknown_reading() -> None:
    with pytest.raises(ValueError, match="unknown polarity reading 'sometimes'"):
        PolaritySwitch(PolarityConfig(reading="sometimes"), REGIONS)
