"""``llp run``: a short coupled run end to end, the chemistry cache, and one-line errors."""

from __future__ import annotations

import json
from pathlib import Path

import meshio
import numpy as np
import pytest

from llpmodel.coupling.cli import main

from .conftest import CASES

FILES = {"case.toml", "config.json", "versions.json", "summary.json", "fields.xdmf", "fields.h5", "bow.png",
         "deformed_c4.png", "deformed_stress.png", "alignment.png", "region_means.png"}


@pytest.fixture(scope="module")
def short_runs(tmp_path_factory: pytest.TempPathFactory):
    """Three cycles of the coupled wild type at h = 2 µm, twice: live, then replayed from the cache."""
    out = tmp_path_factory.mktemp("runs")
    case = out / "wt.toml"       # the shipped wild type, meeting every cycle so that 3 cycles are whole
    case.write_text((CASES / "run" / "wt.toml").read_text()
                    .replace('chemistry = "wt"', f'chemistry = "{CASES / "wt.toml"}"')
                    .replace('mechanics = "coordinated"', f'mechanics = "{CASES / "mech" / "coordinated.toml"}"')
                    .replace('sync_interval = "600 s"', 'sync_interval = "60 s"'))
    args = ["run", str(case), "--hours", "0.05", "--mesh-size", "2", "--no-progress"]
    with pytest.MonkeyPatch.context() as mp:    # a cache of its own: other tests record this chemistry too
        mp.setenv("LLP_CACHE_DIR", str(out / "cache"))
        assert main([*args, "--out", str(out / "live")]) == 0
        assert main([*args, "--out", str(out / "replay")]) == 0
    return out


def test_a_short_coupled_run_writes_a_complete_folder(short_runs: Path) -> None:
    folder = short_runs / "live" / "wt"
    names = {p.name for p in folder.iterdir()}
    assert FILES <= names and ({"movie.mp4"} <= names or {"movie.gif"} <= names)
    s = json.loads((folder / "summary.json").read_text())
    assert s["cycles"] == 3 and s["steps"] == 30 and len(s["t_s"]) == 31 and s["t_s"][-1] == 180.0   # 10 steps a cycle
    assert len(s["per_cycle_bow_um"]) == 3
    assert s["bow_displacement_um"] == pytest.approx(s["bow_x_um"][-1] - s["bow_x_um"][0])
    assert s["polarity"]["reading"] == "contrast" and s["polarity"]["source"] == "chemistry"
    assert s["polarity"]["time_h"] is None               # 3 minutes: far before the wild type's 1.8 h
    assert s["c4_reading"] == "per_cell"
    assert set(s["stress_readings"]) == {"von_mises_llp", "von_mises_cells", "von_mises_ecm", "pressure_llp"}
    vm = np.asarray(s["mean_stress_pa"][1:])
    assert s["stress_readings"]["von_mises_llp"]["run_mean_pa"] == pytest.approx(vm.mean(), rel=1e-12)
    assert s["chemistry"]["replayed_from_cache"] is False
    # three minutes of wild-type chemistry from W = 0.1 in the front: W has risen there, c4 not yet moved
    assert s["chemistry"]["final_region_means"]["W_front"] > 0.5
    assert s["chemistry"]["final_region_means"]["c4_front"] > 0.99
    config = json.loads((folder / "config.json").read_text())
    assert config["mechanics"]["geometry"]["mesh_size"] == 2.0 and config["duration_s"] == 180.0
    assert config["counterfactual_polarity"] is False
    with meshio.xdmf.TimeSeriesReader(str(folder / "fields.xdmf")) as reader:
        reader.read_points_cells()
        steps = [reader.read_data(k) for k in range(reader.num_steps)]
    # in s, from t = 0: 8 snapshots asked of 3 synchronisation windows give one at each
    assert [t for t, _, _ in steps] == [0.0, 60.0, 120.0, 180.0]
    _, start_points, start = steps[0]
    # t = 0: the reference configuration, unstressed, under the initial chemistry (W 0.1 in front, F 0, c4 = c7 = 1)
    assert not start_points["displacement_um"].any() and not start["von_mises_kPa"][0].any()
    assert 0.0 <= start["W"][0].min() and start["W"][0].max() == pytest.approx(0.1, rel=1e-12)
    assert not start["F"][0].any() and np.allclose(start["c4"][0], 1.0, rtol=1e-12)
    in_cells = start["cell_id"][0] >= 0
    assert np.allclose(start["c4_active"][0][in_cells], 1.0, rtol=1e-12) and not start["c4_active"][0][~in_cells].any()
    _, point_data, cell_data = steps[-1]
    assert {"W", "F", "c4", "c7", "c4_active", "von_mises_kPa"} <= set(cell_data) == set(start)
    assert point_data["displacement_um"].any()
    c4 = cell_data["c4"][0]
    # dc4/dt >= -Rc c4 F >= -Rc c4 (F <= 1): c4 >= exp(-2e-4 x 180) = 0.9646 after three minutes
    assert np.exp(-2e-4 * 180.0) < c4.min() and c4.max() <= 1.0


def test_the_replayed_chemistry_gives_bit_identical_numbers(short_runs: Path) -> None:
    live = json.loads((short_runs / "live" / "wt" / "summary.json").read_text())
    replay = json.loads((short_runs / "replay" / "wt" / "summary.json").read_text())
    assert replay["chemistry"]["replayed_from_cache"] is True
    for key in ("bow_x_um", "centroid_x_um", "mean_stress_pa", "per_cycle"):
        assert live[key] == replay[key], key
    assert live["chemistry"]["final_region_means"] == replay["chemistry"]["final_region_means"]


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "case.toml"
    path.write_text(text)
    return path


GOOD = (CASES / "run" / "leaders_r18.toml").read_text()
BAD = {
    "unknown base": (GOOD.replace('chemistry = "wt"', 'chemistry = "wild"'), 'case.chemistry = \'wild\''),
    "unknown reading": (GOOD.replace('"per_cell"', '"per_row"'), "coupling.c4_reading = 'per_row'"),
    "rows that do not exist": (GOOD.replace("[18]", "[19]"), "activation.coordinated_rows = [19]"),
    "negative polarity time": (GOOD.replace('[run]', 'polarity_time = "-1 h"\n[run]'), "must be >= 0"),
    "polarity past the run": (GOOD.replace('[run]', 'polarity_time = "30 h"\n[run]'), "past the end of the run"),
    "unknown override key": (GOOD + "\n[mech.mechanics]\nE_cell = \"1 kPa\"\n", "mechanics.E_cell"),
    "unknown section": (GOOD + "\n[chemistry]\nSa = 1\n", "unknown section"),
    "sync not whole cycles": (GOOD.replace('"600 s"', '"90 s"'), "whole number of activation periods"),
    "geometry mismatch": (GOOD + '\n[chem.geometry]\nL = "80 um"\n', "one geometry"),
}


@pytest.mark.parametrize("name", sorted(BAD))
def test_bad_coupled_case_is_one_line_exit_2_and_no_output(name: str, tmp_path: Path,
                                                           capsys: pytest.CaptureFixture) -> None:
    text, expected = BAD[name]
    path = write(tmp_path, text)
    out = tmp_path / "runs"
    assert main(["run", str(path), "--out", str(out), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("llp: error: ")
    assert str(path) in err and expected in err, err
    assert not out.exists()


def test_hours_shorter_than_a_counterfactual_polarity_is_refused(tmp_path: Path,
                                                                 capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / "runs"
    assert main(["run", str(CASES / "variants" / "dkk1_polarised.toml"), "--hours", "1", "--out", str(out)]) == 2
    assert "polarity_time" in capsys.readouterr().err and not out.exists()
