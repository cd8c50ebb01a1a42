"""Pins of coupling/api.py (issue 36): what it decides itself, not what the runs compute.  The run
modules, the studies and dask are replaced by recorders (no solver is loaded), so each test shows
which arguments reach them, which inputs are refused before them, and how a run's summary becomes a
Result; every expectation is worked out by hand."""

from __future__ import annotations

import json
import sys
from contextlib import chdir
from pathlib import Path
from types import ModuleType, SimpleNamespace

import numpy as np
import pytest

from llpmodel.coupling import api as llp
from llpmodel.coupling.cases.case import Case
from llpmodel.coupling.cases.mechcase import MechCase
from llpmodel.coupling.cases.runcase import CASES_DIR, RunCase

from .test_calibrate_study import CALIBRATION


def test_the_api_names_what_it_offers():
    assert {"load", "run", "open_fields", "calibrate", "load_calibration", "dask_client", "CaseError"} <= set(llp.__all__)
    assert all(hasattr(llp, name) for name in llp.__all__)


def test_case_paths_by_name_folder_and_default(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert llp.case_path("wt") == CASES_DIR / "run" / "wt.toml"
    assert llp.case_path("wt", "chem") == CASES_DIR / "wt.toml"
    # a path not here, not bare: the shipped one of that path; neither: itself (the loader names it)
    assert llp.case_path(Path("variants") / "dkk1_polarised") == CASES_DIR / "variants" / "dkk1_polarised.toml"
    assert llp.case_path("variants/nope.toml") == Path("variants/nope.toml")
    (tmp_path / "mine.toml").write_text("")
    assert llp.case_path("mine.toml") == Path("mine.toml")
    # no names: the kind's default case
    assert llp.case_paths([]) == [CASES_DIR / "run" / "wt.toml"]
    assert llp.case_paths([], "mech") == [CASES_DIR / "mech" / "coordinated.toml"]
    assert llp.case_paths([], "chem") == [CASES_DIR / "wt.toml"]
    (tmp_path / "two").mkdir()
    for name in ("b", "a"):
        (tmp_path / "two" / f"{name}.toml").write_text("")
    assert llp.case_paths(["two", "apc"]) == [Path("two/a.toml"), Path("two/b.toml"), CASES_DIR / "run" / "apc.toml"]
    # hidden files are no cases: an editor's lock, a temporary a killed write left
    for hidden in (".#a.toml", ".calibrated_x.partial.toml"):
        (tmp_path / "two" / hidden).write_text("")
    assert llp.case_paths(["two"]) == [Path("two/a.toml"), Path("two/b.toml")]
    (tmp_path / "empty").mkdir()
    (tmp_path / "empty" / ".#a.toml").write_text("")
    with pytest.raises(llp.CaseError, match=r"^empty: folder holds no case files \(\*\.toml\)$"):
        llp.case_paths(["empty"])
    (tmp_path / "wt.toml").write_text("")
    with pytest.raises(llp.CaseError) as err:
        llp.case_paths(["wt", "./wt.toml"])
    assert str(err.value) == (f"{CASES_DIR / 'run' / 'wt.toml'} and wt.toml: two cases named wt, whose runs would write "
                              "one folder <out>/wt: rename one, or run them into two output folders")
    with pytest.raises(llp.CaseError) as err:
        llp.case_path("nope", "mech")
    assert str(err.value).startswith(f"nope: no such case file, and {CASES_DIR / 'mech' / 'nope.toml'}: no such case "
                                     "file either (known: coordinated, in_phase, leaders_1, ")
    with pytest.raises(llp.CaseError, match=r"^kind = 'sdf': must be one of run, mech, chem$"):
        llp.case_path("wt", "sdf")


def test_load_checks_its_overrides_and_names_the_case_with_them():
    assert isinstance(llp.load(), RunCase) and llp.load().name == "wt"
    assert isinstance(llp.load(kind="mech"), MechCase) and llp.load(kind="mech").name == "coordinated"
    assert isinstance(llp.load(kind="chem"), Case)
    assert llp.load("wt", overrides={}).name == "wt"
    case = llp.load("apc", overrides={"coupling.c4_reading": "none"})
    assert case.name == "apc" and case.coupling.c4_reading == "none"
    with pytest.raises(llp.CaseError, match=r"^overrides = \[1\]: must be a mapping of dotted keys to values$"):
        llp.load("wt", overrides=[1])
    for key in ("mech", "mech..E", ".mech", 3):
        with pytest.raises(llp.CaseError, match=r"^overrides: .*: a key is a dotted path such as"):
            llp.load("wt", overrides={key: 1})
    where = f"{CASES_DIR / 'run' / 'wt.toml'} with overrides {{'coupling.nope': 1}}"
    with pytest.raises(llp.CaseError) as err:
        llp.load("wt", overrides={"coupling.nope": 1})
    assert str(err.value).startswith(where + ": ") and str(err.value).count(where) == 1


def test_the_kind_of_a_case_and_the_run_length_it_takes():
    run, mech, chem = llp.load(), llp.load(kind="mech"), llp.load(kind="chem")
    assert [llp.kind_of(c) for c in (run, mech, chem)] == ["run", "mech", "chem"]
    with pytest.raises(llp.CaseError, match=r"^int: not a case \(load one with load\(\)\)$"):
        llp.kind_of(3)
    assert llp.configure(mech, cycles=2).name == "coordinated"
    assert llp.configure(chem, hours=2.0).run.duration == 7200.0
    with pytest.raises(llp.CaseError, match=r"^hours = 1.0: the mechanics case coordinated runs for a number of cycles"):
        llp.configure(mech, hours=1.0)
    with pytest.raises(llp.CaseError, match=r"^cycles = 3: the coupled case wt runs for a time: give hours$"):
        llp.configure(run, cycles=3)
    with pytest.raises(llp.CaseError, match=r"^cycles = 3: the chemistry case wt runs for a time: give hours$"):
        llp.configure(chem, cycles=3)
    with pytest.raises(llp.CaseError, match=r"^cycles = 2.5: must be a positive whole number$"):
        llp.configure(mech, cycles=2.5)
    for name, value, whole in (("hours", 0, False), ("hours", -1.0, False), ("hours", float("inf"), False),
                               ("hours", True, False), ("hours", "3", False), ("cycles", 2.5, True),
                               ("cycles", 0, True)):
        with pytest.raises(llp.CaseError, match=rf"^{name} = .*: must be a positive "
                                                rf"{'whole number' if whole else 'finite number'}$"):
            llp._check(name, value, whole=whole)
    llp._check("hours", 0.5)
    llp._check("cycles", 1, whole=True)
    llp._check("cycles", None, whole=True)


def fake_module(monkeypatch, name: str, **attrs) -> ModuleType:
    module = ModuleType(name)
    module.__dict__.update(attrs)
    monkeypatch.setitem(sys.modules, name, module)
    return module


def fake_runs(monkeypatch):
    """The three run modules replaced: each records its arguments and returns a raw result whose
    summary is the one below."""
    calls = {}
    steps = {"t_s": [0.0, 1800.0, 3600.0], "bow_x_um": [1.0, 2.0, 4.0], "centroid_x_um": [0.5, 1.0, 1.5],
             "mean_stress_pa": [10.0, 20.0, 30.0]}

    def raw(case, summary):
        return SimpleNamespace(case=case, summary=summary, folder=Path("somewhere"))

    def run_chem(case, root, progress=False):
        calls["chem"] = (case, root, progress)
        return raw(case, {"polarity": {"time_h": 1.5}, "region_means": {"t_h": (0.0, 1.0), "W_front": (0.1, 0.2)}})

    def run_mech(case, root, progress=False, checkpoint_every=None, resume=False):
        calls["mech"] = (case, root, progress, checkpoint_every, resume)
        return raw(case, steps)

    def run_coupled(case, root, progress=False, use_cache=True, checkpoint_every=None, resume=False):
        calls["run"] = (case, root, progress, use_cache, checkpoint_every, resume)
        return raw(case, {**steps, "polarity": {"time_h": None},
                          "per_cycle": {"t_s": (60.0, 120.0), "c4_mean": (0.25, 0.5)}})

    fake_module(monkeypatch, "llpmodel.coupling.run.chemrun", run_chem=run_chem,
                output_times=lambda case: [0.0, 1800.0, 7200.0])
    fake_module(monkeypatch, "llpmodel.coupling.run.mechrun", run_mech=run_mech)
    fake_module(monkeypatch, "llpmodel.coupling.run.coupledrun", run_coupled=run_coupled)
    return calls


def test_a_run_hands_its_arguments_on_and_its_summary_becomes_a_result(tmp_path, monkeypatch):
    calls = fake_runs(monkeypatch)
    res = llp.run(llp.load(), hours=1.0, out=tmp_path, progress=True, use_cache=False, checkpoint_every=2,
                  resume=True)
    case, root, *rest = calls["run"]
    assert case.duration == 3600.0 and root == tmp_path and rest == [True, False, 2, True]
    assert res.kind == "run" and res.folder == Path("somewhere") and res.case is case
    # seconds to hours: 0, 0.5, 1 h
    assert res.t_h.tolist() == [0.0, 0.5, 1.0] and res.bow_um.tolist() == [1.0, 2.0, 4.0]
    assert res.centroid_um.tolist() == [0.5, 1.0, 1.5] and list(res.stress_pa) == ["von_mises_llp"]
    assert res.stress_pa["von_mises_llp"].tolist() == [10.0, 20.0, 30.0]
    assert res.per_cycle["t_s"].tolist() == [60.0, 120.0] and res.c4_per_cycle.tolist() == [0.25, 0.5]
    assert res.polarity_h is None and res.region_means is None
    # the summary as summary.json holds it: lists, not tuples
    assert res.summary["per_cycle"]["c4_mean"] == [0.25, 0.5]
    llp.run(llp.load())
    assert calls["run"][1:] == (None, False, True, None, False)
    # a Result is itself, compared and hashed by identity (its arrays have no one truth value); its
    # run module's own result is left out of its repr
    import dataclasses

    assert res == res and res != dataclasses.replace(res) and hash(res) == hash(res)
    assert "run_result" not in repr(res) and "summary=" in repr(res)
    with pytest.raises(dataclasses.FrozenInstanceError):
        res.folder = None
    mech = llp.run(llp.load(kind="mech"), cycles=2, checkpoint_every=3)
    assert calls["mech"][0].name == "coordinated" and calls["mech"][1:] == (None, False, 3, False)
    assert mech.kind == "mech" and list(mech.stress_pa) == ["von_mises"] and mech.per_cycle is None
    assert mech.c4_per_cycle is None and mech.polarity_h is None and mech.region_means is None
    assert mech.t_h.tolist() == [0.0, 0.5, 1.0] and mech.bow_um.tolist() == [1.0, 2.0, 4.0]
    chem = llp.run(llp.load(kind="chem"), hours=2.0, progress=True)
    assert calls["chem"][1:] == (None, True)
    # the chemistry's output times in hours; its region means as arrays
    assert chem.kind == "chem" and chem.t_h.tolist() == [0.0, 0.5, 2.0] and chem.polarity_h == 1.5
    assert chem.region_means["W_front"].tolist() == [0.1, 0.2] and chem.bow_um is None and chem.stress_pa is None
    assert chem.per_cycle is None and chem.c4_per_cycle is None and chem.centroid_um is None


def test_a_run_refuses_before_it_starts(tmp_path, monkeypatch):
    calls = fake_runs(monkeypatch)
    for every in (0, 1.5, True):
        with pytest.raises(llp.CaseError, match=r"^checkpoint_every = .*: must be a positive whole number$"):
            llp.run(llp.load(), checkpoint_every=every)
    with pytest.raises(llp.CaseError, match=r"^wt: a chemistry run does not checkpoint \(checkpoint_every, resume\)$"):
        llp.run(llp.load(kind="chem"), resume=True)
    with pytest.raises(llp.CaseError, match=r"^wt: a chemistry run does not checkpoint"):
        llp.run(llp.load(kind="chem"), checkpoint_every=1)
    (tmp_path / "file").write_text("")
    with pytest.raises(llp.CaseError, match=rf"^out = '{tmp_path / 'file'}': "):
        llp.run(llp.load(), out=tmp_path / "file")
    monkeypatch.setattr(llp, "unusable_cache", lambda: "LLP_CACHE_DIR = 'x': not a folder")
    with pytest.raises(llp.CaseError, match=r"^LLP_CACHE_DIR = 'x': not a folder$"):
        llp.run(llp.load())
    assert calls == {}
    from llpmodel.coupling.run.checkpoint import CheckpointError

    monkeypatch.setattr(llp, "unusable_cache", lambda: None)

    def damaged(*args, **kwargs):
        raise CheckpointError("x.checkpoint: damaged")

    sys.modules["llpmodel.coupling.run.coupledrun"].run_coupled = damaged
    with pytest.raises(llp.CaseError, match=r"^x.checkpoint: damaged$"):
        llp.run(llp.load())


def test_compare_chem_takes_chemistry_results_only(monkeypatch):
    drawn = []

    def write_comparison(raws, out):
        drawn.append((raws, out))
        if out == Path("bad"):
            raise ValueError("the runs do not share one mesh")
        return out / "comparison-chem.png"

    fake_module(monkeypatch, "llpmodel.coupling.run.chemrun", write_comparison=write_comparison)
    chem = SimpleNamespace(kind="chem", run_result="raw")
    assert llp.compare_chem([chem, chem], "out") == Path("out/comparison-chem.png")
    assert drawn == [(["raw", "raw"], Path("out"))]
    for results in ([], [chem, SimpleNamespace(kind="run")]):
        with pytest.raises(llp.CaseError, match=r"^compare_chem: give one or more chemistry results$"):
            llp.compare_chem(results, "out")
    with pytest.raises(llp.CaseError, match=r"^the runs do not share one mesh$"):
        llp.compare_chem([chem], "bad")


def run_folder(folder: Path, summary, times=(0.0, 60.0)) -> Path:
    """A run folder with a two-triangle fields.xdmf at ``times`` and ``summary`` (its points in 3-d, z = 0)."""
    import meshio

    folder.mkdir(parents=True, exist_ok=True)
    points = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 1.0, 0.0]])
    cells = [("triangle", np.array([[0, 1, 2], [1, 3, 2]]))]
    # meshio writes the HDF5 file beside the working folder's name of the XDMF: written from there
    with chdir(folder), meshio.xdmf.TimeSeriesWriter("fields.xdmf") as writer:
        writer.write_points_cells(points, cells)
        for k, t in enumerate(times):
            writer.write_data(t, point_data={"displacement_um": np.full((4, 3), float(k))},
                              cell_data={"cell_id": [np.array([k, k + 1.0])]})
    (folder / "summary.json").write_text(json.dumps(summary))
    return folder


def test_open_fields_by_hand(tmp_path):
    fields = llp.open_fields(run_folder(tmp_path / "run", {"t_s": [0.0, 30.0, 60.0]}))
    assert fields.times.tolist() == [0.0, 60.0] and fields.points.shape == (4, 2)
    assert fields.triangles.tolist() == [[0, 1, 2], [1, 3, 2]] and fields.names == ("displacement_um", "cell_id")
    # snapshot 1 (also -1): displacement 1 µm in x and y; -2 is snapshot 0
    assert fields.step(-1)["cell_id"].tolist() == [1.0, 2.0] and fields.step(0)["cell_id"].tolist() == [0.0, 1.0]
    assert fields.deformed(1).tolist() == [[1.0, 1.0], [2.0, 1.0], [1.0, 2.0], [2.0, 2.0]]
    assert fields.deformed(-2).tolist() == fields.points.tolist()
    import dataclasses

    assert fields != dataclasses.replace(fields) and hash(fields) == hash(fields)
    with pytest.raises(dataclasses.FrozenInstanceError):
        fields.times = None
    for k in (2, -3, True, 1.0):
        with pytest.raises(llp.CaseError, match=rf"fields.xdmf: step {k!r}: the file holds snapshots 0..1$"):
            fields.step(k)
    # a chemistry folder made before issue 24: its stamps in hours, its times in region_means.t_h
    old = llp.open_fields(run_folder(tmp_path / "old", {"region_means": {"t_h": [0.0, 0.5, 1.0]}}, times=(0.0, 1.0)))
    assert old.times.tolist() == [0.0, 3600.0]
    # one snapshot: its names read from it
    one = llp.open_fields(run_folder(tmp_path / "one", {"t_s": [0.0, 60.0]}, times=(60.0,)))
    assert one.times.tolist() == [60.0] and one.names == ("displacement_um", "cell_id")
    chem = run_folder(tmp_path / "chem", {"region_means": {"t_h": [0.0, 1.0]}}, times=(0.0, 3600.0))
    assert llp.open_fields(chem).times.tolist() == [0.0, 3600.0]
    with pytest.raises(llp.CaseError, match=r"its times \[0.0, 7.0\] are not times of the run's summary"):
        llp.open_fields(run_folder(tmp_path / "odd", {"t_s": [0.0, 60.0]}, times=(0.0, 7.0)))


def test_open_fields_refuses_what_is_not_a_run_folder(tmp_path):
    with pytest.raises(llp.CaseError, match=r"holds no fields.xdmf \(not a run folder\)$"):
        llp.open_fields(tmp_path)
    folder = run_folder(tmp_path / "a", {"t_s": [0.0, 60.0]})
    (folder / "summary.json").write_text("{")
    with pytest.raises(llp.CaseError, match=r"a: no readable summary.json \("):
        llp.open_fields(folder)
    (folder / "summary.json").unlink()
    with pytest.raises(llp.CaseError, match=r"a: no readable summary.json \("):
        llp.open_fields(folder)
    for summary, why in (({}, "KeyError"), ({"region_means": 3}, "TypeError"), ({"t_s": ["x"]}, "ValueError")):
        (folder / "summary.json").write_text(json.dumps(summary))
        with pytest.raises(llp.CaseError, match=rf"summary.json has no times of the run \(t_s or region_means.t_h: "
                                                rf"{why}: "):
            llp.open_fields(folder)
    (folder / "summary.json").write_text(json.dumps({"t_s": [0.0, 60.0]}))
    text = (folder / "fields.xdmf").read_text()
    (folder / "fields.xdmf").write_text(text[: len(text) // 2])
    with pytest.raises(llp.CaseError, match=r"fields.xdmf: not a readable fields file of a run \(ParseError: "):
        llp.open_fields(folder)
    # a long reason is cut at 300 characters: its HDF5 file gone, under a long folder name
    deep = run_folder(tmp_path / ("d" * 200), {"t_s": [0.0, 60.0]})
    (deep / "fields.h5").unlink()
    with pytest.raises(llp.CaseError) as err:
        llp.open_fields(deep)
    head = f"{deep / 'fields.xdmf'}: not a readable fields file of a run ("
    assert str(err.value).startswith(head + "FileNotFoundError: ") and len(str(err.value)) == len(head) + 300 + 1
    # a chemistry run's fields: the species per triangle, no displacement
    import meshio

    chem = tmp_path / "chem"
    chem.mkdir()
    with chdir(chem), meshio.xdmf.TimeSeriesWriter("fields.xdmf") as writer:
        writer.write_points_cells(np.zeros((3, 2)), [("triangle", np.array([[0, 1, 2]]))])
        for t in (0.0, 60.0):
            writer.write_data(t, cell_data={"W": [np.zeros(1)]})
    (chem / "summary.json").write_text(json.dumps({"t_s": [0.0, 60.0]}))
    with pytest.raises(llp.CaseError, match=r"holds no displacement_um \(a chemistry run's mesh does not move\)$"):
        llp.open_fields(chem).deformed(0)


class FakeCluster:
    def __init__(self, log):
        self.log = log

    def close(self):
        self.log.append("cluster closed")


def fake_dask(monkeypatch):
    import distributed

    from llpmodel.coupling.studies import sweep

    log = []

    class Client:
        def __init__(self, cluster):
            log.append(("client on", cluster))
            self.cluster = FakeCluster(log)

        def close(self):
            log.append("client closed")

    monkeypatch.setattr(distributed, "Client", Client)
    monkeypatch.setattr(sweep, "local_cluster", lambda workers: ("cluster of", workers))
    monkeypatch.setattr(sweep, "scheduler_client", lambda address: SimpleNamespace(
        close=lambda: log.append("scheduler client closed"), address=address))
    monkeypatch.setattr(sweep, "hurry", lambda cluster: log.append("hurried" if isinstance(cluster, FakeCluster)
                                                                else ("hurried", cluster)))
    monkeypatch.setattr(llp, "remove_orphans_under", lambda folder: log.append(("orphans removed", folder)))
    return log


def test_a_stop_while_the_cluster_starts_is_held_until_the_client_is_made(tmp_path, monkeypatch):
    """The stops are held from before the cluster is made to after its client is (a stop kept meanwhile
    is then delivered inside the block that closes them), or released if the start fails; a running
    scheduler holds nothing (its check has a deadline of its own)."""
    from llpmodel.coupling.studies import sweep

    log = fake_dask(monkeypatch)
    monkeypatch.setattr(sweep, "held_stops", lambda: log.append("held") or (lambda: log.append("released")))
    with llp.dask_client(workers=3, folder=tmp_path):
        assert log == ["held", ("client on", ("cluster of", 3)), "released"]
    log.clear()
    with llp.dask_client("tcp://host:8786"):
        assert log == []
    log.clear()

    def failed(workers):
        raise OSError("no ports")

    monkeypatch.setattr(sweep, "local_cluster", failed)
    with pytest.raises(OSError, match="no ports"):
        with llp.dask_client(workers=3):
            pass
    assert log == ["held", "released"]


def test_the_dask_client_its_cluster_and_a_stop(tmp_path, monkeypatch):
    log = fake_dask(monkeypatch)
    with llp.dask_client(workers=3, folder=tmp_path) as client:
        assert log == [("client on", ("cluster of", 3))]
    assert log[1:] == ["client closed", "cluster closed"]          # the client first, then its cluster
    log.clear()
    with llp.dask_client() as client:
        pass
    assert log == [("client on", ("cluster of", None)), "client closed", "cluster closed"]
    log.clear()
    with llp.dask_client("tcp://host:8786", folder=tmp_path) as client:
        assert client.address == "tcp://host:8786"
    assert log == ["scheduler client closed"]                      # a running scheduler is left running
    log.clear()
    # a stop: the workers hurried, the clients closed, the study's temporaries removed
    with pytest.raises(KeyboardInterrupt):
        with llp.dask_client(workers=2, folder=tmp_path):
            raise KeyboardInterrupt
    assert log == [("client on", ("cluster of", 2)), "hurried", "client closed", "cluster closed",
                   ("orphans removed", tmp_path)]
    log.clear()
    with pytest.raises(KeyboardInterrupt):
        with llp.dask_client(workers=2):
            raise KeyboardInterrupt
    assert log == [("client on", ("cluster of", 2)), "hurried", "client closed", "cluster closed"]
    log.clear()
    with pytest.raises(KeyboardInterrupt):
        with llp.dask_client("tcp://host:8786", folder=tmp_path):
            raise KeyboardInterrupt
    assert log == ["scheduler client closed"]
    for workers in (0, 1.5):
        with pytest.raises(llp.CaseError, match=r"^workers = .*: must be a positive whole number$"):
            with llp.dask_client(workers=workers):
                pass


def test_a_sweep_runs_on_the_client_and_returns_its_columns(tmp_path, monkeypatch):
    from llpmodel.coupling.studies import sweep

    log = fake_dask(monkeypatch)
    seen = {}

    def run_sweep(plan, out, client, progress):
        seen.update(plan=plan, out=out, client=client, log=progress)
        return [{"name": "a", "seed": 0, "E_ecm": 1, "extra": 2}]

    monkeypatch.setattr(sweep, "run_sweep", run_sweep)
    monkeypatch.setattr(sweep, "FIELDS", ("name", "seed", "status"))
    plan = SimpleNamespace(name="s", swept=("E_ecm",))
    monkeypatch.setattr(llp, "Sweep", SimpleNamespace)
    rows = llp.sweep(plan, tmp_path, workers=2, log=print)
    # the swept keys, then the table's fields; None where a row has none
    assert rows == [{"E_ecm": 1, "name": "a", "seed": 0, "status": None}]
    assert seen["plan"] is plan and seen["out"] == tmp_path and seen["log"] is print
    assert log[0] == ("client on", ("cluster of", 2))
    (tmp_path / "file").write_text("")
    with pytest.raises(llp.CaseError, match=rf"^out = '{tmp_path / 'file'}': "):
        llp.sweep(plan, tmp_path / "file")


def test_the_studies_get_their_arguments(tmp_path, monkeypatch):
    from llpmodel.coupling.studies import report, robustness, sdf1_report

    seen = {}
    monkeypatch.setattr(report, "main", lambda runs, jobs, hours, leader_hours, run, docs: seen.setdefault(
        "report", (runs, jobs, hours, leader_hours, run, docs)))
    monkeypatch.setattr(sdf1_report, "main", lambda runs, jobs, hours, run, docs: seen.setdefault(
        "sdf1", (runs, jobs, hours, run, docs)))
    llp.report("r", 2, 3.0, leader_hours=1.0, run_missing=False, docs="d")
    assert seen["report"] == (Path("r"), 2, 3.0, 1.0, False, Path("d"))
    llp.sdf1_report("r", 3, None, run_missing=True, docs="d")
    assert seen["sdf1"] == (Path("r"), 3, None, True, Path("d"))
    # the defaults: the report's runs, one at a time, the cases' own day, what is missing made, the
    # project's docs/
    from llpmodel.coupling import DOCS

    seen.clear()
    llp.report()
    llp.sdf1_report()
    assert seen == {"report": (Path("runs/report"), 1, None, None, True, Path(DOCS)),
                    "sdf1": (Path("runs/report"), 1, None, True, Path(DOCS))}
    for call in (lambda: llp.report(jobs=0), lambda: llp.sdf1_report(jobs=1.5)):
        with pytest.raises(llp.CaseError, match=r"^jobs = .*: must be a positive whole number$"):
            call()
    log = fake_dask(monkeypatch)
    monkeypatch.setattr(robustness, "load_sheets", lambda: seen.setdefault("sheets", True))
    monkeypatch.setattr(robustness, "main", lambda runs, docs, client, full, log, report: (
        runs, docs, client if client is None else "a client", full, log, report))
    assert llp.robustness("r", "d", full=False, run_missing=False, log=print, report_runs=None) == (
        Path("r"), Path("d"), None, False, print, None)
    assert seen["sheets"] and log == []
    assert llp.robustness("r", "d", workers=2, log=print) == (Path("r"), Path("d"), "a client", True, print,
                                                               Path("runs/report"))
    assert log[0] == ("client on", ("cluster of", 2))


def test_a_calibration_by_name_or_path_and_its_study(tmp_path, monkeypatch):
    from llpmodel.coupling.studies import calibrate, calibration_doc

    assert llp.load_calibration("sec32").name == "sec32"
    # a name or a path that is not there is refused as given, not as a shipped file's name
    for spec in ("nope", "nope.toml"):
        with pytest.raises(llp.CaseError, match=rf"^{spec}: no such case file$"):
            llp.load_calibration(spec)
    path = tmp_path / "small.toml"
    path.write_text(CALIBRATION.format(apc=225.0, checks=0))
    cal = llp.load_calibration(path)
    assert cal.name == "small"
    seen = {}
    monkeypatch.setattr(calibrate, "calibrate", lambda cal, out, waves, client, log, variants: seen.setdefault(
        "study", (cal.name, out, waves, client, log, variants)) and "the study")
    monkeypatch.setattr(calibration_doc, "write", lambda study, docs, out: seen.setdefault("page", (study, docs, out)))
    log = fake_dask(monkeypatch)
    assert llp.calibrate(path, tmp_path / "out", 3, run_missing=False, docs=tmp_path / "docs", log=print) == "the study"
    # the calibrated variant beside the pages: <docs>/../cases/variants
    assert seen["study"] == ("small", tmp_path / "out", 3, None, print, tmp_path / "cases" / "variants")
    assert seen["page"] == ("the study", tmp_path / "docs", tmp_path / "out") and log == []
    seen.clear()
    llp.calibrate(cal, "out", workers=2, docs=None, log=print)
    assert seen["study"][1:] == (Path("out"), 2, log and seen["study"][3], print, None) and "page" not in seen
    assert log[0] == ("client on", ("cluster of", 2))
    for waves in (0, 1.5):
        with pytest.raises(llp.CaseError, match=r"^waves = .*: must be a positive whole number$"):
            llp.calibrate(cal, "out", waves)
    seen.clear()
    with pytest.raises(llp.CaseError, match=r"^waves = 1000: "):
        llp.calibrate(cal, "out", 1000)
    assert seen == {}
