"""What decides none of a run's numbers (coupling/run/output.py OUTPUT_ONLY): a run made under another
name, with other snapshots or checkpoints, has the same numbers bit for bit, and is known as such."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import pytest

from llpmodel.coupling.cases.runcase import CASES_DIR, load_run_case
from llpmodel.coupling.run.coupledrun import run_coupled
from llpmodel.coupling.run.output import complete_run, same_numbers

NUMBERS = ("bow_x_um", "centroid_x_um", "per_cycle", "per_cycle_bow_um", "polarity", "newton", "stress_readings",
           "bow_displacement_um")


@pytest.fixture(scope="module")
def made(tmp_path_factory) -> tuple:
    """The wild type for half an hour on a coarse mesh, as the file has it (8 snapshots) and as another run
    would name and write it (1 snapshot, checkpoints every 3 cycles)."""
    root = tmp_path_factory.mktemp("output_only")
    case = load_run_case(CASES_DIR / "run" / "wt.toml").with_overrides(hours=0.5, mesh_size=4.0)
    other = replace(case, name="wt-0", description="another sheet's run", snapshots=1, checkpoint_every=3)
    run_coupled(case, root / "a", progress=False, use_cache=False)
    run_coupled(other, root / "b", progress=False, use_cache=False)
    return case, other, root / "a" / "wt", root / "b" / "wt-0"


def test_name_snapshots_and_checkpoints_leave_every_number_alone(made) -> None:
    _, _, a, b = made
    sa, sb = (json.loads((f / "summary.json").read_text()) for f in (a, b))
    assert all(k in sa for k in NUMBERS)
    assert {k: sa[k] for k in NUMBERS} == {k: sb[k] for k in NUMBERS}


def test_a_run_with_the_same_numbers_is_known_as_such_and_only_then(made, tmp_path: Path) -> None:
    case, other, a, b = made
    assert same_numbers(other, a) and same_numbers(case, b)
    # complete_run asks for the very configuration: another name or output is another run's folder
    assert complete_run(case, a.parent) and not complete_run(other, a.parent / "..")
    assert not same_numbers(case, b, ignore=())
    seeded = replace(other, mech=replace(other.mech, seed=other.mech.seed + 1))
    assert not same_numbers(seeded, a)
    assert not same_numbers(case, tmp_path / "nothing")
    # a failed run, or one made by other physics code, has other numbers
    for key, value in (("summary.json", "status"), ("versions.json", "physics_code")):
        copy = tmp_path / key / "wt"
        copy.mkdir(parents=True)
        for f in a.iterdir():
            if f.suffix == ".json":
                (copy / f.name).write_text(f.read_text())
        data = json.loads((copy / key).read_text())
        data[value] = "failed" if value == "status" else "0" * 16
        (copy / key).write_text(json.dumps(data))
        assert not same_numbers(other, copy)
