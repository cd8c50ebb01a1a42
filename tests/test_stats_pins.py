"""Pins of coupling/stats/ (issue 36): small inputs whose answers are worked out by hand in the
comments, fast enough to run for every mutant (tests/mutation/).  The Gaussian process, the Sobol'
estimators and the emulators inside history matching are replaced where a test is about what the
module does with their numbers, not about scikit-learn's or SALib's own."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from llpmodel.coupling.stats import emulator, history, sensitivity
from llpmodel.coupling.stats.design import Space, cube_sample, latin_hypercube, maximin
from llpmodel.coupling.stats.emulator import Emulator, Validation
from llpmodel.coupling.stats.history import Match, Observation, Wave, history_match, implausibility, worst

# --- design -------------------------------------------------------------------------------------


def test_levels_snapping_and_features_by_hand():
    space = Space(("x", "k"), (0, 4))
    assert space.d == 2
    u = np.array([[0.3, 0.0], [0.3, 0.25], [0.3, 0.49], [0.3, 0.5], [0.3, 0.999], [0.3, 1.0]])
    # floor(4 u), and u = 1 (the cube's closed end) is the last level, 3, not a fifth
    assert space.level(u, 1).tolist() == [0, 1, 1, 2, 3, 3]
    snapped = space.snapped(u)
    # level j of 4 moves to the middle of [j/4, (j+1)/4): (j + 0.5) / 4; x stays
    assert snapped[:, 1].tolist() == [0.125, 0.375, 0.375, 0.625, 0.875, 0.875]
    assert snapped[:, 0].tolist() == [0.3] * 6
    assert u[:, 1].tolist() == [0.0, 0.25, 0.49, 0.5, 0.999, 1.0]         # the input is not changed
    # continuous as it is, categorical one-hot: x, then the four levels' columns
    three = Space(("a", "k", "b"), (0, 3, 0))
    assert three.features(np.array([[0.1, 0.5, 0.7], [0.2, 0.9, 0.4]])).tolist() == [
        [0.1, 0.0, 1.0, 0.0, 0.7], [0.2, 0.0, 0.0, 1.0, 0.4]]
    assert Space((), ()).features(np.zeros((2, 0))).shape == (2, 0)
    with pytest.raises(dataclasses.FrozenInstanceError):          # a design's space does not change
        space.levels = (0, 2)


def test_a_latin_hypercube_has_one_point_per_stratum_and_snapped_levels():
    space = Space(("x", "k"), (0, 2))
    a = latin_hypercube(space, 6, seed=4)
    assert a.shape == (6, 2)
    assert sorted((a[:, 0] * 6).astype(int).tolist()) == [0, 1, 2, 3, 4, 5]
    # two levels: the middles of [0, 1/2) and [1/2, 1), three points each (six strata of the cube)
    assert sorted(a[:, 1].tolist()) == [0.25, 0.25, 0.25, 0.75, 0.75, 0.75]
    assert np.array_equal(a, latin_hypercube(space, 6, seed=4))
    assert not np.array_equal(a, latin_hypercube(space, 6, seed=5))


def test_the_cube_sample_is_a_scrambled_sobol_sequence():
    space = Space(("x", "y"), (0, 0))
    s = cube_sample(space, 4, seed=1)
    assert s.shape == (16, 2)
    # 2**4 points of a base-2 net: one in each 1/16 of each coordinate; scrambled, so not the
    # unscrambled sequence's first point, the origin
    assert sorted((s[:, 0] * 16).astype(int).tolist()) == list(range(16))
    assert not np.any(np.all(s == 0.0, axis=1))
    assert np.array_equal(s, cube_sample(space, 4, seed=1)) and not np.array_equal(s, cube_sample(space, 4, seed=2))


def test_maximin_by_hand_on_a_line():
    pool = np.array([[0.0], [1.0], [3.0], [7.0], [8.0]])
    # from 0: farthest 8 (index 4); then distances to {0, 8} are 0, 1, 3, 1, 0: 3 (index 2)
    assert maximin(pool, 3).tolist() == [0, 4, 2]
    # from 1: farthest 8; then distances to {1, 8} are 1, 0, 2, 1, 0: 3 (index 2)
    assert maximin(pool, 3, first=1).tolist() == [1, 4, 2]
    # from 7: farthest 0 (index 0); then distances to {7, 0} are 0, 1, 3, 0, 1: 3 (index 2)
    assert maximin(pool, 3, first=3).tolist() == [3, 0, 2]
    assert maximin(pool, 1, first=3).tolist() == [3]
    # as many points as the pool or more: the whole pool in its order
    assert maximin(pool, 5).tolist() == [0, 1, 2, 3, 4]
    assert maximin(pool, 9).tolist() == [0, 1, 2, 3, 4]
    # in 2-d the Euclidean distance: from (0, 0) the farthest is (3, 4) (5) not (4, 0) (4)
    square = np.array([[0.0, 0.0], [4.0, 0.0], [3.0, 4.0]])
    assert maximin(square, 2).tolist() == [0, 2]


# --- emulator -----------------------------------------------------------------------------------


class FakeGP:
    """A fitted Gaussian process that predicts what it is told, with noise level ``noise``."""

    def __init__(self, mean, sd, noise):
        self.mean, self.sd, self.seen = np.array(mean), np.array(sd), []
        self.kernel_ = type("K", (), {"k2": type("W", (), {"noise_level": noise})()})()

    def predict(self, x, return_std=False):
        self.seen.append(np.array(x))
        return (self.mean, self.sd) if return_std else self.mean


def test_predict_adds_the_mean_and_leaves_the_white_noise_out_of_the_variance():
    space = Space(("x", "k"), (0, 2))
    gp = FakeGP([1.0, -2.0, 0.0], [0.5, 0.1, 0.3], noise=0.04)
    em = Emulator(space, 10.0, gp, 3)
    assert em.noise == 0.04
    mean, var = em.predict(np.array([[0.2, 0.1], [0.4, 0.7], [0.6, 0.6]]))
    assert mean.tolist() == [11.0, 8.0, 10.0]
    # sd^2 - noise: 0.25 - 0.04 = 0.21; 0.09 - 0.04 = 0.05; 0.01 - 0.04 < 0: the floor 1e-12 x 0.04
    assert var[0] == pytest.approx(0.21, rel=1e-12) and var[2] == pytest.approx(0.05, rel=1e-12)
    assert var[1] / 4e-14 == pytest.approx(1.0, rel=1e-9)
    # the process sees the features (x, one-hot level), not the coordinates
    assert gp.seen[0].tolist() == [[0.2, 1.0, 0.0], [0.4, 0.0, 1.0], [0.6, 0.0, 1.0]]
    # no noise at all: the floor is 1e-12 x 1e-300 (a subnormal), not 0
    _, var = Emulator(space, 0.0, FakeGP([0.0] * 3, [0.0] * 3, noise=0.0), 3).predict(np.full((3, 2), 0.5))
    assert np.all(var / 1e-312 == pytest.approx(1.0, rel=1e-6))


def test_fit_builds_the_documented_kernel_from_the_residuals_spread():
    space = Space(("x",), (0,))
    u = np.array([[0.1], [0.3], [0.5], [0.7], [0.9], [0.2]])
    y = np.array([0.0, 1.0, 2.0, 3.0, np.nan, np.nan])            # two failed runs left out
    em = Emulator.fit(space, u, y, seed=7, restarts=0)
    assert em.n == 4 and em.mean == 1.5
    # var of 0, 1, 2, 3 about 1.5: (2.25 + 0.25 + 0.25 + 2.25) / 4 = 1.25
    k = em.gp.kernel
    assert k.k1.k1.constant_value == 1.25 and k.k1.k1.constant_value_bounds == (1.25e-4, 125.0)
    assert k.k1.k2.length_scale.tolist() == [0.5] and k.k1.k2.length_scale_bounds == (0.05, 100.0)
    assert k.k2.noise_level == pytest.approx(0.0125) and k.k2.noise_level_bounds == pytest.approx((1.25e-8, 1.25))
    assert em.gp.n_restarts_optimizer == 0 and em.gp.random_state == 7 and em.gp.normalize_y is False
    assert Emulator.fit(space, u, y).gp.n_restarts_optimizer == emulator.RESTARTS == 4
    assert Emulator.fit(space, u, y).gp.random_state == 0
    # a constant output has no spread: the scale is 1
    flat = Emulator.fit(space, u[:3], np.array([2.0, 2.0, 2.0]), restarts=0)
    assert flat.gp.kernel.k1.k1.constant_value == 1.0 and flat.mean == 2.0
    # fitted to the residuals about the mean: at the runs the prediction is close to the outputs
    mean, var = em.predict(u[:4])
    assert np.max(np.abs(mean - y[:4])) < 0.3 and np.all(var >= 0)
    assert em.noise == em.gp.kernel_.k2.noise_level


def test_three_finite_outputs_fit_and_two_do_not():
    space = Space(("x",), (0,))
    u = np.array([[0.1], [0.5], [0.9], [0.3]])
    assert Emulator.fit(space, u, np.array([1.0, 2.0, 4.0, np.nan]), restarts=0).n == 3
    with pytest.raises(ValueError, match="^2 finite outputs: too few to fit an emulator$"):
        Emulator.fit(space, u, np.array([1.0, np.nan, 4.0, np.nan]))


def test_validation_scores_by_hand():
    v = Validation(6, 4, np.array([0.0, 1.96, -1.97, 3.0]))
    with pytest.raises(dataclasses.FrozenInstanceError):          # a wave's check does not change
        v.n_test = 3
    # |e| <= 1.96: 0 and 1.96 (the interval's edge is inside), not 1.97 or 3
    assert v.coverage == 0.5 and v.largest == 3.0
    assert Validation(6, 2, np.array([-4.0, 1.0])).largest == 4.0
    empty = Validation(6, 0, np.empty(0))
    assert math.isnan(empty.coverage) and math.isnan(empty.largest)


def test_validate_fits_without_the_held_out_runs_and_scores_the_finite_ones(monkeypatch):
    seen = {}

    def fit(space, u, y, seed=0):
        seen.update(u=u.copy(), y=y.copy(), seed=seed)
        return Emulator(space, 1.0, FakeGP([0.0, 1.0], [0.6, 0.0], noise=0.64), 3)

    monkeypatch.setattr(emulator.Emulator, "fit", staticmethod(fit))
    space = Space(("x",), (0,))
    u = np.array([[0.0], [0.1], [0.2], [0.3], [0.4], [0.5]])
    y = np.array([5.0, 1.0, 1.0, np.nan, 3.0, 2.0])
    test = np.array([True, False, False, True, False, True])
    emulator.validate(space, u, y, test)
    assert seen["seed"] == 0
    v = emulator.validate(space, u, y, test, seed=3)
    assert seen["u"].tolist() == [[0.1], [0.2], [0.4]] and seen["y"].tolist() == [1.0, 1.0, 3.0] and seen["seed"] == 3
    # the finite held-out runs, 0 (y 5) and 5 (y 2); means 1 + 0 and 1 + 1; variances
    # max(0.36 - 0.64, floor) + 0.64 = 0.64 (sd 0.8) and floor + 0.64: errors 4 / 0.8 = 5, 0 / 0.8 = 0
    assert (v.n_train, v.n_test) == (3, 2)
    assert v.errors == pytest.approx([5.0, 0.0], rel=1e-9)


# --- history matching ---------------------------------------------------------------------------


class FakeEm:
    """An emulator whose mean at x is ``f(x)``, variance ``var`` and fitted noise ``noise``."""

    def __init__(self, f, var=0.0, noise=0.0):
        self.f, self.var, self.noise, self.calls = f, var, noise, 0

    def predict(self, u):
        self.calls += 1
        return self.f(u), np.broadcast_to(self.var, (len(u),)).astype(float)


def test_implausibility_by_hand():
    em = FakeEm(lambda u: np.array([1.0, 3.0, 0.0]), var=np.array([1.0, 0.0, 2.0]), noise=2.0)
    # c, whose output has no emulator, comes between two that have one
    obs = (Observation("a", "f", 3.0, 1.0), Observation("c", "g", 1.0, 1.0), Observation("b", "f", 0.0, 2.0))
    u = np.zeros((3, 1))
    i = implausibility({"f": em}, obs, {"f": 0.5}, u)[:, [0, 2, 1]]
    # a: |3 - E| / sqrt(1 + V + max(2, 0.5)): 2 / sqrt(4) = 1; 0 / sqrt(3) = 0; 3 / sqrt(5)
    assert i[:, 0] == pytest.approx([1.0, 0.0, 3 / math.sqrt(5)], rel=1e-12)
    # b: |0 - E| / sqrt(2 + V + 2): 1 / sqrt(5); 3 / sqrt(4); 0
    assert i[:, 1] == pytest.approx([1 / math.sqrt(5), 1.5, 0.0], rel=1e-12, abs=0)
    assert np.isnan(i[:, 2]).all()                                    # g has no emulator
    # the simulator's variance, where larger than the fitted noise, enters instead: sqrt(1 + 1 + 7)
    i = implausibility({"f": em}, obs[:1], {"f": 7.0}, u)
    assert i[:, 0] == pytest.approx([2 / 3, 0.0, 3 / math.sqrt(10)], rel=1e-12, abs=0)
    # one prediction per output, however many targets read it
    counted = FakeEm(lambda u: np.zeros(len(u)))
    implausibility({"f": counted}, obs, {}, u)
    assert counted.calls == 1


def test_a_wave_before_its_runs_are_scored_and_a_match_not_stopped_early():
    wave = Wave(1, np.zeros((2, 1)), "the whole input space")
    assert wave.kept is None and wave.score is None and wave.complete is True
    assert wave.emulators == {} and wave.validation == {} and wave.unemulated == []
    match = Match(LINE, (), 3.0, np.zeros((2, 1)), [wave], np.zeros((2, 1)), {}, {})
    assert match.exhausted is False
    with pytest.raises(dataclasses.FrozenInstanceError):          # a target does not change
        Observation("t", "f", 1.0, 1.0).z = 2.0


def test_worst_is_the_largest_of_the_emulated_and_zero_where_none_is():
    assert worst(np.array([[1.0, np.nan, 2.0], [np.nan, np.nan, np.nan], [0.5, 0.25, np.nan]])).tolist() == [2.0, 0.0, 0.5]
    assert worst(np.empty((3, 0))).tolist() == [0.0, 0.0, 0.0]


LINE = Space(("x",), (0,))


def fake_emulators(monkeypatch, f, noise=0.0):
    """history's emulators replaced: every output emulated as ``f`` (given the rows it was fitted to
    and the point); the fits and validations recorded."""
    fits, validations = [], []

    class Fake:
        @staticmethod
        def fit(space, u, y, seed=0):
            fits.append((u.copy(), y.copy(), seed))
            rows = len(u)
            return FakeEm(lambda x: f(rows, x), noise=noise)

    def validate(space, u, y, test, seed=0):
        validations.append((y.copy(), test.copy(), seed))
        return "validated"

    monkeypatch.setattr(history, "Emulator", Fake)
    monkeypatch.setattr(history, "validate", validate)
    return fits, validations


def test_the_waves_hold_out_every_fifth_run_of_their_own_design_and_rule_out_for_good(monkeypatch):
    # wave 1's emulators say f = x; wave 2's say f = 0.5 (implausibility 0 everywhere): what wave 1
    # ruled out, |x - 0.5| / 0.1 >= 3, stays ruled out
    fits, validations = fake_emulators(monkeypatch, lambda rows, x: x[:, 0] if rows == 10 else np.full(len(x), 0.5))
    designs = []

    def simulate(k, u):
        designs.append(u.copy())
        return {"f": u[:, 0]}, True

    asked = []

    def noise():
        asked.append(1)
        return {"f": 0.0}

    obs = (Observation("t", "f", 0.5, 0.01),)
    match = history_match(simulate, LINE, obs, lambda k: [10, 6][k - 1], waves=2, seed=2, sample_m=6,
                          noise=noise, log=lambda _: None)
    w1, w2 = match.waves
    assert (w1.number, w2.number) == (1, 2) and w1.focus == "the whole input space"
    assert np.array_equal(w1.design, latin_hypercube(LINE, 10, 2)) and np.array_equal(designs[0], w1.design)
    assert np.array_equal(match.sample, cube_sample(LINE, 6, 2))
    near = np.abs(match.sample[:, 0] - 0.5) < 0.3
    assert np.array_equal(w1.kept, near) and np.array_equal(w2.kept, near) and w2.fraction == near.mean()
    assert np.array_equal(w1.score, np.abs(match.sample[:, 0] - 0.5) / 0.1)
    assert len(w2.design) == 6 and np.all(np.abs(w2.design[:, 0] - 0.5) < 0.3)
    assert w2.focus == "the region not ruled out"
    # every run so far is fitted to: 10, then 16 rows
    assert [len(u) for u, _, _ in fits] == [10, 16] and all(s == 2 for _, _, s in fits)
    assert np.array_equal(match.u, np.vstack(designs)) and np.array_equal(match.y["f"], np.vstack(designs)[:, 0])
    # held out: runs 0 and 5 of wave 1's ten; runs 10 and 15 of the sixteen (wave 2's 0 and 5)
    assert np.flatnonzero(validations[0][1]).tolist() == [0, 5]
    assert np.flatnonzero(validations[1][1]).tolist() == [10, 15]
    assert w1.validation == {"f": "validated"} and validations[0][2] == 2
    # the simulator's variance is asked after each wave's runs and once for the match
    assert len(asked) == 3 and match.noise == {"f": 0.0} and match.exhausted is False
    assert w1.complete is True and w2.complete is True


def test_the_simulators_variance_widens_the_region(monkeypatch):
    fake_emulators(monkeypatch, lambda rows, x: x[:, 0])
    obs = (Observation("t", "f", 0.5, 0.01),)
    match = history_match(lambda k, u: ({"f": u[:, 0]}, True), LINE, obs, lambda k: 8, waves=1, sample_m=6,
                          noise=lambda: {"f": 0.03}, log=lambda _: None)
    # |x - 0.5| / sqrt(0.01 + 0.03) = |x - 0.5| / 0.2 < 2.5 < 3 on the whole cube
    assert match.waves[0].kept.all() and match.noise == {"f": 0.03}


def test_the_defaults_seed_sample_holdout_and_cutoff(monkeypatch):
    # I = |0 - 3| / sqrt(1) = 3 exactly: at the cut-off 3 a point is ruled out
    _, validations = fake_emulators(monkeypatch, lambda rows, x: np.full(len(x), 3.0))
    obs = (Observation("t", "f", 0.0, 1.0),)
    match = history_match(lambda k, u: ({"f": u[:, 0]}, True), LINE, obs, lambda k: 12, waves=1, log=lambda _: None)
    assert len(match.sample) == 2 ** 14 and np.array_equal(match.sample[:8], cube_sample(LINE, 14, 0)[:8])
    assert np.array_equal(match.waves[0].design, latin_hypercube(LINE, 12, 0))
    assert np.flatnonzero(validations[0][1]).tolist() == [0, 5, 10] and validations[0][2] == 0
    assert match.waves[0].fraction == 0.0
    # 3.5 is past the default cut-off (3), inside a cut-off of 4
    fake_emulators(monkeypatch, lambda rows, x: np.full(len(x), 3.5))
    assert history_match(lambda k, u: ({"f": u[:, 0]}, True), LINE, obs, lambda k: 12, waves=1, sample_m=4,
                         log=lambda _: None).waves[0].fraction == 0.0
    assert history_match(lambda k, u: ({"f": u[:, 0]}, True), LINE, obs, lambda k: 12, waves=1, sample_m=4,
                         cutoff=4.0, log=lambda _: None).waves[0].fraction == 1.0


def test_an_output_is_emulated_from_three_finite_runs_and_validated_from_three_in_training(monkeypatch):
    fits, validations = fake_emulators(monkeypatch, lambda rows, x: x[:, 0])
    nan = np.nan
    outputs = {                                  # held out: runs 0 and 5 of 10
        "two": np.array([nan, 1, 2, nan, nan, nan, nan, nan, nan, nan]),     # first: the others are still fitted
        "f": np.arange(10.0),
        "three_in_training": np.array([nan, 1, 2, 3, nan, nan, nan, nan, nan, nan]),     # no held-out finite
        "two_in_training": np.array([0, 1, 2, nan, nan, nan, nan, nan, nan, nan]),
        "three_and_one_held_out": np.array([0, 1, 2, 3, nan, nan, nan, nan, nan, nan]),
    }
    match = history_match(lambda k, u: (outputs, True), LINE, (Observation("t", "f", 0.5, 0.01),), lambda k: 10,
                          waves=1, sample_m=4, log=lambda _: None)
    wave = match.waves[0]
    assert wave.unemulated == ["two"]
    assert sorted(wave.emulators) == ["f", "three_and_one_held_out", "three_in_training", "two_in_training"]
    assert sorted(wave.validation) == ["f", "three_and_one_held_out"]


def test_the_waves_stop_after_two_that_leave_nothing_and_after_missing_runs(monkeypatch):
    fake_emulators(monkeypatch, lambda rows, x: x[:, 0])
    far = (Observation("t", "f", 5.0, 0.01),)         # |5 - x| / 0.1 > 40 everywhere
    lines = []
    calls = []

    def simulate(k, u):
        calls.append(k)
        return {"f": u[:, 0]}, True

    match = history_match(simulate, LINE, far, lambda k: 4, waves=5, sample_m=5, log=lines.append)
    assert calls == [1, 2] and match.exhausted and [w.fraction for w in match.waves] == [0.0, 0.0]
    assert match.waves[1].focus == "nothing is left: the least implausible 62.50% of the space"   # 20 of 32
    assert lines[-1].startswith("wave 2: nothing is left after a wave in the least implausible part")
    for waves in (1, 2):          # the waves asked for, all made: not stopped early
        match = history_match(simulate, LINE, far, lambda k: 4, waves=waves, sample_m=5, log=lambda _: None)
        assert len(match.waves) == waves and match.exhausted is False
    missing = history_match(lambda k, u: ({"f": u[:, 0]}, False), LINE, far, lambda k: 4, waves=3, sample_m=5,
                            log=lines.append)
    assert len(missing.waves) == 1 and missing.waves[0].complete is False and missing.exhausted is False
    assert lines[-1] == "wave 1: some runs are missing; later waves wait for them"


#: twelve sample points on a line, x = i / 12, with a categorical second coordinate (level 0 of 2)
SAMPLE = np.column_stack([np.arange(12) / 12, np.full(12, 0.1)])
TWO = Space(("x", "k"), (0, 2))


def test_a_refocused_wave_by_hand():
    # ten of twelve not ruled out (POOL x n = 10): the region itself; the least implausible, x = 3/12,
    # first, then the farthest of the region from it, x = 9/12; the level snapped to 0.25
    score = np.array([1, 1, 1, 0, 1, 1, 1, 1, 1, 1, 5, 5], dtype=float)
    wave = history._refocused(TWO, SAMPLE, score, 3.0, 2, 4)
    assert wave.number == 4 and wave.focus == "the region not ruled out"
    assert wave.design.tolist() == [[0.25, 0.25], [0.75, 0.25]]
    # three left (0, 1 and 3; 10 is at the cut-off, ruled out), fewer than ten: the ten least
    # implausible, 3, 0, 1, 10, 2, 4, ..., 8 (ties in sample order), 10/12 of the sample; from x = 3/12
    # the farthest is x = 10/12
    score = np.array([1, 2, 4, 0.5, 6, 6, 6, 6, 6, 6, 3, 9], dtype=float)
    wave = history._refocused(TWO, SAMPLE, score, 3.0, 2, 2)
    assert wave.focus == "the 3 sample points not ruled out and the least implausible others, 83.33% of the space"
    assert wave.design.tolist() == [[0.25, 0.25], [10 / 12, 0.25]]
    # none left: the same ten
    wave = history._refocused(TWO, SAMPLE, score + 3, 3.0, 2, 2)
    assert wave.focus == "nothing is left: the least implausible 83.33% of the space"
    assert wave.design.tolist() == [[0.25, 0.25], [10 / 12, 0.25]]


# --- sensitivity --------------------------------------------------------------------------------


def test_the_sobol_wrapper_passes_its_problem_and_reads_salibs_answer(monkeypatch):
    seen = {}

    def sample(problem, n, calc_second_order=True, seed=None):
        seen["sample"] = (problem, n, calc_second_order, seed)
        return np.tile(np.linspace(0.0, 1.0, 4)[:, None], (1, 2))

    def analyze(problem, y, calc_second_order=True, num_resamples=100, conf_level=0.95, seed=None):
        seen["analyze"] = (problem, y, calc_second_order, num_resamples, conf_level, seed)
        return {"S1": [0.6, 0.1], "S1_conf": [0.01, 0.02], "ST": [0.8, 0.3], "ST_conf": [0.03, 0.04]}

    monkeypatch.setattr(sensitivity.sobol_sample, "sample", sample)
    monkeypatch.setattr(sensitivity.sobol_analyze, "analyze", analyze)
    # the constant output first: the outputs after it are still analysed
    got = sensitivity.sobol_indices(lambda x: {"flat": np.ones(len(x)), "y": (3 * x[:, 0]).astype(int)},
                                    ("a", "b"), m=3, seed=5, resamples=7)
    problem = {"num_vars": 2, "names": ["a", "b"], "bounds": [[0.0, 1.0], [0.0, 1.0]]}
    assert seen["sample"] == (problem, 8, False, 5)                 # 2**3 base samples
    p, y, second, resamples, level, seed = seen["analyze"]
    assert p == problem and (second, resamples, level, seed) == (False, 7, 0.95, 5)
    # floor(3 x0) at x0 = 0, 1/3, 2/3, 1 (an integer output), handed over as floats
    assert y.dtype == float and y.tolist() == [0.0, 1.0, 2.0, 3.0]
    y = got["y"]
    assert y.names == ("a", "b") and y.first.tolist() == [0.6, 0.1] and y.first_conf.tolist() == [0.01, 0.02]
    assert y.total.tolist() == [0.8, 0.3] and y.total_conf.tolist() == [0.03, 0.04]
    # a constant output: nothing to apportion, NaN everywhere (SALib is not asked)
    flat = got["flat"]
    assert all(np.isnan(a).all() and len(a) == 2 for a in (flat.first, flat.first_conf, flat.total, flat.total_conf))
    with pytest.raises(dataclasses.FrozenInstanceError):          # indices once computed do not change
        y.first = np.zeros(2)
    sensitivity.sobol_indices(lambda x: {"y": x[:, 0]}, ("a", "b"))
    assert seen["sample"][1:] == (4096, False, 0) and seen["analyze"][3:] == (200, 0.95, 0)
