"""``llp mech``: a short run's files and summary, and one-line errors for bad input."""

from __future__ import annotations

import json
import time
from pathlib import Path

import meshio
import pytest

from llpmodel.coupling.cli import main
from llpmodel.coupling.cases.mechcase import load_mech_case

from .conftest import CASES

MECH = CASES / "mech"


def test_short_coordinated_run(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    start = time.perf_counter()
    assert main(["mech", "coordinated", "--cycles", "2", "--mesh-size", "4", "--out", str(tmp_path),
                 "--no-progress"]) == 0
    elapsed = time.perf_counter() - start
    folder = tmp_path / "coordinated"
    assert {p.name for p in folder.iterdir()} == {
        "case.toml", "config.json", "versions.json", "summary.json", "fields.xdmf", "fields.h5",
        "deformed.png", "bow.png"}
    s = json.loads((folder / "summary.json").read_text())
    n = len(s["t_s"])
    assert n == 2 * 10 + 1 and s["steps"] == 20          # the case's 10 steps per cycle
    assert len(s["bow_x_um"]) == len(s["centroid_x_um"]) == len(s["mean_stress_pa"]) == n
    assert len(s["per_cycle_bow_um"]) == 2
    assert s["centroid_x_um"][-1] > s["centroid_x_um"][0]          # it crawls toward +x
    assert 0 < s["wall_s"] <= elapsed and s["inertia_to_friction_max"] < 1e-3
    with meshio.xdmf.TimeSeriesReader(str(folder / "fields.xdmf")) as reader:
        reader.read_points_cells()
        steps = [reader.read_data(k) for k in range(reader.num_steps)]
    # in s: t = 0 (the reference configuration, unstressed), then the case's 10 snapshots, every 2 steps of 6 s
    assert [t for t, _, _ in steps] == [12.0 * k for k in range(11)]
    _, start_points, start = steps[0]
    assert not start_points["displacement_um"].any() and not start["von_mises_kPa"][0].any()
    assert set(start["c4_active"][0][start["cell_id"][0] >= 0]) == {1.0}          # the case's c4, in every cell
    _, point_data, cell_data = steps[-1]
    assert {"sigma_xx_kPa", "sigma_yy_kPa", "sigma_xy_kPa", "von_mises_kPa",
            "principal_direction"} <= set(cell_data) == set(start)
    assert "W" not in cell_data and point_data["displacement_um"].any()       # no chemistry under llp mech
    assert "coordinated: bow" in capsys.readouterr().out


def test_every_shipped_mech_case_loads() -> None:
    names = {p.stem for p in MECH.glob("*.toml")}
    assert {"coordinated", "uncoordinated", "leaders_1", "reversed_front"} <= names
    for p in MECH.glob("*.toml"):
        case = load_mech_case(p)
        assert case.activation.strain_c == pytest.approx(0.2)      # alpha_c = 2 µm over 10 µm
        assert case.params.solid.E == pytest.approx(10.0)           # 1e4 Pa in kPa


BAD = {
    "unknown key": ('E_se = "1e4 Pa"', 'E_se = "1e4 Pa"\nE_xx = "1 Pa"', "mechanics.E_xx"),
    "negative modulus": ('E_se = "1e4 Pa"', 'E_se = "-1e4 Pa"', "mechanics.E_se = '-1e4 Pa'"),
    "Poisson out of range": ("nu_se = 0.3", "nu_se = 0.5", "mechanics.nu_se = 0.5"),
    "unknown mode": ('mode = "coordinated"', 'mode = "chaotic"', "activation.mode = 'chaotic'"),
    "bad row": ("coordinated_rows = []", "coordinated_rows = [19]", "activation.coordinated_rows = [19]"),
    "wrong unit": ('period = "60 s"', 'period = "60 um"', "activation.period = '60 um'"),
    "NaN friction": ('mu_f = "1e8 Pa s/m^2"', 'mu_f = "nan Pa s/m^2"', "mechanics.mu_f = 'nan Pa s/m^2'"),
    "unknown predictor": ('predictor = "cycle"', 'predictor = "cubic"', "solver.predictor = 'cubic'"),
    "unknown ECM rate": ('ecm_rate = "bdf4"', 'ecm_rate = "bdf7"', "solver.ecm_rate = 'bdf7'"),
    "unknown factor precision": ('factor = "single"', 'factor = "half"', "solver.factor = 'half'"),
    "no solver threads": ("threads = 2 ", "threads = 0 ", "solver.threads = 0"),
    "solver threads not a whole number": ("threads = 2 ", "threads = 1.5 ", "solver.threads = 1.5"),
    "refresh ratio over 1": ("refresh_ratio = 0.6", "refresh_ratio = 1.5", "solver.refresh_ratio = 1.5"),
    "negative residual tolerance": ("residual_tol = 0.01", "residual_tol = -0.01", "solver.residual_tol = -0.01"),
    "residual tolerance not a number": ("residual_tol = 0.01", 'residual_tol = "small"', "solver.residual_tol = 'small'"),
    "unknown plane": ('plane = "strain"', 'plane = "shell"', "mechanics.plane = 'shell'"),
    "unknown idle rows": ('idle_rows = "uncoordinated"', 'idle_rows = "asleep"', "activation.idle_rows = 'asleep'"),
}


@pytest.mark.parametrize("name", sorted(BAD))
def test_bad_mech_case(name: str, tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    old, new, expected = BAD[name]
    text = (MECH / "coordinated.toml").read_text()
    assert old in text
    path = tmp_path / "bad.toml"
    path.write_text(text.replace(old, new, 1))
    out = tmp_path / "runs"
    assert main(["mech", str(path), "--out", str(out), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(path) in err and expected in err, err
    assert not out.exists()


def test_missing_mech_case(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    assert main(["mech", "no_such_case", "--out", str(tmp_path / "runs")]) == 2
    assert "no_such_case.toml: no such case file" in capsys.readouterr().err
