"""The one reader of the run limits (coupling/limits.py): the defaults the README and docs state,
the smallest setting accepted, and where a count stops fitting.  Pins for the mutation run."""

from __future__ import annotations

import pytest

from llpmodel.coupling.limits import LIMITS, LimitError, excess, limit


@pytest.fixture(autouse=True)
def _no_settings(monkeypatch) -> None:
    for setting in LIMITS:
        monkeypatch.delenv(setting, raising=False)


def test_the_defaults_are_the_documented_ones() -> None:
    # README "Limits": 10,000,000 steps, 1,000 snapshots, 1,000,000 triangles, 1,000,000 bytes of a file,
    # 1,000 design points of a calibration, 10 s for a scheduler to answer
    assert {s: limit(s) for s in LIMITS} == {"LLP_MAX_STEPS": 10_000_000, "LLP_MAX_SNAPSHOTS": 1_000,
                                             "LLP_MAX_TRIANGLES": 1_000_000, "LLP_MAX_CASE_BYTES": 1_000_000,
                                             "LLP_MAX_DESIGN_POINTS": 1_000, "LLP_SCHEDULER_TIMEOUT": 10}


@pytest.mark.parametrize("raw, value", [("1", 1), ("1e0", 1), ("2", 2), ("5e6", 5_000_000), ("1000", 1000)])
def test_a_whole_number_from_one_up_is_accepted_in_either_form(raw: str, value: int, monkeypatch) -> None:
    monkeypatch.setenv("LLP_MAX_SNAPSHOTS", raw)
    assert limit("LLP_MAX_SNAPSHOTS") == value and type(limit("LLP_MAX_SNAPSHOTS")) is int


@pytest.mark.parametrize("raw", ["0", "0.5", "-1", "1.5", "nan", "inf", "", "many"])
def test_anything_else_is_refused_naming_the_setting_and_its_value(raw: str, monkeypatch) -> None:
    monkeypatch.setenv("LLP_MAX_SNAPSHOTS", raw)
    with pytest.raises(LimitError) as refused:
        limit("LLP_MAX_SNAPSHOTS")
    assert str(refused.value) == (f"$LLP_MAX_SNAPSHOTS = {raw!r}: must be a whole number >= 1, such as 5000000 "
                                  "or 5e6 (default 1,000)")


def test_a_count_fits_up_to_the_limit_and_not_one_past_it(monkeypatch) -> None:
    monkeypatch.setenv("LLP_MAX_SNAPSHOTS", "1")
    assert excess(1, "snapshots", "LLP_MAX_SNAPSHOTS") is None
    assert excess(2, "snapshots", "LLP_MAX_SNAPSHOTS") == (
        "2 snapshots, past the limit of 1 (LLP_MAX_SNAPSHOTS: the series of a longer run may not fit in memory; "
        "set it higher to run this)")
    monkeypatch.delenv("LLP_MAX_SNAPSHOTS")
    assert excess(1_000, "snapshots", "LLP_MAX_SNAPSHOTS") is None
    assert excess(1_001, "snapshots", "LLP_MAX_SNAPSHOTS").startswith("1e+03 snapshots, past the limit of 1,000 ")


def test_a_bad_setting_is_the_reason_given(monkeypatch) -> None:
    monkeypatch.setenv("LLP_MAX_STEPS", "0")
    assert excess(1, "steps", "LLP_MAX_STEPS") == ("$LLP_MAX_STEPS = '0': must be a whole number >= 1, such as "
                                                   "5000000 or 5e6 (default 10,000,000)")
