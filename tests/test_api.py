"""The Python API (coupling/api.py): its results against the run folders and summaries they stand
for, overrides applied, no files without ``out``, one-line errors, fields on the deformed mesh,
a sweep's table, and the ``llp`` commands going through it."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import meshio
import numpy as np
import pytest

import llpmodel.coupling.api as llp
from llpmodel.coupling.cli import main

from .conftest import CASES

#: the coupled wild type meeting every cycle (3 cycles are then whole), with a stiffer ECM
COUPLED = {"coupling.sync_interval": "60 s", "mech.mechanics.E_ecm": "10 kPa"}


@pytest.fixture(scope="module")
def coupled(tmp_path_factory: pytest.TempPathFactory) -> llp.Result:
    """Three cycles of the coupled wild type at h = 2 µm, with a run folder."""
    case = llp.load("wt", overrides=COUPLED)
    return llp.run(case, hours=0.05, mesh_size=2, out=tmp_path_factory.mktemp("coupled"))


@pytest.fixture(scope="module")
def mech(tmp_path_factory: pytest.TempPathFactory) -> tuple[llp.Result, llp.Result, list[Path]]:
    """Two cycles of the coordinated mechanics at h = 2 µm: with a folder, then with none, from an
    empty working folder (what it holds afterwards is returned)."""
    case = llp.load("coordinated", kind="mech")
    written = llp.run(case, cycles=2, mesh_size=2, out=tmp_path_factory.mktemp("mech"))
    empty = tmp_path_factory.mktemp("cwd")
    with pytest.MonkeyPatch.context() as mp:
        mp.chdir(empty)
        unwritten = llp.run(case, cycles=2, mesh_size=2)
    return written, unwritten, list(empty.iterdir())


def summary_file(result: llp.Result) -> dict:
    return json.loads((result.folder / "summary.json").read_text())


def test_a_coupled_result_is_its_summary_and_its_folder(coupled: llp.Result) -> None:
    s = coupled.summary
    assert s == summary_file(coupled) and coupled.kind == "run" and coupled.folder.name == "wt"
    assert coupled.bow_um[-1] - coupled.bow_um[0] == s["bow_displacement_um"]
    assert coupled.centroid_um[-1] - coupled.centroid_um[0] == s["centroid_displacement_um"]
    assert len(coupled.t_h) == 31 and coupled.t_h[-1] == pytest.approx(0.05)       # 10 steps a cycle
    np.testing.assert_allclose(coupled.t_h * 3600.0, s["t_s"], rtol=1e-15, atol=0)
    vm = coupled.stress_pa["von_mises_llp"]
    assert list(coupled.stress_pa) == ["von_mises_llp"] and vm.shape == (31,) and vm[0] == 0.0 and vm[1:].min() > 0
    assert vm[1:].mean() == pytest.approx(s["stress_readings"]["von_mises_llp"]["run_mean_pa"], rel=1e-12)
    # the per-cycle series, the c4 the mechanics used among them: three cycles, c4 still near 1 after 3 min
    np.testing.assert_array_equal(coupled.per_cycle["t_s"], [60.0, 120.0, 180.0])
    np.testing.assert_array_equal(coupled.c4_per_cycle, s["per_cycle"]["c4_mean"])
    assert np.all((0.96 < coupled.c4_per_cycle) & (coupled.c4_per_cycle < 1.0))
    assert coupled.polarity_h is None and s["polarity"]["time_h"] is None     # the wild type's is 1.8 h
    assert coupled.region_means is None


def test_the_overrides_reach_the_run(coupled: llp.Result) -> None:
    config = json.loads((coupled.folder / "config.json").read_text())
    assert config["mechanics"]["params"]["ecm"]["E"] == 10.0                     # kPa; the base has 1
    assert config["coupling"]["sync_interval"] == 60.0 and config["duration_s"] == 180.0
    assert config["mechanics"]["geometry"]["mesh_size"] == 2.0
    assert coupled.case.mech.params.ecm.E == 10.0
    assert llp.load("wt").mech.params.ecm.E == 1.0                                # the file itself unchanged


def test_fields_on_the_deformed_configuration(coupled: llp.Result) -> None:
    fields = llp.open_fields(coupled.folder)
    with meshio.xdmf.TimeSeriesReader(str(coupled.folder / "fields.xdmf")) as reader:
        points, cells = reader.read_points_cells()
        t, point_data, cell_data = reader.read_data(reader.num_steps - 1)
    np.testing.assert_array_equal(fields.points, points[:, :2])
    np.testing.assert_array_equal(fields.triangles, cells[0].data)
    # every snapshot time is a step of the run (s), the last its end
    assert set(fields.times) <= set(coupled.summary["t_s"]) and fields.times[-1] == t == 180.0
    last = fields.step(-1)
    assert set(fields.names) == set(last) >= {"displacement_um", "von_mises_kPa", "c4", "c4_active"}
    np.testing.assert_array_equal(last["c4"], cell_data["c4"][0])
    u = point_data["displacement_um"][:, :2]
    moved = fields.deformed(-1)
    np.testing.assert_array_equal(moved - fields.points, u)
    assert np.abs(u).max() > 0.1                                                 # it has moved, µm
    # the bow node moved with the run's bow
    bow = np.argmax(fields.points[:, 0])
    assert moved[bow, 0] == pytest.approx(coupled.bow_um[-1], abs=1e-9)


def test_a_mechanics_result_and_out_none_writes_nothing(mech: tuple[llp.Result, llp.Result, list[Path]]) -> None:
    written, unwritten, left = mech
    s = written.summary
    assert s == summary_file(written) and written.kind == "mech"
    assert written.bow_um[-1] - written.bow_um[0] == s["bow_displacement_um"]
    np.testing.assert_array_equal(np.diff(written.bow_um[::10]), s["per_cycle_bow_um"])
    assert list(written.stress_pa) == ["von_mises"] and len(written.stress_pa["von_mises"]) == len(s["t_s"]) == 21
    assert written.c4_per_cycle is None and written.polarity_h is None and written.per_cycle is None
    assert unwritten.folder is None and left == []
    # the same numbers without a folder
    for key in ("bow_x_um", "centroid_x_um", "mean_stress_pa"):
        assert unwritten.summary[key] == s[key], key
    fields = llp.open_fields(written.folder)
    # the case's 10 snapshots, every 2 steps (and t = 0 where the file holds the reference state)
    np.testing.assert_allclose(fields.times[fields.times > 0], 12.0 * np.arange(1, 11), rtol=1e-12)
    assert set(fields.times) <= set(s["t_s"])
    assert "W" not in fields.names and fields.deformed(3).shape == fields.points.shape


def test_a_chemistry_result(tmp_path: Path) -> None:
    result = llp.run(llp.load("wt", kind="chem"), hours=0.1, mesh_size=5, out=tmp_path)
    s = result.summary
    assert s == summary_file(result) and result.kind == "chem" and result.case.run.duration == 360.0
    np.testing.assert_array_equal(result.t_h, [0.0, 0.1])                       # the output times
    assert result.polarity_h is None and result.bow_um is None and result.stress_pa is None
    means = result.region_means
    assert means["t_h"][-1] == pytest.approx(0.1) and means["W_front"][-1] == s["final_region_means"]["W_front"]
    fields = llp.open_fields(result.folder)
    np.testing.assert_array_equal(fields.times, [0.0, 360.0])                    # s
    assert set(fields.names) == {"W", "F", "c4", "c7"}
    assert fields.step(0)["c4"].shape == (len(fields.triangles),) and np.all(fields.step(0)["c4"] == 1.0)
    with pytest.raises(llp.CaseError, match="no displacement_um"):
        fields.deformed(1)
    with pytest.raises(llp.CaseError, match="snapshots 0..1"):
        fields.step(2)


@pytest.mark.parametrize("overrides, says", [
    ({"mech.mechanics.E_mcm": "1 kPa"}, "mechanics.E_mcm = '1 kPa': unknown key"),
    ({"mech.mechanics.E_ecm": "soft"}, "mechanics.E_ecm = 'soft'"),
    ({"coupling.c4_reading": "mean"}, "coupling.c4_reading = 'mean': must be one of"),
    ({"case.description.text": "x"}, "case.description.text: description is a value"),
    ({"E_ecm": "1 kPa"}, "'E_ecm': a key is a dotted path"),
])
def test_a_bad_override_is_one_line_naming_its_key(overrides: dict, says: str) -> None:
    with pytest.raises(llp.CaseError) as caught:
        llp.load("wt", overrides=overrides)
    message = str(caught.value)
    assert says in message and "\n" not in message and next(iter(overrides)) in message, message


@pytest.mark.parametrize("call, says", [
    (lambda: llp.load("nowhere"), "nowhere: no such case file, and"),
    (lambda: llp.load("wt", kind="fluid"), "kind = 'fluid'"),
    (lambda: llp.configure(llp.load("coordinated", kind="mech"), hours=1.0), "give cycles"),
    (lambda: llp.configure(llp.load("wt"), cycles=3), "give hours"),
    (lambda: llp.configure(llp.load("wt"), hours="3"), "hours = '3': must be a positive"),
    (lambda: llp.configure(llp.load("coordinated", kind="mech"), cycles=2.5), "cycles = 2.5"),
    (lambda: llp.run(llp.load("wt", kind="chem"), out="/dev/null"), "exists and is not a folder"),
    (lambda: llp.open_fields(Path("/")), "holds no fields.xdmf"),
])
def test_bad_input_is_a_one_line_case_error(call, says: str) -> None:
    with pytest.raises(llp.CaseError) as caught:
        call()
    assert says in str(caught.value) and "\n" not in str(caught.value), str(caught.value)


def test_a_sweep_returns_its_table_and_leaves_a_given_cluster_running(tmp_path: Path) -> None:
    """On a running scheduler (an in-process cluster of one worker thread: no worker processes to
    start), given by its address."""
    pytest.importorskip("distributed")
    from llpmodel.coupling.studies.sweep import local_cluster

    spec = tmp_path / "s.toml"
    spec.write_text(f'[sweep]\nbase = "{llp.case_path("coordinated", "mech")}"\nkind = "mech"\ncycles = 1\n'
                    '[grid]\n"mechanics.E_ecm" = ["100 Pa", "10 kPa"]\n[set]\n"geometry.mesh_size" = "3 um"\n')
    cluster = local_cluster(1, processes=False)
    try:
        table = llp.sweep(spec, out=tmp_path / "out", scheduler=cluster.scheduler_address, log=lambda _: None)
        assert cluster.status.name == "running"           # the API closed its client, not the cluster
    finally:
        cluster.close()
    with (tmp_path / "out" / "s" / "sweep.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert [list(r) for r in table] == [list(r) for r in rows]                   # the CSV's columns, in order
    assert [{k: "" if v is None else str(v) for k, v in r.items()} for r in table] == rows
    assert [r["mechanics.E_ecm"] for r in table] == ["100 Pa", "10 kPa"]
    assert [r["status"] for r in table] == ["complete", "complete"] and table[0]["error"] == ""
    for r in table:
        summary = json.loads((tmp_path / "out" / "s" / "runs" / r["name"] / "summary.json").read_text())
        assert r["distance_um"] == summary["bow_displacement_um"] != 0


@pytest.mark.parametrize("argv, expected", [
    (["run", "wt", "--hours", "0.5", "--mesh-size", "2", "--no-progress", "--no-cache"],
     {"kind": "run", "hours": 0.5, "mesh": 2.0, "progress": False, "use_cache": False}),
    (["mech", "--cycles", "4", "--resume"], {"kind": "mech", "cycles": 4, "progress": True, "resume": True}),
    (["chem", "apc", "--hours", "2"], {"kind": "chem", "hours": 2.0, "progress": True}),
])
def test_the_run_commands_go_through_the_api(argv: list[str], expected: dict, tmp_path: Path,
                                             monkeypatch: pytest.MonkeyPatch, capsys) -> None:
    """Each run command loads and configures its case and calls ``api.run``: a stub in its place
    sees the flags, and its error is the command's one line."""
    seen: dict = {}

    def stub(case, **options):
        seen.update(kind=llp.kind_of(case), case=case, **options)
        raise llp.CaseError("stopped by the test")

    monkeypatch.setattr(llp, "run", stub)
    assert main([*argv, "--out", str(tmp_path)]) == 2
    assert capsys.readouterr().err == "llp: error: stopped by the test\n"
    case = seen["case"]
    assert seen["kind"] == expected["kind"] and seen["out"] == tmp_path and seen["progress"] == expected["progress"]
    if expected["kind"] == "run":
        assert case.duration == 1800.0 and case.mech.geometry.mesh_size == 2.0
        assert seen["use_cache"] is False and seen["resume"] is False
    elif expected["kind"] == "mech":
        assert case.name == "coordinated" and case.run.cycles == 4 and seen["resume"] is True
    else:
        assert case.name == "apc" and case.run.duration == 7200.0


def test_a_bare_name_is_the_shipped_case_before_a_folder_of_that_name(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    (tmp_path / "wt").mkdir()                                  # e.g. a run folder of the wild type
    assert llp.case_path("wt") == CASES / "run" / "wt.toml"
    assert llp.case_paths(["wt"]) == [CASES / "run" / "wt.toml"]
    assert llp.case_path("coordinated", "mech") == CASES / "mech" / "coordinated.toml"
    assert llp.case_path("variants/dkk1_polarised") == CASES / "variants" / "dkk1_polarised.toml"
    (tmp_path / "variants").mkdir()
    (tmp_path / "variants" / "dkk1_polarised.toml").write_text("")
    assert llp.case_path("variants/dkk1_polarised.toml") == Path("variants/dkk1_polarised.toml")  # here first
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "a.toml").write_text("")
    assert llp.case_paths(["mine"]) == [Path("mine/a.toml")]   # no shipped case "mine": the folder's files
    with pytest.raises(llp.CaseError, match="nope: no such case file, and .*nope.toml: no such case file either"):
        llp.case_path("nope")


def _torn(folder: Path) -> None:
    text = (folder / "fields.xdmf").read_text()
    (folder / "fields.xdmf").write_text(text[: len(text) // 2])


def _no_h5(folder: Path) -> None:
    (folder / "fields.h5").unlink()


def _junk_h5(folder: Path) -> None:
    (folder / "fields.h5").write_bytes(b"\0" * 4096)


def _dataset_renamed(folder: Path) -> None:
    path = folder / "fields.xdmf"
    path.write_text(path.read_text().replace("fields.h5:/data2<", "fields.h5:/nowhere<"))


def _no_time(folder: Path) -> None:
    path = folder / "fields.xdmf"
    path.write_text(path.read_text().replace('<Time Value="0.0" />', ""))


def _no_times_in_summary(folder: Path) -> None:
    path = folder / "summary.json"
    summary = json.loads(path.read_text())
    summary.pop("t_s", None)
    summary.pop("region_means", None)
    path.write_text(json.dumps(summary))


def _summary_a_list(folder: Path) -> None:
    (folder / "summary.json").write_text("[]")


@pytest.mark.parametrize("damage, says", [
    (_torn, "fields.xdmf: not a readable fields file of a run (ParseError"),
    (_no_h5, "fields.xdmf: not a readable fields file of a run ("),
    (_junk_h5, "fields.xdmf: not a readable fields file of a run ("),
    (_dataset_renamed, "fields.xdmf: not a readable fields file of a run (KeyError"),
    (_no_time, "fields.xdmf: not a readable fields file of a run (AttributeError"),
    (_no_times_in_summary, "summary.json has no times of the run (t_s or region_means.t_h: KeyError"),
    (_summary_a_list, "summary.json has no times of the run (t_s or region_means.t_h: TypeError"),
], ids=["torn-xdmf", "no-h5", "junk-h5", "dataset-renamed", "no-time", "no-times-in-summary", "summary-a-list"])
def test_a_damaged_run_folder_is_the_apis_one_line_error(damage, says: str, coupled: llp.Result,
                                                        tmp_path: Path) -> None:
    """Issue 36: a damaged folder raised ParseError, KeyError, FileNotFoundError or OSError."""
    import shutil

    folder = Path(shutil.copytree(coupled.folder, tmp_path / "wt"))
    damage(folder)
    with pytest.raises(llp.CaseError) as caught:
        llp.open_fields(folder)
    message = str(caught.value)
    assert message.startswith(str(folder)) and says in message and "\n" not in message, message


def test_a_coupled_runs_hours_are_rounded_up_to_whole_synchronisation_intervals() -> None:
    """Issue 36: ``llp run --hours 0.2`` was refused; a user asks for a time, the loop runs whole windows."""
    case = llp.load("wt")                                            # 600-s windows of 60-s cycles
    for hours, seconds in ((0.2, 1200.0), (0.01, 600.0), (0.5, 1800.0), (1 / 6, 600.0), (1.0001, 4200.0)):
        run = llp.configure(case, hours=hours)
        assert run.duration == seconds and run.chem.run.duration == seconds, hours
        assert run.cycles == seconds / run.mech.activation.period
    assert llp.configure(llp.load("wt", kind="chem"), hours=0.2).run.duration == 720.0     # chemistry: as asked


def test_llp_run_says_when_it_rounds_the_hours_up(monkeypatch, capsys) -> None:
    ran = []

    def stop(case, **_):
        ran.append(case.duration)
        raise llp.CaseError("stopped before running")

    monkeypatch.setattr(llp, "run", stop)
    assert main(["run", "--hours", "0.2", "--no-progress"]) == 2
    err = capsys.readouterr().err.splitlines()
    assert ran == [1200.0]
    assert err[0] == "llp: wt: --hours 0.2 runs 0.3333 h, rounded up to whole synchronisation intervals of 600 s"
    assert main(["run", "--hours", "0.5", "--no-progress"]) == 2
    assert ran[-1] == 1800.0 and capsys.readouterr().err.splitlines() == ["llp: error: stopped before running"]
