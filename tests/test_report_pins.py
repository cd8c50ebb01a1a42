"""Which runs ``llp report`` makes, reuses and reads (coupling/studies/report.py), with the runs and the
process pool faked: the plan's folders and lengths, the order of the work, the summaries' keys."""

from __future__ import annotations

import json
from pathlib import Path
from types import SimpleNamespace

import pytest

from llpmodel.coupling.studies import report as R
from llpmodel.coupling.cases.case import CaseError
from llpmodel.coupling.llp.c4reading import C4_READINGS


def test_the_plan_names_every_run_its_folder_and_its_length(tmp_path: Path) -> None:
    jobs = R.plan(tmp_path, hours=2.0, leader_hours=1.5)
    folders = [(c.name, p.relative_to(tmp_path).as_posix(), c.duration, c.coupling.c4_reading) for c, p in jobs]
    assert folders[:12] == ([(n, ".", 7200.0, "per_cell") for n in R.FIG4]
                            + [(n, "1.5h", 5400.0, "per_cell") for n in R.FIG5])
    # each reading on the four Fig. 4 cases at the run length; the default reading on the wild type alone
    assert folders[12:] == [(n, f"c4_readings/{r}", 7200.0, r) for r in C4_READINGS for n in R.FIG4
                            if r != R.DEFAULT_C4 or n == "wt"]
    assert R.DEFAULT_C4 == "per_cell" and len(jobs) == 12 + 3 * 4 + 1
    day = R.plan(tmp_path)
    assert [p for _, p in day[:12]] == [tmp_path] * 12 and day[0][0].duration == 86400.0
    assert {c.duration for c, _ in day[12:]} == {R.C4_HOURS * 3600.0} and R.C4_HOURS == 3.0
    same = R.plan(tmp_path, hours=2.0, leader_hours=2.0)          # leaders as long as the rest: one folder
    assert [p for _, p in same[:12]] == [tmp_path] * 12


def chem_case(name: str, chem: dict, duration: float = 1.0) -> SimpleNamespace:
    return SimpleNamespace(name=name, duration=duration,
                           chem=SimpleNamespace(resolved=lambda: {"name": name, "source": f"/{name}.toml",
                                                                  "description": name, **chem}))


def test_one_case_per_distinct_chemistry_whatever_its_name() -> None:
    a, b, c, d = (chem_case("a", {"k": 1}), chem_case("b", {"k": 2}), chem_case("c", {"k": 1}),
                  chem_case("d", {"k": 2, "j": 0}))
    assert [x.name for x in R.distinct_chemistries([a, b, c, d])] == ["c", "b", "d"]
    e = chem_case("e", {"j": 0, "k": 2})                       # d's chemistry, its keys in another order
    assert [x.name for x in R.distinct_chemistries([d, e])] == ["e"]
    assert R.distinct_chemistries([]) == []


class Pool:
    """A process pool that runs in this process; records its size and what it was given."""

    made: list = []

    def __init__(self, workers) -> None:
        Pool.made.append(workers)
        self.mapped = []

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        return None

    def map(self, fn, items):
        items = list(items)
        Pool.made.append((fn.__name__, [getattr(i, "name", None) or i[0].name for i in items]))
        return [fn(i) for i in items]


@pytest.fixture
def faked(monkeypatch):
    import llpmodel.coupling.run.coupledrun as coupledrun

    calls = []
    monkeypatch.setattr(coupledrun, "run_coupled", lambda case, parent, progress, resume:
                        calls.append((case.name, parent, progress, resume)))
    monkeypatch.setattr(coupledrun, "prepare_chemistry", lambda case: Path("/chem") / case.name)
    Pool.made = []
    monkeypatch.setattr(R, "process_pool", Pool)
    env = []
    monkeypatch.setattr(R, "environment", lambda: env.append(1))
    return SimpleNamespace(calls=calls, env=env)


def test_one_run_is_made_resumable_and_timed(tmp_path: Path, faked) -> None:
    name, parent, wall = R._run_one((SimpleNamespace(name="wt"), tmp_path))
    assert (name, parent) == ("wt", str(tmp_path)) and 0.0 <= wall < 60.0
    assert faked.calls == [("wt", tmp_path, False, True)]
    assert R._chemistry(SimpleNamespace(name="apc")) == "/chem/apc"


def test_run_all_makes_only_what_is_not_reusable_longest_first(tmp_path: Path, faked, monkeypatch) -> None:
    jobs = [(chem_case("wt", {"k": 1}, 100.0), tmp_path), (chem_case("apc", {"k": 2}, 300.0), tmp_path),
            (chem_case("wt", {"k": 1}, 50.0), tmp_path / "c4_readings" / "none"),
            (chem_case("dkk1", {"k": 3}, 200.0), tmp_path / "2h")]
    monkeypatch.setattr(R, "plan", lambda runs, hours, leader_hours: jobs)
    monkeypatch.setattr(R, "complete_run", lambda case, parent: case.name == "dkk1")
    lines = []
    timing = R.run_all(tmp_path, 3, log=lines.append)
    assert lines[0] == "report: 1 of 4 runs reusable, 3 to run, 3 at a time"
    assert lines[1].startswith("report: 2 chemistries ready after ")
    assert Pool.made[0] == 3 and faked.env == [1]
    assert Pool.made[1] == ("_chemistry", ["wt", "apc"])                  # the two distinct chemistries to run
    assert [c[0] for c in faked.calls] == ["apc", "wt", "wt"]            # 300, 100, 50 s: longest first
    assert [c[1] for c in faked.calls] == [tmp_path, tmp_path, tmp_path / "c4_readings" / "none"]
    assert list(timing["runs_s"]) == ["apc", "wt", "c4_readings/none/wt"]
    assert all(0.0 <= w < 60.0 for w in timing["runs_s"].values()) and 0.0 <= timing["total_s"] < 60.0
    assert (timing["ran"], timing["reused"]) == (3, 1)
    assert lines[2].startswith("report: apc done in ") and lines[4].startswith("report: c4_readings/none/wt done in ")
    assert 0 <= int(lines[1].split()[-2]) < 60                              # seconds since run_all began
    for line in lines[2:]:                                                  # "... done in W s (T s so far)"
        words = line.split()
        assert 0 <= int(words[-6]) < 60 and 0 <= int(words[-4].lstrip("(")) < 60, line


def write_summaries(runs: Path, jobs, skip: set[str] = frozenset()) -> None:
    for case, parent in jobs:
        key = f"{parent.relative_to(runs).as_posix()}/{case.name}"
        if key in skip:
            continue
        (parent / case.name).mkdir(parents=True, exist_ok=True)
        (parent / case.name / "summary.json").write_text(json.dumps({"key": key}))


def test_the_summaries_are_keyed_by_experiment_and_reading(tmp_path: Path) -> None:
    jobs = R.plan(tmp_path, leader_hours=2.0)
    write_summaries(tmp_path, jobs, skip={"c4_readings/none/apc"})
    out = R.load_summaries(tmp_path, leader_hours=2.0)
    assert out["wt"] == {"key": "./wt"} and out["leaders_r18"] == {"key": "2h/leaders_r18"}
    assert out["llp_mean/apc"] == {"key": "c4_readings/llp_mean/apc"}
    assert out["per_cell/wt"] == {"key": "c4_readings/per_cell/wt"}       # run itself
    assert out["per_cell/apc"] == {"key": "./apc"}                         # read off the day run
    assert "none/apc" not in out and out["none/wt"] == {"key": "c4_readings/none/wt"}
    assert len(out) == 12 + 4 * 4 - 1


def test_the_summaries_of_missing_experiments_are_refused_by_name(tmp_path: Path) -> None:
    jobs = R.plan(tmp_path, leader_hours=2.0)
    write_summaries(tmp_path, jobs, skip={"./apc", "2h/reversed_r1"})
    with pytest.raises(CaseError, match=r"no run of apc, 2h/reversed_r1 \(2 of 12 experiments missing\)"):
        R.load_summaries(tmp_path, leader_hours=2.0)


def test_the_report_is_written_from_the_runs_with_their_versions(tmp_path: Path, monkeypatch) -> None:
    from llpmodel.coupling.figures import report as figures_report

    runs, docs = tmp_path / "runs", tmp_path / "docs"
    write_summaries(runs, R.plan(runs))
    (runs / "wt" / "versions.json").write_text(json.dumps({"git_commit": "abc"}))
    seen = {}
    monkeypatch.setattr(figures_report, "fig4_png", lambda path, s, paper: path.write_text("fig4"))
    monkeypatch.setattr(figures_report, "fig5_png", lambda path, s, fig5, leader: path.write_text("fig5"))

    def markdown(summaries, paper, fig4, fig5, readings, c4_hours, timing, hours, runs_, versions, leader):
        seen.update(n=len(summaries), timing=timing, versions=versions, readings=readings, c4=c4_hours)
        return "# report\n"

    monkeypatch.setattr(figures_report, "markdown", markdown)
    path = R.main(runs, 2, docs=docs, run=False)
    assert path == docs / "reproduction.md" and path.read_text() == "# report\n"
    assert (docs / "reproduction_fig4.png").read_text() == "fig4" and (docs / "reproduction_fig5.png").exists()
    assert seen["timing"] == {"total_s": 0.0, "runs_s": {}, "ran": 0, "reused": 25}
    assert seen["versions"] == {"git_commit": "abc"} and seen["readings"] == tuple(C4_READINGS)
    assert seen["c4"] == 3.0 and seen["n"] == 12 + 4 * 4
    monkeypatch.setattr(R, "run_all", lambda runs_, jobs, hours, leader: {"ran": jobs})
    R.main(runs, 5, docs=docs)
    assert seen["timing"] == {"ran": 5}


def test_the_papers_numbers_are_those_of_sec_3_2() -> None:
    """Bow displacement after a day (µm) and mean stress (Pa) as Sec. 3.2 prints them (the same
    numbers tests/test_robustness.py's PAPER holds)."""
    assert R.PAPER == {"wt": (2480.0, 583.0), "apc": (193.0, 1236.0), "su5402": (415.0, 1068.0),
                       "dkk1": (3170.0, 781.0)}
    assert R.DOCS == Path(R.__file__).resolve().parent.parent.parent / "docs"
