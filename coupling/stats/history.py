"""History matching in waves (Craig et al. 1997; Vernon et al. 2010; Andrianakis et al. 2015).

For a target z of output j and an emulator of j with mean E(x) and variance
V_em(x), the implausibility of input x is

    I_j(x) = |z - E(x)| / sqrt(V_obs + V_disc + V_em(x) + max(V_sim, V_nugget)),

with V_obs + V_disc the target's observation and model-discrepancy variance,
V_em the emulator's variance about the simulator's mean, V_sim the simulator's
own variance (its scatter over seeds, measured by replicate runs) and V_nugget
the white noise the emulator was fitted with: the scatter of the runs about a
smooth mean, which holds the seed spread and also any structure too fine for
the runs to resolve; so the larger enters.  A point is
ruled out when max_j I_j(x) exceeds the cut-off (3: Pukelsheim's rule puts at
least 95 % of any unimodal distribution within 3 sd).  Wave k runs a design
in the region not ruled out by waves 1 .. k-1, fits emulators to every run so
far, and rules out more; the region's share of the cube is estimated on a
fixed Sobol' sample of it.  When nothing is left, the next wave is designed in
the least implausible part of the sample instead (said in its ``focus``), which
checks whether the emulators' error, not the model, ruled everything out.  A
point ruled out stays ruled out (the score is the largest implausibility of
any wave), so when nothing is left after that wave too, no later wave can
leave anything: the waves stop there, and say so.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np

from llpmodel.coupling.stats.design import Space, cube_sample, latin_hypercube, maximin
from llpmodel.coupling.stats.emulator import Emulator, Validation, validate

#: the fewest finite outputs an emulator is fitted to (fewer: the output is left unemulated, and
#: its targets rule nothing out in that wave, which the wave records)
MIN_RUNS = 3
#: a refocused wave draws its design from at least this many candidate points per design point
POOL = 5


@dataclass(frozen=True)
class Observation:
    """A target on the emulated scale: output name, value, observation + discrepancy variance."""

    name: str
    output: str
    z: float
    variance: float


@dataclass
class Wave:
    number: int
    design: np.ndarray
    focus: str
    emulators: dict[str, Emulator] = field(default_factory=dict)
    validation: dict[str, Validation] = field(default_factory=dict)
    #: the points of the cube sample still not ruled out after this wave, and their share
    kept: np.ndarray | None = None
    #: cumulative max implausibility over waves 1 .. this one, on the cube sample
    score: np.ndarray | None = None
    #: False when some of the wave's runs are missing (a call that did not run them)
    complete: bool = True
    #: outputs with too few finite values to emulate (every run of them failed, or never polarised)
    unemulated: list[str] = field(default_factory=list)

    @property
    def fraction(self) -> float:
        return float(self.kept.mean())


@dataclass
class Match:
    space: Space
    observations: tuple[Observation, ...]
    cutoff: float
    sample: np.ndarray
    waves: list[Wave]
    #: every run so far: unit coordinates and outputs
    u: np.ndarray
    y: dict[str, np.ndarray]
    noise: dict[str, float]
    #: the waves stopped before the number asked for because nothing was left (a wave with missing
    #: runs, which also stops them, is not complete instead)
    exhausted: bool = False


def implausibility(emulators: Mapping[str, Emulator], observations: tuple[Observation, ...],
                   noise: Mapping[str, float], u: np.ndarray) -> np.ndarray:
    """I_j(x) of every observation (columns) at every point of ``u`` (rows); NaN for an observation
    whose output has no emulator."""
    out = np.full((len(u), len(observations)), np.nan)
    cache: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for j, obs in enumerate(observations):
        if obs.output not in emulators:
            continue
        if obs.output not in cache:
            cache[obs.output] = emulators[obs.output].predict(u)
        mean, var = cache[obs.output]
        # the emulator's fitted white noise is the scatter its runs show about a smooth mean: the
        # simulator's own (the measured seed spread) and whatever structure the runs are too few to
        # resolve, which is the emulator's error; the larger of the two enters
        scatter = max(emulators[obs.output].noise, noise.get(obs.output, 0.0))
        out[:, j] = np.abs(obs.z - mean) / np.sqrt(obs.variance + var + scatter)
    return out


def worst(implausibilities: np.ndarray) -> np.ndarray:
    """Per point, the largest implausibility of the observations that have an emulator (0: none has)."""
    finite = np.isfinite(implausibilities)
    return np.where(finite, implausibilities, 0.0).max(axis=1) if implausibilities.shape[1] else \
        np.zeros(len(implausibilities))


def history_match(simulate: Callable[[int, np.ndarray], tuple[dict[str, np.ndarray], bool]], space: Space,
                  observations: tuple[Observation, ...], points: Callable[[int], int], waves: int,
                  cutoff: float = 3.0, seed: int = 0, holdout: int = 5, sample_m: int = 14,
                  noise: Callable[[], Mapping[str, float]] = dict,
                  log: Callable[[str], None] = print) -> Match:
    """Run ``waves`` waves.  ``simulate(wave, u)`` returns the outputs at the design ``u`` (NaN where a
    run failed) and whether every run exists; ``points(wave)`` the wave's design size; ``noise()``
    the simulator's variance per output, asked after each wave's runs.  Stops early after a wave
    whose runs are not all there, and after a wave designed where nothing was left that leaves
    nothing either (:attr:`Match.exhausted`)."""
    sample = cube_sample(space, sample_m, seed)
    u_all = np.empty((0, space.d))
    y_all: dict[str, np.ndarray] = {}
    done: list[Wave] = []
    score = np.zeros(len(sample))
    exhausted = False
    for k in range(1, waves + 1):
        n = points(k)
        if k == 1:
            wave = Wave(1, latin_hypercube(space, n, seed), "the whole input space")
        else:
            wave = _refocused(space, sample, score, cutoff, n, k)
        y, complete = simulate(k, wave.design)
        wave.complete = complete
        u_all = np.vstack([u_all, wave.design])
        y_all = {name: np.concatenate([y_all.get(name, np.empty(0)), v]) for name, v in y.items()}
        current = dict(noise())
        test = np.zeros(len(u_all), dtype=bool)
        test[len(u_all) - n:][::holdout] = True          # every holdout-th point of this wave's design
        for name, v in y_all.items():
            if np.isfinite(v).sum() < MIN_RUNS:
                wave.unemulated.append(name)
                continue
            if np.isfinite(v[~test]).sum() >= MIN_RUNS and np.isfinite(v[test]).any():
                wave.validation[name] = validate(space, u_all, v, test, seed)
            wave.emulators[name] = Emulator.fit(space, u_all, v, seed)
        score = np.maximum(score, worst(implausibility(wave.emulators, observations, current, sample)))
        wave.score, wave.kept = score.copy(), score < cutoff
        done.append(wave)
        log(f"wave {k}: {len(wave.design)} points ({wave.focus}); not ruled out: {wave.fraction:.3%} of the space")
        if not complete:
            log(f"wave {k}: some runs are missing; later waves wait for them")
            break
        if k < waves and not wave.kept.any() and len(done) > 1 and not done[-2].kept.any():
            log(f"wave {k}: nothing is left after a wave in the least implausible part of the space either, "
                f"and no later wave can bring a point back: stopping after {k} of {waves} waves")
            exhausted = True
            break
    return Match(space, observations, cutoff, sample, done, u_all, y_all, dict(noise()), exhausted)


def _refocused(space: Space, sample: np.ndarray, score: np.ndarray, cutoff: float, n: int, k: int) -> Wave:
    kept = np.flatnonzero(score < cutoff)
    if len(kept) >= POOL * n:
        pool, focus = kept, "the region not ruled out"
    else:
        pool = np.argsort(score, kind="stable")[:POOL * n]
        share = len(pool) / len(sample)
        focus = (f"nothing is left: the least implausible {share:.2%} of the space" if not len(kept) else
                 f"the {len(kept)} sample points not ruled out and the least implausible others, "
                 f"{share:.2%} of the space")
    best = int(np.argmin(score[pool]))
    chosen = pool[maximin(sample[pool], n, first=best)]
    return Wave(k, space.snapped(sample[chosen]), focus)
