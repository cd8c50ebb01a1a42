"""The paper's five conclusions as tests on a set of runs (Sec. 3.2, 3.3 and 4).

Each conclusion is read from the paper's own words into a criterion fixed
here, before any robustness run was made, and never tuned to the runs:

1. "wt and dkk1 migrate far more than apc and SU5402" (Fig. 4):
   min(wt, dkk1) >= FAR x max(apc, SU5402).
2. "efficient (coordinated) migration coincides with low mean stress":
   max(stress wt, dkk1) < min(stress apc, SU5402), the ordering of Fig. 4.
3. Leader rows (Fig. 5): r18 alone moves more than the uncoordinated apc and
   SU5402 but "much smaller" than wt (r18 < MUCH x wt); each added row adds
   distance (r18 < r17-r18 < r16-r18 < r14-r18); the front rows r14-r18 are
   "very close" to wt (within CLOSE).
4. Reversed polarity gives "the same conclusions": every reversed
   configuration within SAME of the normal one with as many leader rows.
5. The wild type polarises "about 2 h" after the start (within POLARITY_H
   of 2 h) and dkk1 "about 1 h" later (between 1 -/+ POLARITY_H h later).

A conclusion takes per experiment an :class:`Estimate` (the day's distance
and mean stress, their spread over seeds, the polarity time) and returns a
:class:`Verdict`: holds or not, with the numbers that decide it.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

#: "far more" (conclusion 1): at least this factor
FAR = 2.0
#: "much smaller" (conclusion 3): less than this fraction of the wild type
MUCH = 0.5
#: "very close" (conclusion 3): within this relative difference
CLOSE = 0.2
#: "the same" (conclusion 4): within this relative difference
SAME = 0.1
#: "about" a time (conclusion 5), hours either side
POLARITY_H = 0.5

LEADERS = ("leaders_r18", "leaders_r17_r18", "leaders_r16_r18", "leaders_front")
REVERSED = ("reversed_r1", "reversed_r1_r2", "reversed_r1_r3", "reversed_r1_r5")
UNCOORDINATED = ("apc", "su5402")


@dataclass(frozen=True)
class Estimate:
    """One experiment under one reading: day distance (µm) and mean stress (Pa), mean and range over
    seeds; the polarity time (h, None: never); None for a quantity whose runs failed."""

    distance: float | None
    distance_range: tuple[float, float] | None
    stress: float | None
    polarity_h: float | None
    seeds: int                  # complete runs behind the distance and stress
    failed: str = ""            # why a run of it failed, if one did
    #: runs whose summary was read (0: none made yet, so not even the polarity is known)
    ran: int = 1
    #: the other mean-stress readings of ledger S1 (Pa), by name
    stresses: Mapping[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class Verdict:
    holds: bool | None          # None: not decidable (a run it needs failed)
    numbers: str
    #: False when the verdict flips within the seeds' ranges of the distances it compares
    seed_robust: bool = True

    @property
    def word(self) -> str:
        word = {True: "holds", False: "fails", None: "n/a"}[self.holds]
        return word if self.seed_robust else f"{word} (not at every seed)"


def _fmt(x: float | None) -> str:
    return "n/a" if x is None else f"{x:.0f}"


def _missing(e: Mapping[str, Estimate], names: tuple[str, ...], field: str) -> Verdict | None:
    bad = [n for n in names if n not in e or getattr(e[n], field) is None]
    if bad:
        why = "; ".join(f"{n}: {e[n].failed}" for n in bad if n in e and e[n].failed)
        return Verdict(None, f"no {field} for {', '.join(bad)}" + (f" ({why})" if why else ""))
    return None


def _extremes(e: Mapping[str, Estimate], test: Callable[[Mapping[str, float]], bool],
              names: tuple[str, ...]) -> bool:
    """Whether ``test`` gives one answer at every corner of the seeds' distance ranges."""
    from itertools import product

    corners = product(*[(e[n].distance_range or (e[n].distance,) * 2) for n in names])
    return len({test(dict(zip(names, c))) for c in corners}) == 1


def migration_order(e: Mapping[str, Estimate]) -> Verdict:
    names = ("wt", "dkk1", *UNCOORDINATED)
    if (miss := _missing(e, names, "distance")):
        return miss
    d = {n: e[n].distance for n in names}

    def test(d: Mapping[str, float]) -> bool:
        return min(d["wt"], d["dkk1"]) >= FAR * max(d["apc"], d["su5402"])

    ratio = min(d["wt"], d["dkk1"]) / max(d["apc"], d["su5402"])
    return Verdict(test(d), f"wt {_fmt(d['wt'])}, dkk1 {_fmt(d['dkk1'])} against apc {_fmt(d['apc'])}, "
                   f"SU5402 {_fmt(d['su5402'])} µm: {ratio:.2f}x (needs {FAR:g}x)", _extremes(e, test, names))


def stress_order(e: Mapping[str, Estimate], stress: Mapping[str, float | None] | None = None) -> Verdict:
    """``stress``: another reading of the mean stress per experiment (ledger S1), else the estimates'."""
    names = ("wt", "dkk1", *UNCOORDINATED)
    s = {n: (stress[n] if stress is not None else e[n].stress) if n in e else None for n in names}
    bad = [n for n in names if s[n] is None]
    if bad:
        return Verdict(None, f"no stress for {', '.join(bad)}")
    holds = max(s["wt"], s["dkk1"]) < min(s["apc"], s["su5402"])
    return Verdict(holds, f"wt {_fmt(s['wt'])}, dkk1 {_fmt(s['dkk1'])} against apc {_fmt(s['apc'])}, "
                          f"SU5402 {_fmt(s['su5402'])} Pa")


def leader_rows(e: Mapping[str, Estimate]) -> Verdict:
    names = ("wt", *UNCOORDINATED, *LEADERS)
    if (miss := _missing(e, names, "distance")):
        return miss

    def parts(d: Mapping[str, float]) -> dict[str, bool]:
        r = [d[n] for n in LEADERS]
        return {"r18 > uncoordinated": r[0] > max(d["apc"], d["su5402"]),
                f"r18 < {MUCH:g} wt": r[0] < MUCH * d["wt"],
                "rows add distance": all(a < b for a, b in zip(r, r[1:])),
                f"r14-r18 within {CLOSE:.0%} of wt": abs(r[3] / d["wt"] - 1) <= CLOSE}

    d = {n: e[n].distance for n in names}
    p = parts(d)
    failing = [k for k, ok in p.items() if not ok]
    numbers = (f"r18 {_fmt(d[LEADERS[0]])}, r17-18 {_fmt(d[LEADERS[1]])}, r16-18 {_fmt(d[LEADERS[2]])}, "
               f"r14-18 {_fmt(d[LEADERS[3]])}; wt {_fmt(d['wt'])}, max(apc, SU5402) "
               f"{_fmt(max(d['apc'], d['su5402']))} µm" + (f"; not: {', '.join(failing)}" if failing else ""))
    return Verdict(not failing, numbers, _extremes(e, lambda x: all(parts(x).values()), names))


def reversed_polarity(e: Mapping[str, Estimate]) -> Verdict:
    names = (*LEADERS, *REVERSED)
    if (miss := _missing(e, names, "distance")):
        return miss

    def test(d: Mapping[str, float]) -> bool:
        return all(abs(d[r] / d[n] - 1) <= SAME for n, r in zip(LEADERS, REVERSED))

    d = {n: e[n].distance for n in names}
    ratios = ", ".join(f"{d[r] / d[n]:.2f}" for n, r in zip(LEADERS, REVERSED))
    return Verdict(test(d), f"reversed / normal for 1, 2, 3, 5 rows: {ratios} (needs 1 ± {SAME:g})",
                   _extremes(e, test, names))


def polarity_times(e: Mapping[str, Estimate]) -> Verdict:
    if any(n not in e or not e[n].ran for n in ("wt", "dkk1")):
        return Verdict(None, "wt or dkk1 not run")
    wt, dkk1 = e["wt"].polarity_h, e["dkk1"].polarity_h
    holds = (wt is not None and abs(wt - 2.0) <= POLARITY_H and dkk1 is not None
             and abs(dkk1 - wt - 1.0) <= POLARITY_H)
    words = "wt " + ("never" if wt is None else f"{wt:.2f} h") + ", dkk1 " + (
        "never" if dkk1 is None else f"{dkk1:.2f} h")
    return Verdict(holds, words)


#: column title and test of each conclusion, in the paper's order
CONCLUSIONS: dict[str, Callable[[Mapping[str, Estimate]], Verdict]] = {
    "1. wt, dkk1 far beyond apc, SU5402": migration_order,
    "2. coordinated at low stress": stress_order,
    "3. leader rows": leader_rows,
    "4. reversed = normal": reversed_polarity,
    "5. polarity 2 h, dkk1 1 h later": polarity_times,
}
