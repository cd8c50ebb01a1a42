"""``llp chem``: outputs, summary schema, and one-line errors for bad input."""

from __future__ import annotations

import json
import os
import shutil
import time
from pathlib import Path

import meshio
import pytest

from llpmodel.coupling.cli import main
from llpmodel.coupling.run.output import run_folder

from .conftest import CASES

SUMMARY_SERIES = ["t_h"] + [f"{s}_{r}" for s in ("W", "F", "c4", "c7") for r in ("front", "rear")]


def test_run_writes_a_complete_folder(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    start = time.perf_counter()
    assert main(["chem", "wt", "apc", "--hours", "0.5", "--mesh-size", "5", "--out", str(tmp_path),
                 "--no-progress"]) == 0
    elapsed = time.perf_counter() - start
    assert sorted(p.name for p in tmp_path.iterdir()) == ["apc", "comparison-chem.png", "wt"]
    folder = tmp_path / "wt"
    assert {p.name for p in folder.iterdir()} == {
        "case.toml", "config.json", "versions.json", "summary.json", "fields.xdmf", "fields.h5",
        "species.png", "region_means.png"}
    summary = json.loads((folder / "summary.json").read_text())
    assert summary["case"] == "wt" and summary["embryo"] == "wt"
    assert set(summary["polarity"]) == {"reading", "time_h"}
    assert summary["polarity"]["reading"] == "contrast"
    assert set(summary["polarity_by_reading"]) == {"pointwise", "mean", "fraction", "mean_middle", "contrast"}
    series = summary["region_means"]
    assert list(series) == SUMMARY_SERIES
    assert len({len(v) for v in series.values()}) == 1 and series["t_h"][-1] == pytest.approx(0.5)
    assert 0 < summary["wall_s"] <= elapsed             # seconds of this run, not of the process
    config = json.loads((folder / "config.json").read_text())
    assert config["geometry"]["mesh_size"] == 5.0
    assert config["coefficients"]["Da"] == pytest.approx(10.0)       # 1e-11 m²/s in µm²/s
    assert config["run"]["duration"] == 1800.0
    versions = json.loads((folder / "versions.json").read_text())
    assert versions["fipy"] and versions["gmsh"] and versions["numpy"]
    with meshio.xdmf.TimeSeriesReader(str(folder / "fields.xdmf")) as reader:
        points, cells = reader.read_points_cells()
        assert reader.num_steps == 2                         # t = 0 and t = 0.5 h
        assert reader.read_data(0)[0] == 0.0
        t, _, cell_data = reader.read_data(reader.num_steps - 1)
        assert t == 1800.0 and set(cell_data) == {"W", "F", "c4", "c7"}      # in s, as every fields.xdmf
        assert cell_data["W"][0].shape == (cells[0].data.shape[0],)
    out = capsys.readouterr().out
    assert "wt: polarity (contrast)" in out and "comparison:" in out
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def write_case(tmp_path: Path, edit: tuple[str, str] | None = None, append: str = "") -> Path:
    text = (CASES / "wt.toml").read_text()
    if edit:
        assert edit[0] in text
        text = text.replace(edit[0], edit[1])
    path = tmp_path / "bad.toml"
    path.write_text(text + append)
    return path


BAD = {
    "unknown key": (("Da = ", "Dz = \"1 um^2/s\"\nDa = "), "", "chemistry.Dz"),
    "unknown section": (None, "\n[mechanics]\nE = 1\n", "mechanics"),
    "wrong type": (('Sa = "0.8 1/s"', "Sa = 0.8"), "", "chemistry.Sa = 0.8"),
    "wrong unit": (('Sa = "0.8 1/s"', 'Sa = "0.8 m"'), "", "chemistry.Sa = '0.8 m'"),
    "negative coefficient": (('Rb = "0.5 1/s"', 'Rb = "-0.5 1/s"'), "", "chemistry.Rb = '-0.5 1/s'"),
    "NaN coefficient": (('Rb = "0.5 1/s"', 'Rb = "nan 1/s"'), "", "chemistry.Rb = 'nan 1/s'"),
    "NaN threshold": (("cmax = 0.9", "cmax = nan"), "", "polarity.cmax = nan"),
    "unknown embryo": (('embryo = "wt"', 'embryo = "wildtype"'), "", "case.embryo = 'wildtype'"),
    "unknown reading": (('reading = "contrast"', 'reading = "sometimes"'), "", "polarity.reading = 'sometimes'"),
    "initial out of range": (("c4 = 1.0", "c4 = 1.5"), "", "initial.c4 = 1.5"),
    "missing key": (('Pd = "1e-4 1/s"\n', ""), "", "chemistry.Pd: missing key"),
    "bad TOML": (None, "\n[run\n", "not valid TOML"),
}


@pytest.mark.parametrize("name", sorted(BAD))
def test_bad_case_file_is_one_line_exit_2_and_no_output(name: str, tmp_path: Path,
                                                        capsys: pytest.CaptureFixture) -> None:
    edit, append, expected = BAD[name]
    path = write_case(tmp_path, edit, append)
    out = tmp_path / "runs"
    assert main(["chem", str(path), "--out", str(out), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("llp: error: ")
    assert str(path) in err and expected in err, err
    assert not out.exists()


def test_missing_and_unreadable_files(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / "runs"
    assert main(["chem", str(tmp_path / "nope.toml"), "--out", str(out)]) == 2
    assert "nope.toml: no such case file" in capsys.readouterr().err
    binary = tmp_path / "binary.toml"
    binary.write_bytes(b"\xff\xfe\x00garbage")
    assert main(["chem", str(binary), "--out", str(out)]) == 2
    assert "binary.toml: not valid TOML" in capsys.readouterr().err
    folder = tmp_path / "folder.toml"
    folder.mkdir()
    assert main(["chem", str(folder), "--out", str(out)]) == 2
    assert "folder holds no case files" in capsys.readouterr().err
    assert main(["chem", "no_such_case", "--out", str(out)]) == 2
    assert "no_such_case: no such case file" in capsys.readouterr().err
    if os.geteuid() != 0:      # root reads any file, whatever its mode
        locked = write_case(tmp_path)
        locked.chmod(0)
        assert main(["chem", str(locked), "--out", str(out)]) == 2
        assert "cannot read" in capsys.readouterr().err
    assert not out.exists()


@pytest.mark.parametrize("args", [["--mesh-size", "-1"], ["--hours", "nan"], ["--hours", "x"]])
def test_bad_options(args: list[str], tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    with pytest.raises(SystemExit) as exit_info:
        main(["chem", *args, "--out", str(tmp_path / "runs")])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and args[0] in err
    assert not (tmp_path / "runs").exists()


def test_failed_run_leaves_no_folder(tmp_path: Path) -> None:
    target = tmp_path / "wt"
    with pytest.raises(RuntimeError):
        with run_folder(target) as folder:
            (folder / "summary.json").write_text("{}")
            raise RuntimeError("solver died")
    assert list(tmp_path.iterdir()) == []
    # a finished run replaces an earlier one only once it is complete
    target.mkdir()
    (target / "old").write_text("x")
    with run_folder(target) as folder:
        (folder / "new").write_text("y")
        assert (target / "old").exists()
    assert [p.name for p in target.iterdir()] == ["new"]
    shutil.rmtree(target)
