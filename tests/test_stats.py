"""The calibration's machinery on problems whose answers are known (coupling/stats/).

- Sobol' indices of the Ishigami function (a = 7, b = 0.1) against the analytic values, within the
  computed 95 % intervals;
- an emulator of a smooth function predicting unseen points within its stated error;
- history matching of a cheap analytic simulator (with a categorical input) recovering its known
  non-implausible region over waves: never ruling out a point of it, ruling out what lies clearly
  outside, and the refocused waves designed inside it;
- the designs: the same points for the same seed, levels snapped, a maximin subset spread out.
"""

from __future__ import annotations

import numpy as np
import pytest

from llpmodel.coupling.stats.design import Space, cube_sample, latin_hypercube, maximin
from llpmodel.coupling.stats.emulator import Emulator, validate
from llpmodel.coupling.stats.history import POOL, Observation, history_match, implausibility, worst
from llpmodel.coupling.stats.sensitivity import sobol_indices

A, B = 7.0, 0.1


def ishigami(x: np.ndarray) -> dict[str, np.ndarray]:
    x = -np.pi + 2 * np.pi * x
    return {"y": np.sin(x[:, 0]) + A * np.sin(x[:, 1]) ** 2 + B * x[:, 2] ** 4 * np.sin(x[:, 0])}


def ishigami_indices() -> tuple[np.ndarray, np.ndarray]:
    """Analytic first-order and total indices (Ishigami & Homma 1990; Sobol' & Levitan 1999)."""
    v = A ** 2 / 8 + B * np.pi ** 4 / 5 + B ** 2 * np.pi ** 8 / 18 + 0.5
    v1 = 0.5 * (1 + B * np.pi ** 4 / 5) ** 2
    v2 = A ** 2 / 8
    v13 = B ** 2 * np.pi ** 8 * (1 / 18 - 1 / 50)
    return np.array([v1, v2, 0.0]) / v, np.array([v1 + v13, v2, v13]) / v


def test_sobol_indices_of_ishigami_within_their_intervals():
    got = sobol_indices(ishigami, ("x1", "x2", "x3"), m=12, seed=1)["y"]
    s1, st = ishigami_indices()
    assert np.all(np.abs(got.first - s1) <= got.first_conf), (got.first, got.first_conf, s1)
    assert np.all(np.abs(got.total - st) <= got.total_conf), (got.total, got.total_conf, st)
    # the intervals are informative, not wide enough to hold anything: each under 0.05
    assert np.all(got.first_conf < 0.05) and np.all(got.total_conf < 0.05)
    # x3 acts only through its interaction with x1: no first-order effect, a total one
    assert abs(got.first[2]) < 0.03 and got.total[2] > 0.2


def smooth(u: np.ndarray) -> np.ndarray:
    return np.sin(3 * u[:, 0]) + (u[:, 1] - 0.3) ** 2 + 0.5 * u[:, 0] * u[:, 1]


def test_emulator_predicts_a_smooth_function_within_its_stated_error():
    space = Space(("a", "b"), (0, 0))
    u = latin_hypercube(space, 30, seed=3)
    em = Emulator.fit(space, u, smooth(u), seed=0)
    test = cube_sample(space, 9, seed=5)
    mean, var = em.predict(test)
    z = (smooth(test) - mean) / np.sqrt(var + em.noise)
    assert np.max(np.abs(smooth(test) - mean)) < 0.02           # the range of the function is about 2
    assert np.mean(np.abs(z) <= 1.96) >= 0.9                      # its stated 95 % interval holds
    assert np.max(np.abs(z)) < 5


def test_emulator_with_categorical_level_and_failed_runs():
    space = Space(("a", "level"), (0, 3))
    u = latin_hypercube(space, 30, seed=2)
    y = np.sin(3 * u[:, 0]) + np.array([0.0, 1.0, -0.5])[space.level(u, 1)]
    y_failed = y.copy()
    y_failed[[3, 7]] = np.nan                                    # two failed runs: left out of the fit
    em = Emulator.fit(space, u, y_failed, seed=0)
    assert em.n == 28
    test = space.snapped(cube_sample(space, 8, seed=9))
    truth = np.sin(3 * test[:, 0]) + np.array([0.0, 1.0, -0.5])[space.level(test, 1)]
    assert np.max(np.abs(em.predict(test)[0] - truth)) < 0.05


def test_validation_flags_an_emulator_that_is_wrong():
    """Held-out runs of a function the runs cannot show (a spike between the design points) give large
    standardised errors; of a smooth one, small."""
    space = Space(("a", "b"), (0, 0))
    u = latin_hypercube(space, 25, seed=4)
    test = np.zeros(25, dtype=bool)
    test[::5] = True
    good = validate(space, u, smooth(u), test)
    spiky = smooth(u) + np.where(test, 1.0, 0.0)                 # the held-out runs jump by half the range
    bad = validate(space, u, spiky, test)
    assert good.coverage >= 0.8 and good.largest < 3
    assert bad.largest > 5 and bad.coverage < 0.5


#: the analytic simulator: two outputs of three inputs, the third categorical (3 levels), one inert
SPACE = Space(("x", "y", "level", "inert"), (0, 0, 3, 0))
SD = 0.04
OBS = (Observation("t1", "f1", 0.8, SD ** 2), Observation("t2", "f2", 0.35, SD ** 2))


def analytic(u: np.ndarray) -> dict[str, np.ndarray]:
    shift = np.array([0.0, 0.25, -0.25])[SPACE.level(u, 2)]
    return {"f1": u[:, 0] + 0.4 * np.sin(3 * np.pi * u[:, 1]), "f2": u[:, 0] * u[:, 1] + shift}


def true_implausibility(u: np.ndarray) -> np.ndarray:
    f = analytic(u)
    return np.max([np.abs(o.z - f[o.output]) / SD for o in OBS], axis=0)


def test_history_matching_recovers_a_known_region():
    """15 runs a wave leave the first wave's emulators unsure (it keeps more than the region); the
    refocused waves close in on it, and no wave rules out a point of it."""
    calls = []

    def simulate(wave: int, u: np.ndarray):
        calls.append((wave, len(u)))
        return analytic(u), True

    match = history_match(simulate, SPACE, OBS, lambda k: 15, waves=3, seed=0, sample_m=13, log=lambda _: None)
    assert calls == [(1, 15), (2, 15), (3, 15)]
    truth = true_implausibility(match.sample)
    inside, outside = truth < 2.5, truth > 4.0
    exact = np.mean(truth < 3)
    fractions = [w.fraction for w in match.waves]
    assert fractions == sorted(fractions, reverse=True)          # waves only rule out more
    assert fractions[0] > 1.1 * exact                            # wave 1 cannot tell yet
    assert abs(fractions[-1] - exact) < 0.05 * exact             # wave 3 has the region's size
    for wave in match.waves:
        assert inside.any() and not np.any(inside & ~wave.kept)  # nothing of the region is ruled out
    assert np.mean(match.waves[-1].kept[outside]) < 0.01          # what lies clearly outside is
    # the refocused waves were designed in the region the previous wave left
    for wave in match.waves[1:]:
        assert wave.focus == "the region not ruled out"
        assert np.mean(true_implausibility(wave.design) < 6) > 0.9


def test_history_matching_with_no_region_refocuses_on_the_least_implausible():
    far = (Observation("t1", "f1", 5.0, SD ** 2),)                # f1 never exceeds 1.4
    match = history_match(lambda k, u: (analytic(u), True), SPACE, far, lambda k: 12, waves=2, seed=1,
                          sample_m=11, log=lambda _: None)
    assert match.waves[0].fraction == 0 and match.waves[1].fraction == 0
    assert match.waves[1].focus.startswith("nothing is left")
    # wave 2 is designed among the POOL x 12 sample points wave 1 found least implausible
    score = match.waves[0].score
    pool = match.sample[np.argsort(score, kind="stable")[:POOL * 12]]
    for point in match.waves[1].design:
        assert np.any(np.all(np.isclose(SPACE.snapped(pool), point), axis=1))


def test_the_waves_stop_when_nothing_is_left_after_the_least_implausible_part_too():
    """``--waves 1000`` went on designing and running waves after nothing was left: a point ruled
    out stays ruled out, so after the wave that checks the least implausible part, no wave can
    leave anything."""
    far = (Observation("t1", "f1", 5.0, SD ** 2),)                # f1 never exceeds 1.4
    calls, lines = [], []

    def simulate(wave: int, u: np.ndarray):
        calls.append(wave)
        assert wave <= 3, "a wave designed after nothing was left twice"     # fails fast, not in 1000 waves
        return analytic(u), True

    match = history_match(simulate, SPACE, far, lambda k: 12, waves=1000, seed=1, sample_m=11, log=lines.append)
    assert calls == [1, 2] and match.exhausted
    assert [w.fraction for w in match.waves] == [0, 0] and match.waves[1].focus.startswith("nothing is left")
    assert lines[-1] == ("wave 2: nothing is left after a wave in the least implausible part of the space either, "
                         "and no later wave can bring a point back: stopping after 2 of 1000 waves")
    # the waves asked for, all made: no early stop to report
    assert not history_match(lambda k, u: (analytic(u), True), SPACE, far, lambda k: 12, waves=2, seed=1,
                             sample_m=11, log=lambda _: None).exhausted


def test_missing_runs_stop_the_waves_and_unemulated_outputs_rule_nothing_out():
    def simulate(wave: int, u: np.ndarray):
        f = analytic(u)
        return {"f1": f["f1"], "f2": np.full(len(u), np.nan)}, False

    match = history_match(simulate, SPACE, OBS, lambda k: 10, waves=3, seed=0, sample_m=10, log=lambda _: None)
    assert len(match.waves) == 1 and not match.waves[0].complete and not match.exhausted
    assert match.waves[0].unemulated == ["f2"]
    i = implausibility(match.waves[0].emulators, OBS, {}, match.sample)
    assert np.isnan(i[:, 1]).all() and np.array_equal(worst(i), i[:, 0])


def test_simulator_variance_widens_the_region():
    match = history_match(lambda k, u: (analytic(u), True), SPACE, OBS, lambda k: 30, waves=1, seed=0,
                          sample_m=11, log=lambda _: None)
    wave = match.waves[0]
    narrow = worst(implausibility(wave.emulators, OBS, {}, match.sample))
    wide = worst(implausibility(wave.emulators, OBS, {"f1": 0.1 ** 2, "f2": 0.1 ** 2}, match.sample))
    assert np.all(wide <= narrow) and np.mean(wide < 3) > np.mean(narrow < 3)


def test_designs_are_reproducible_and_snapped():
    a, b = latin_hypercube(SPACE, 12, seed=7), latin_hypercube(SPACE, 12, seed=7)
    assert np.array_equal(a, b) and not np.array_equal(a, latin_hypercube(SPACE, 12, seed=8))
    assert set(np.round(a[:, 2], 6)) <= {round((k + 0.5) / 3, 6) for k in range(3)}
    # a Latin hypercube: one point in each of the 12 strata of every continuous coordinate
    for i in (0, 1, 3):
        assert sorted((a[:, i] * 12).astype(int)) == list(range(12))
    assert np.array_equal(cube_sample(SPACE, 6, 3), cube_sample(SPACE, 6, 3))


def test_maximin_spreads_the_subset():
    pool = cube_sample(Space(("a", "b"), (0, 0)), 10, seed=0)
    chosen = pool[maximin(pool, 8)]
    rng = np.random.default_rng(0)
    random = pool[rng.choice(len(pool), 8, replace=False)]

    def closest(p: np.ndarray) -> float:
        d = np.linalg.norm(p[:, None] - p[None], axis=2)
        return float(d[np.triu_indices(len(p), 1)].min())

    assert closest(chosen) > 2 * closest(random)
    assert len(set(maximin(pool, 8).tolist())) == 8
    assert np.array_equal(maximin(pool[:5], 9), np.arange(5))


@pytest.mark.parametrize("u, level", [(0.0, 0), (0.333, 0), (0.334, 1), (0.999, 2), (1.0, 2)])
def test_levels_of_a_coordinate(u, level):
    assert SPACE.level(np.array([[0.5, 0.5, u, 0.5]]), 2)[0] == level
