"""The ``[sdf1]`` table of a coupled case (coupling/cases/sdf1case.py): defaults, and every bad key refused in
one line (exit 2, nothing written)."""

from __future__ import annotations

from pathlib import Path

import pytest

from llpmodel.coupling.cases.runcase import CASES_DIR, load_run_case
from llpmodel.coupling.cases.sdf1case import DEFAULTS, KEYS
from llpmodel.coupling.cli import main

GOOD = (CASES_DIR / "sdf1" / "wt.toml").read_text()


def _with(key: str, value: str) -> str:
    """The wild-type SDF-1 case with ``key = value`` in its [sdf1] table."""
    lines = [line for line in GOOD.splitlines() if not line.startswith(f"{key} =")]
    text = "\n".join(lines) + "\n"
    return text.replace("[sdf1]", f"[sdf1]\n{key} = {value}", 1)


BAD = {
    "unknown key": (_with("k12", '"1 1/s"'), "sdf1.k12"),
    "D zero": (_with("D", '"0 um^2/s"'), "sdf1.D = '0 um^2/s': must be positive"),
    "D without unit": (_with("D", "1.0"), "sdf1.D = 1.0"),
    "supply negative": (_with("supply", '"-1e-5 1/s"'), "sdf1.supply = '-1e-5 1/s': must be >= 0"),
    "k7 wrong unit": (_with("k7", '"1e-4 um"'), "sdf1.k7 = '1e-4 um': unit 'um' is not a rate"),
    "k4 not finite": (_with("k4", '"inf 1/s"'), "sdf1.k4 = 'inf 1/s'"),
    "level above 1": (_with("level", "1.5"), "sdf1.level = 1.5"),
    "initial negative": (_with("initial", "-0.1"), "sdf1.initial = -0.1"),
    "initial above 1": (_with("initial", "1.5"), "sdf1.initial = 1.5"),
    "margin zero": (_with("margin", '"0 um"'), "sdf1.margin = '0 um': must be positive"),
    "stripe narrower than the LLP": (_with("width", '"50 um"'), "sdf1.width = '50 um': must be at least the LLP's width"),
    "mesh size zero": (_with("mesh_size", '"0 um"'), "sdf1.mesh_size = '0 um'"),
    "grid past the limit": (_with("mesh_size", '"0.05 um"'), "cells of the stripe's grid, past the limit"),
    "unknown reading": (_with("reading", '"gradient"'), "sdf1.reading = 'gradient': must be one of strain"),
    "threshold above 1": (_with("threshold", "2"), "sdf1.threshold = 2"),
    "tolerance zero": (_with("tolerance", "0"), "sdf1.tolerance = 0"),
    "tolerance above 1": (_with("tolerance", "1.5"), "sdf1.tolerance = 1.5"),
    "width negative": (_with("width", '"-10 um"'), "sdf1.width = '-10 um': must be positive"),
    "not a table": ("sdf1 = 3\n" + GOOD.split("[sdf1]")[0], "sdf1 = 3: must be a table"),
}


def test_every_key_has_a_bad_value_refused() -> None:
    assert KEYS == {k for k in KEYS for _, expected in BAD.values() if f"sdf1.{k} = " in expected}


@pytest.mark.parametrize("name", sorted(BAD))
def test_a_bad_sdf1_table_is_one_line_exit_2_and_no_output(name: str, tmp_path: Path,
                                                            capsys: pytest.CaptureFixture) -> None:
    text, expected = BAD[name]
    path = tmp_path / "case.toml"
    path.write_text(text)
    out = tmp_path / "runs"
    assert main(["run", str(path), "--out", str(out), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("llp: error: "), err
    assert str(path) in err and expected in err, err
    assert not out.exists()


def test_an_empty_table_takes_every_default_and_no_table_is_no_sdf1(tmp_path: Path) -> None:
    path = tmp_path / "case.toml"
    path.write_text(GOOD.split("[sdf1]")[0] + "[sdf1]\n")
    case = load_run_case(path)
    explicit = load_run_case(CASES_DIR / "sdf1" / "wt.toml")
    assert case.sdf1 == explicit.sdf1
    assert case.sdf1.reading == DEFAULTS["reading"] and case.sdf1.coefficients.k7 == pytest.approx(2.8e-4)
    path.write_text(GOOD.split("[sdf1]")[0])
    assert load_run_case(path).sdf1 is None


def test_s_steps_start_at_a_minute_or_the_window_and_never_pass_it() -> None:
    from dataclasses import FrozenInstanceError

    from llpmodel.chem.stepping import StepControl

    cfg = load_run_case(CASES_DIR / "sdf1" / "wt.toml").sdf1
    assert cfg.control(600.0) == StepControl(dt_initial=60.0, dt_max=600.0, tolerance=cfg.tolerance)
    assert cfg.control(30.0) == StepControl(dt_initial=30.0, dt_max=30.0, tolerance=cfg.tolerance)
    with pytest.raises(FrozenInstanceError):
        cfg.threshold = 0.1
