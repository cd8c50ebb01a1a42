"""The polarity readings of Eq. 30 and the latch."""

import numpy as np
import pytest

from llpmodel.coupling.llp.polarity import READINGS, PolarityConfig, PolaritySwitch, Regions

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


# Thresholds that are exact binary fractions, on regions of power-of-two areas, so
# region means equal the thresholds exactly and the strict inequalities of Eq. 30 decide.
EXACT = PolarityConfig(reading="mean", cmax=0.75, cmin=0.25, middle=0.5, contrast=0.5, fraction=0.5)
POLAR = dict(c4_front=0.875, c4_rear=0.125, c7_front=0.125, c7_rear=0.875)


def uniform(c4_front, c4_rear, c7_front, c7_rear):
    return fields([c4_front] * 2, [c4_rear] * 3, [c7_front] * 2, [c7_rear] * 3)


@pytest.mark.parametrize("reading", ["pointwise", "mean"])
@pytest.mark.parametrize("which, at", [("c4_front", 0.75), ("c4_rear", 0.25), ("c7_front", 0.25),
                                        ("c7_rear", 0.75)])
def test_eq30_thresholds_are_strict(reading: str, which: str, at: float) -> None:
    test = READINGS[reading]
    assert test(*uniform(**POLAR), REGIONS, EXACT)
    assert not test(*uniform(**{**POLAR, which: at}), REGIONS, EXACT)


@pytest.mark.parametrize("which, at", [("c4_front", 0.5), ("c4_rear", 0.5), ("c7_front", 0.5),
                                        ("c7_rear", 0.5)])
def test_middle_threshold_is_strict(which: str, at: float) -> None:
    assert READINGS["mean_middle"](*uniform(**POLAR), REGIONS, EXACT)
    assert not READINGS["mean_middle"](*uniform(**{**POLAR, which: at}), REGIONS, EXACT)


def test_contrast_must_exceed_its_threshold() -> None:
    # c4: 0.75 - 0.25 = 0.5 exactly (not > 0.5); c7: 0.875 - 0.125 = 0.75
    c4_at = uniform(c4_front=0.75, c4_rear=0.25, c7_front=0.125, c7_rear=0.875)
    c7_at = uniform(c4_front=0.875, c4_rear=0.125, c7_front=0.25, c7_rear=0.75)
    assert READINGS["contrast"](*uniform(**POLAR), REGIONS, EXACT)
    assert not READINGS["contrast"](*c4_at, REGIONS, EXACT)
    assert not READINGS["contrast"](*c7_at, REGIONS, EXACT)
    # the sign matters: c4 higher in the rear is not polarity
    flipped = uniform(c4_front=0.125, c4_rear=0.875, c7_front=0.875, c7_rear=0.125)
    assert not READINGS["contrast"](*flipped, REGIONS, EXACT)


def test_fraction_reading_counts_area_and_accepts_exactly_the_fraction() -> None:
    """Front: cells of area 1 and 3; rear: 1, 1, 2.  Area shares, not cell counts."""
    good_front, good_rear = (0.875, 0.125), (0.125, 0.875)     # (c4, c7)
    bad = (0.5, 0.5)

    def state(front, rear):
        return (np.array([front[0][0], front[1][0], rear[0][0], rear[1][0], rear[2][0]]),
                np.array([front[0][1], front[1][1], rear[0][1], rear[1][1], rear[2][1]]))

    test = READINGS["fraction"]
    # rear: the area-2 cell alone is exactly half of the rear area (>= fraction holds)
    assert test(*state((bad, good_front), (bad, bad, good_rear)), REGIONS, EXACT)
    # front: the area-1 cell alone is a quarter of the front: fails, though it is half the cells
    assert not test(*state((good_front, bad), (good_rear, good_rear, good_rear)), REGIONS, EXACT)
    # rear: the two area-1 cells are half of the rear by area: holds
    assert test(*state((good_front, good_front), (good_rear, good_rear, bad)), REGIONS, EXACT)
    # front polarity needs both c4 high and c7 low at the same place
    half = ((0.875, 0.875), (0.125, 0.125))                   # c4 high where c7 is high
    assert not test(*state(half, (good_rear,) * 3), REGIONS, EXACT)


def test_region_statistics_are_area_weighted() -> None:
    u = np.array([1.0, 0.0, 0.0, 0.0, 1.0])
    assert REGIONS.mean(u, True) == 0.25 and REGIONS.mean(u, False) == 0.5
    assert REGIONS.share(u > 0.5, True) == 0.25 and REGIONS.share(u > 0.5, False) == 0.5


def test_latched_time_is_the_first_time_polarity_held() -> None:
    sw = PolaritySwitch(PolarityConfig(reading="contrast"), REGIONS)
    high = uniform(**POLAR)
    assert sw.update(20.0, *high) == 1
    assert sw.update(30.0, *high) == 1 and sw.time == 20.0
    assert sw.name == "contrast"
    forced = PolaritySwitch(PolarityConfig(reading="contrast"), REGIONS, reading="pointwise")
    assert forced.name == "pointwise"
    assert forced.update(1.0, *fields([0.5, 0.5], [0.1, 0.1, 0.1], [0.1, 0.1], [0.95, 0.95, 0.95])) == 0


def test_defaults_are_eq30_thresholds_and_configs_are_frozen() -> None:
    import dataclasses

    p = PolarityConfig(reading="mean")
    assert (p.cmax, p.cmin) == (0.9, 0.2)            # Eq. 30 as printed
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.cmax = 0.5  # type: ignore[misc]
    with pytest.raises(dataclasses.FrozenInstanceError):
        REGIONS.front = FRONT  # type: ignore[misc]


def test_fraction_reading_is_strict_per_point_and_needs_both_species_at_once() -> None:
    """Equal areas: two front cells and two rear cells; shares of exactly one half pass."""
    r = Regions(front=np.array([True, True, False, False]), areas=np.ones(4))
    test = READINGS["fraction"]
    # c4 (front 0, front 1, rear 0, rear 1), c7 the same order
    assert test(np.array([0.875, 0.5, 0.125, 0.5]), np.array([0.125, 0.5, 0.875, 0.5]), r, EXACT)
    for c4, c7 in (([0.75, 0.5, 0.125, 0.5], [0.125, 0.5, 0.875, 0.5]),     # front c4 at cmax
                   ([0.875, 0.5, 0.125, 0.5], [0.25, 0.5, 0.875, 0.5]),     # front c7 at cmin
                   ([0.875, 0.5, 0.25, 0.5], [0.125, 0.5, 0.875, 0.5]),     # rear c4 at cmin
                   ([0.875, 0.5, 0.125, 0.5], [0.125, 0.5, 0.75, 0.5]),     # rear c7 at cmax
                   ([0.875, 0.5, 0.125, 0.5], [0.125, 0.5, 0.5, 0.875]),    # rear: c4 low, c7 high apart
                   ):
        assert not test(np.array(c4), np.array(c7), r, EXACT), (c4, c7)
