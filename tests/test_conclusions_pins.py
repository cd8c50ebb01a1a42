"""The five conclusions at their thresholds (coupling/studies/conclusions.py): each criterion on numbers
placed exactly at its boundary and just past it, and the verdicts' words, as Sec. 3.2-4 of the
paper read them (the words and factors are in the module's docstring)."""

from __future__ import annotations

from dataclasses import replace

import pytest

from llpmodel.coupling.studies import conclusions as C
from llpmodel.coupling.studies.conclusions import Estimate, Verdict


def est(d: float | None, stress: float | None = 500.0, polarity: float | None = None,
        low: float | None = None, high: float | None = None) -> Estimate:
    return Estimate(d, None if d is None else (low if low is not None else d, high if high is not None else d),
                    stress, polarity, 1)


#: every conclusion holds on these; each test moves a few numbers
BASE = {"wt": est(2000, 500, 2.0), "dkk1": est(2400, 600, 3.0), "apc": est(400, 1000), "su5402": est(500, 900),
        "leaders_r18": est(600), "leaders_r17_r18": est(800), "leaders_r16_r18": est(1000),
        "leaders_front": est(1900), "reversed_r1": est(600), "reversed_r1_r2": est(800),
        "reversed_r1_r3": est(1000), "reversed_r1_r5": est(1900)}


def holds(test, **change) -> bool | None:
    return test({**BASE, **change}).holds


def test_the_thresholds_are_the_papers_words_read_once() -> None:
    assert (C.FAR, C.MUCH, C.CLOSE, C.SAME, C.POLARITY_H) == (2.0, 0.5, 0.2, 0.1, 0.5)
    assert all(test(BASE).holds is True for test in C.CONCLUSIONS.values())


def test_far_more_is_at_least_twice_the_farther_uncoordinated() -> None:
    assert holds(C.migration_order, wt=est(1000), su5402=est(500))           # exactly 2x SU5402
    assert not holds(C.migration_order, wt=est(999), su5402=est(500))
    assert not holds(C.migration_order, dkk1=est(999), su5402=est(500), wt=est(5000))     # the nearer of wt, dkk1
    assert not holds(C.migration_order, apc=est(1001))                         # the farther of apc, SU5402
    v = C.migration_order({**BASE, "wt": est(1000)})
    assert v.numbers == "wt 1000, dkk1 2400 against apc 400, SU5402 500 µm: 2.00x (needs 2x)"


def test_coordinated_migration_is_at_strictly_lower_stress() -> None:
    assert not holds(C.stress_order, dkk1=est(2400, 900))                    # dkk1 as stressed as SU5402
    assert holds(C.stress_order, dkk1=est(2400, 899))
    assert not holds(C.stress_order, wt=est(2000, 950))                      # above SU5402's 900
    assert C.stress_order(BASE).numbers == "wt 500, dkk1 600 against apc 1000, SU5402 900 Pa"
    # another reading of the stress decides instead of the estimates' own
    other = {"wt": 100.0, "dkk1": 950.0, "apc": 1000.0, "su5402": 900.0}
    assert C.stress_order(BASE, other).holds is False
    assert C.stress_order(BASE, {**other, "dkk1": 200.0}).holds is True
    v = C.stress_order(BASE, {**other, "apc": None})
    assert v.holds is None and v.numbers == "no stress for apc"
    missing = {k: e for k, e in BASE.items() if k != "su5402"}
    assert C.stress_order(missing).holds is None and C.stress_order(missing, other).numbers == "no stress for su5402"
    assert C.stress_order({**BASE, "wt": est(2000, None)}).numbers == "no stress for wt"


def test_leader_rows_at_each_of_their_four_bounds() -> None:
    rows = C.leader_rows
    assert not holds(rows, leaders_r18=est(500))                               # not above SU5402 (500)
    assert holds(rows, leaders_r18=est(501))
    assert not holds(rows, leaders_r18=est(1000), leaders_r17_r18=est(1100), leaders_r16_r18=est(1200))  # 0.5 wt
    assert holds(rows, leaders_r18=est(999), leaders_r17_r18=est(1100), leaders_r16_r18=est(1200))
    assert not holds(rows, leaders_r17_r18=est(1000))                          # equal to r16-r18: adds nothing
    assert not holds(rows, leaders_r17_r18=est(1100))                          # beyond r16-r18
    assert not holds(rows, leaders_front=est(1000))                            # equal to r16-r18
    assert holds(rows, leaders_front=est(2390)) and not holds(rows, leaders_front=est(2410))   # wt + 19.5 %, 20.5 %
    assert holds(rows, leaders_front=est(1610)) and not holds(rows, leaders_front=est(1590))   # wt - 19.5 %, 20.5 %
    v = rows({**BASE, "leaders_r18": est(450), "leaders_front": est(2500)})
    assert v.numbers == ("r18 450, r17-18 800, r16-18 1000, r14-18 2500; wt 2000, max(apc, SU5402) 500 µm; "
                         "not: r18 > uncoordinated, r14-r18 within 20% of wt")
    assert rows(BASE).numbers.endswith("max(apc, SU5402) 500 µm")


def test_reversed_polarity_within_a_tenth_of_the_normal_rows() -> None:
    rev = C.reversed_polarity
    assert holds(rev, reversed_r1_r2=est(879)) and not holds(rev, reversed_r1_r2=est(881))     # 800 x 1.1
    assert holds(rev, reversed_r1_r2=est(721)) and not holds(rev, reversed_r1_r2=est(719))     # 800 x 0.9
    assert not holds(rev, reversed_r1=est(700))              # each pair on its own: r1 against r18 (600)
    assert not holds(rev, reversed_r1_r5=est(1600))          # the last pair too
    v = rev({**BASE, "reversed_r1": est(660), "reversed_r1_r3": est(900)})
    assert v.numbers == "reversed / normal for 1, 2, 3, 5 rows: 1.10, 1.00, 0.90, 1.00 (needs 1 ± 0.1)"


def test_polarity_about_two_hours_and_dkk1_about_an_hour_later() -> None:
    pol = C.polarity_times
    assert holds(pol, wt=est(2000, 500, 2.5), dkk1=est(2400, 600, 3.5))            # both at the edge
    assert holds(pol, wt=est(2000, 500, 1.5), dkk1=est(2400, 600, 3.0))            # dkk1 1.5 h later
    assert not holds(pol, wt=est(2000, 500, 2.51), dkk1=est(2400, 600, 3.51))
    assert not holds(pol, wt=est(2000, 500, 1.49), dkk1=est(2400, 600, 2.49))
    assert not holds(pol, dkk1=est(2400, 600, 3.51))                                # 1.51 h after wt
    assert not holds(pol, dkk1=est(2400, 600, 2.49))                                # 0.49 h after wt
    assert not holds(pol, wt=est(2000, 500, None)) and not holds(pol, dkk1=est(2400, 600, None))
    assert pol(BASE).numbers == "wt 2.00 h, dkk1 3.00 h"
    assert pol({**BASE, "wt": est(2000, 500, None)}).numbers == "wt never, dkk1 3.00 h"
    assert pol({**BASE, "dkk1": est(2400, 600, None)}).numbers == "wt 2.00 h, dkk1 never"
    assert pol({k: e for k, e in BASE.items() if k != "wt"}).holds is None
    assert pol({**BASE, "wt": replace(BASE["wt"], ran=0)}).holds is None
    assert pol({**BASE, "dkk1": replace(BASE["dkk1"], ran=0)}).numbers == "wt or dkk1 not run"


def test_a_conclusion_missing_a_number_is_undecided_and_says_why() -> None:
    gone = {k: e for k, e in BASE.items() if k != "apc"}
    v = C.migration_order(gone)
    assert v.holds is None and v.numbers == "no distance for apc" and v.word == "n/a"
    failed = {**BASE, "dkk1": replace(est(None), failed="step 9: Newton failed"), "leaders_r18": est(None)}
    assert C.migration_order(failed).numbers == "no distance for dkk1 (dkk1: step 9: Newton failed)"
    assert C.leader_rows(failed).numbers == "no distance for leaders_r18"
    assert C.reversed_polarity({**failed, "reversed_r1": replace(est(None), failed="x")}).numbers == (
        "no distance for leaders_r18, reversed_r1 (reversed_r1: x)")
    assert C.reversed_polarity({k: e for k, e in BASE.items() if k != "reversed_r1_r5"}).holds is None


def test_a_verdict_is_seed_robust_only_if_it_holds_at_every_corner_of_the_ranges() -> None:
    # dkk1 between 990 and 1010 against SU5402 500: the 2x verdict turns inside the range
    v = C.migration_order({**BASE, "dkk1": est(1010, low=990, high=1010)})
    assert v.holds and not v.seed_robust and v.word == "holds (not at every seed)"
    assert C.migration_order({**BASE, "dkk1": est(1010, low=1000, high=1020)}).seed_robust
    # SU5402 itself spread: at its top (510) dkk1's 1010 is short of 2x
    assert not C.migration_order({**BASE, "dkk1": est(1010), "su5402": est(500, low=490, high=510)}).seed_robust
    no_range = {**BASE, "dkk1": Estimate(2400, None, 600, 3.0, 1)}           # one seed: its distance alone
    assert C.migration_order(no_range).seed_robust and C.migration_order(no_range).holds
    r = C.leader_rows({**BASE, "leaders_front": est(1900, low=1500, high=1900)})
    assert r.holds and not r.seed_robust
    rev = C.reversed_polarity({**BASE, "reversed_r1": est(600, low=500, high=600)})
    assert rev.holds and not rev.seed_robust
    assert C.reversed_polarity(BASE).seed_robust and C.leader_rows(BASE).seed_robust
    assert Verdict(False, "", False).word == "fails (not at every seed)" and Verdict(True, "").word == "holds"
    assert Verdict(None, "").word == "n/a" and Verdict(False, "").word == "fails"


def test_an_estimate_defaults_to_one_run_and_no_other_readings() -> None:
    e = Estimate(1.0, None, 2.0, None, 1)
    assert e.failed == "" and e.ran and e.stresses == {}


def test_estimates_and_verdicts_cannot_be_changed_once_made() -> None:
    import dataclasses

    with pytest.raises(dataclasses.FrozenInstanceError):
        BASE["wt"].distance = 1.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        Verdict(True, "").holds = False
