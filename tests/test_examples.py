"""The scripts of examples/ run, at a reduced duration, and return what they draw (issue 24, item 4).

Each example's ``main`` is called as a reader would call it, only smaller: coupled runs of three
60-s cycles (the two solvers meeting every cycle, so that three minutes are whole meetings) on
a mechanics mesh of 3 µm (the chemistry's), the chemistry-only patterns for 15 minutes at the
cases' mesh; the chemistry, in both, with a step tolerance of 1e-2 instead of 1e-3 (its cost is
the small steps of its first minutes, which a shorter run would take too: 15 minutes then cost
20 s instead of 40, and the region means agree to 1e-3).  The numbers each example returns are
checked against the run's own summary, the files it wrote, or bounds from the equations.  The
module costs about 80 s on 2 nearly idle cores (78 s measured).
"""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"

#: three cycles of 60 s: the solvers meet every cycle, so that the run is whole meetings
HOURS = 0.05
SHORT = {"coupling.sync_interval": "60 s", "chem.solver.tolerance": 1e-2}
MESH = 3.0
STEPS = 3 * 10 + 1              # 10 mechanics steps a cycle (cases/mech/coordinated.toml), and t = 0
#: dc4/dt >= -Rc c4 F >= -Rc c4 (F <= 1, Rc = 2e-4 /s): c4 >= exp(-Rc t) however the cells read it
C4_FLOOR = np.exp(-2e-4 * HOURS * 3600.0)


def example(name: str) -> ModuleType:
    """The script examples/<name>.py as a module (examples/ is a folder of scripts, not a package)."""
    spec = importlib.util.spec_from_file_location(f"example_{name}", EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def drawn(path: Path) -> bool:
    return path.is_file() and path.suffix == ".png" and path.stat().st_size > 0


def test_every_example_is_listed_in_the_readme() -> None:
    scripts = {p.name for p in EXAMPLES.glob("*.py")}
    readme = (EXAMPLES / "README.md").read_text()
    assert len(scripts) == 7 and all(f"`{name}`" in readme for name in scripts)


def test_wild_type_bow_is_the_runs_own(tmp_path: Path) -> None:
    r = example("wild_type").main(hours=HOURS, out=tmp_path, mesh_size=MESH, overrides=SHORT)
    assert r["t_h"].shape == r["bow_um"].shape == (STEPS,)
    assert r["t_h"][0] == 0.0 and r["t_h"][-1] == pytest.approx(HOURS)
    assert r["bow_um"][0] == 0.0 and r["bow_um"][-1] == pytest.approx(r["bow_displacement_um"], rel=1e-12)
    assert r["per_cycle_bow_um"].sum() == pytest.approx(r["bow_displacement_um"], rel=1e-9)
    assert r["polarity_h"] is None             # three minutes: long before the wild type's 1.8 h
    assert np.abs(r["bow_um"]).max() > 0.5     # the uncoordinated cells move the bow back and forth
    assert drawn(r["figure"])


def test_a_polarised_dkk1_departs_from_the_printed_one_at_its_polarity_time(tmp_path: Path) -> None:
    r = example("dkk1_polarised").main(hours=HOURS, out=tmp_path, mesh_size=MESH, overrides=SHORT,
                                       polarity_time="120 s")
    printed, polarised = r["printed"], r["polarised"]
    assert printed["polarity_h"] is None and printed["polarity_source"] == "chemistry"
    assert polarised["polarity_h"] == pytest.approx(120.0 / 3600.0)
    assert polarised["polarity_source"].startswith("counterfactual")
    assert polarised["chemistry_polarity_h"] is None          # its own chemistry never polarises (C3)
    # one chemistry, one mechanics: the same bow until the polarity time; the step that ends there
    # is the wave's first
    before = r["t_h"] < 120.0 / 3600.0 - 1e-12
    assert before.sum() == 20
    np.testing.assert_array_equal(printed["bow_um"][before], polarised["bow_um"][before])
    assert np.abs(printed["bow_um"][~before] - polarised["bow_um"][~before]).max() > 0.5
    assert polarised["bow_displacement_um"] != printed["bow_displacement_um"]
    assert drawn(r["figure"])


def test_the_four_c4_readings_give_four_bows(tmp_path: Path) -> None:
    module = example("c4_readings")
    r = module.main(hours=HOURS, out=tmp_path, mesh_size=MESH, overrides=SHORT)
    readings = module.READINGS
    assert set(r["bow_um"]) == set(readings) and len(readings) == 4
    distances = [r["bow_displacement_um"][k] for k in readings]
    assert len(set(distances)) == 4
    for i, a in enumerate(readings):
        assert r["bow_um"][a].shape == (STEPS,)
        for b in readings[i + 1:]:
            assert not np.allclose(r["bow_um"][a], r["bow_um"][b], rtol=0, atol=1e-6), (a, b)
    c4 = r["c4_per_cycle"]
    assert np.all(c4["none"] == 1.0)
    for reading in ("per_cell", "llp_mean", "front_mean"):
        assert c4[reading].shape == (3,) and np.all((C4_FLOOR < c4[reading]) & (c4[reading] < 1.0)), reading
    assert drawn(r["figure"])


def test_the_ecm_sweep_table_is_its_run_folders(tmp_path: Path) -> None:
    module = example("ecm_sweep")
    r = module.main(hours=HOURS, out=tmp_path, mesh_size=MESH, overrides=SHORT)
    table = r["table"]
    assert len(table) == 3 and [row["status"] for row in table] == ["complete"] * 3
    assert len({row[module.KEY] for row in table}) == 3
    for row, e_pa, distance in zip(table, r["E_ecm_pa"], r["distance_um"]):
        folder = r["runs"] / row["name"]
        summary = json.loads((folder / "summary.json").read_text())
        config = json.loads((folder / "config.json").read_text())
        assert distance == row["distance_um"] == summary["bow_displacement_um"]
        assert config["mechanics"]["params"]["ecm"]["E"] == pytest.approx(e_pa * 1e-3)     # kPa inside
        assert config["mechanics"]["geometry"]["mesh_size"] == MESH and config["duration_s"] == HOURS * 3600.0
    assert len(set(r["distance_um"])) == 3
    assert drawn(r["figure"])


def test_fields_on_the_deformed_mesh_are_the_displacement_and_the_bow(tmp_path: Path) -> None:
    r = example("fields_on_deformed").main(hours=HOURS, out=tmp_path, mesh_size=MESH, overrides=SHORT)
    assert r["folder"] == tmp_path / "fields_on_deformed" / "wt" and (r["folder"] / "fields.xdmf").is_file()
    assert r["times_s"][-1] == pytest.approx(HOURS * 3600.0)
    assert {"displacement_um", "c4", "c4_active", "von_mises_kPa", "cell_id"} <= set(r["names"])
    u = r["displacement_um"]
    np.testing.assert_array_equal(r["deformed"] - r["points"], u)
    assert np.abs(u).max() > 0.1
    # the bow is the LLP's front tip on the migration axis: the reference point of largest x
    tip = np.argmax(r["points"][:, 0])
    assert r["points"][tip, 1] == pytest.approx(0.0, abs=1e-9)
    assert u[tip, 0] == pytest.approx(r["bow_displacement_um"], abs=1e-9)
    assert np.all((C4_FLOOR < r["c4"]) & (r["c4"] <= 1.0))
    assert drawn(r["figure"])


def test_only_the_wild_type_patterns_front_and_rear(tmp_path: Path) -> None:
    r = example("chemistry_patterns").main(hours=0.25, out=tmp_path, overrides={"solver.tolerance": 1e-2})
    means, contrast = r["means"], r["contrast"]
    assert set(means) == {"wt", "apc", "su5402", "dkk1"}
    # after 15 min the wild type already has the largest contrast of both, in Eq. 30's directions
    for species in ("c4", "c7"):
        assert contrast["wt"][species] > 0.01, species
        assert contrast["wt"][species] > 1.5 * max(contrast[e][species] for e in ("apc", "su5402", "dkk1"))
    # apc has no front and no rear; SU5402 has no FGF, so c4 stays at its start, 1
    assert abs(contrast["apc"]["c4"]) < 1e-3 and abs(contrast["apc"]["c7"]) < 2e-3
    assert means["su5402"]["c4_front"] == pytest.approx(1.0, abs=1e-12)
    assert means["su5402"]["c4_rear"] == pytest.approx(1.0, abs=1e-12)
    # the c4, c7 of dkk1 barely move: W dies within minutes (ledger C3)
    assert abs(contrast["dkk1"]["c4"]) < 1e-2 and means["dkk1"]["c7_front"] > 0.999
    assert all(t is None for t in r["polarity_h"].values())       # 15 min: long before any polarity
    assert drawn(r["figure"])


def test_the_sdf1_example_draws_the_gradient_it_ran(tmp_path: Path) -> None:
    r = example("sdf1_gradient").main(hours=HOURS, out=tmp_path, mesh_size=MESH, overrides=SHORT)
    n = round(HOURS * 3600 / 60) + 1                 # the meetings: t = 0 and one a cycle
    assert r["t_s"].shape == (n,) and r["S_axis"].shape == (n, r["x_axis"].size)
    assert np.all((0.0 <= r["S_axis"]) & (r["S_axis"] <= 1.0)) and r["S_axis"][0].min() == 1.0
    assert r["S_axis"][-1].min() < 1.0                   # the cells have begun to take it up
    assert r["s_rows"].shape == (n, 18) and np.all(r["s_rows"] <= 1.0 + 1e-12)     # means of values <= 1
    assert r["gradient"]["steps"]["accepted"] > 0
    assert r["bow_displacement_um"]["with"] != r["bow_displacement_um"]["without"]
    assert drawn(r["figure"])
