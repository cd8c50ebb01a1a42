"""The package installs like one (issue 24, item 5).

A wheel built from the checkout holds every module of chem/, mech/ and coupling/ and every shipped
case file, under the one import name ``llpmodel``, and nothing else (no tests/, docs/,
benchmarks/, no top-level ``chem``, ``mech`` or ``coupling``).  Installed into a fresh
environment, its ``llp`` runs a coupled case and a chemistry case from a folder outside the
checkout, finding the bases and the case by the names of the files the wheel carries.

The fresh environment sees this one's dependencies through a ``deps.pth`` whose one line is this
environment's site-packages: a plain path line puts the folder on ``sys.path`` but does not run
the ``.pth`` files inside it, so the editable install's finder (which maps ``llpmodel`` to the
checkout) stays inactive there and ``llpmodel`` can come only from the wheel.  Nothing is
downloaded: the wheel is built without build isolation, by this environment's setuptools (the
``test`` extra's ``setuptools>=77``), and installed with ``--no-index``.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from dataclasses import dataclass
from pathlib import Path

import pytest

from llpmodel.coupling.run.output import source_version

ROOT = Path(__file__).resolve().parent.parent
TIMEOUT_S = 600
#: the repository folders whose files the wheel carries, and which of their files
CODE = ("chem", "mech", "coupling")
DATA = "cases"

#: a coupled case outside the checkout that names the shipped bases by name: one 60 s cycle
SHORT_CASE = """\
[case]
description = "wheel test: the shipped wild type, by name, meeting every cycle"
chemistry = "wt"
mechanics = "coordinated"
[coupling]
c4_reading = "per_cell"
sync_interval = "60 s"
[run]
duration = "60 s"
snapshots = 1
"""


def checkout_files() -> list[str]:
    """The checkout's files as git sees them: tracked, and new ones not ignored (what a clean clone
    of the next commit holds; no caches, run folders or build leftovers)."""
    if not (ROOT / ".git").exists():
        pytest.skip("not a git checkout: the wheel test builds from one")
    listed = subprocess.run(["git", "-C", str(ROOT), "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
                            capture_output=True, text=True, check=True).stdout
    return sorted(p for p in listed.split("\0") if p and (ROOT / p).is_file())


def shipped(files: list[str]) -> set[str]:
    """Where each file the wheel must carry lies in it: every module, every case file."""
    return {f"llpmodel/{p}" for p in files
            if p.startswith(f"{DATA}/") or (p.partition("/")[0] in CODE and p.endswith(".py"))}


def check(cmd: list[str | Path], **kwargs: object) -> subprocess.CompletedProcess:
    """Run ``cmd``; fail with its output's tail when it does not exit 0."""
    done = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, timeout=TIMEOUT_S, **kwargs)
    assert done.returncode == 0, f"{cmd} exited {done.returncode}:\n{done.stdout[-3000:]}\n{done.stderr[-3000:]}"
    return done


@dataclass(frozen=True)
class Installed:
    venv: Path
    site: Path          # the fresh environment's own site-packages
    elsewhere: Path     # a working folder outside the checkout
    env: dict[str, str]

    @property
    def python(self) -> Path:
        return self.venv / "bin" / "python"

    @property
    def llp(self) -> Path:
        return self.venv / "bin" / "llp"


@pytest.fixture(scope="module")
def files() -> list[str]:
    return checkout_files()


@pytest.fixture(scope="module")
def wheel(files: list[str], tmp_path_factory: pytest.TempPathFactory) -> Path:
    # built from a copy: an in-tree build leaves build/ and *.egg-info in the checkout, and a
    # module deleted since an earlier build would ride along from build/lib into the wheel
    src = tmp_path_factory.mktemp("src")
    for name in files:
        (src / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / name, src / name)
    dist = tmp_path_factory.mktemp("dist")
    check([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "--no-index", "--quiet",
           "--wheel-dir", dist, src])
    (built,) = dist.glob("llpmodel-*.whl")
    return built


@pytest.fixture(scope="module")
def installed(wheel: Path, tmp_path_factory: pytest.TempPathFactory) -> Installed:
    venv = tmp_path_factory.mktemp("venv")
    check([sys.executable, "-m", "venv", "--without-pip", "--clear", venv])
    # installed before deps.pth exists, so that this pip sees no other llpmodel in that environment
    check([sys.executable, "-m", "pip", "--python", venv / "bin" / "python", "install", "--no-deps", "--no-index",
           "--quiet", wheel])
    site = Path(check([venv / "bin" / "python", "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"])
                .stdout.strip())
    deps = dict.fromkeys([sysconfig.get_path("purelib"), sysconfig.get_path("platlib")])
    (site / "deps.pth").write_text("".join(f"{p}\n" for p in deps))
    elsewhere = tmp_path_factory.mktemp("elsewhere")
    assert not elsewhere.resolve().is_relative_to(ROOT)
    # PYTHONPATH could bring the checkout back; LLP_CASES_DIR would replace the cases the wheel carries
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV", "LLP_CASES_DIR")}
    env |= {"PYTHONNOUSERSITE": "1", "LLP_CACHE_DIR": str(tmp_path_factory.mktemp("cache"))}
    return Installed(venv, site, elsewhere, env)


@pytest.fixture(scope="module")
def runs(installed: Installed) -> dict[str, Path]:
    """``llp run`` on the short case and ``llp chem wt --hours 0.1``, side by side (2 cores), each
    into ``runs/`` of the outside folder (the default ``--out``); the run folders by command."""
    (installed.elsewhere / "short.toml").write_text(SHORT_CASE)
    commands = {"run": [installed.llp, "run", "short.toml", "--mesh-size", "3", "--no-progress"],
                "chem": [installed.llp, "chem", "wt", "--hours", "0.1", "--no-progress"]}
    logs, started = {}, {}
    for name, cmd in commands.items():
        logs[name] = installed.elsewhere / f"{name}.log"
        with logs[name].open("w") as log:     # to a file: two pipes read one after the other can block
            started[name] = subprocess.Popen([str(c) for c in cmd], cwd=installed.elsewhere, env=installed.env,
                                             stdout=log, stderr=subprocess.STDOUT)
    try:
        codes = {name: process.wait(timeout=TIMEOUT_S) for name, process in started.items()}
    finally:
        for process in started.values():
            if process.poll() is None:
                process.kill()
    for name, code in codes.items():
        assert code == 0, f"llp {name} exited {code}:\n{logs[name].read_text()[-3000:]}"
    return {"run": installed.elsewhere / "runs" / "short", "chem": installed.elsewhere / "runs" / "wt"}


def test_the_wheel_holds_every_module_and_case_file_and_nothing_else(files: list[str], wheel: Path) -> None:
    expected = shipped(files)
    # the checkout's listing is the real tree (else the comparison below would prove nothing)
    assert {"llpmodel/coupling/run/coupled.py", "llpmodel/coupling/llp/mesh.py", "llpmodel/mech/fem.py",
            "llpmodel/chem/solver.py", "llpmodel/cases/wt.toml", "llpmodel/cases/variants/dkk1_polarised.toml",
            "llpmodel/cases/sweeps/robustness/full_fidelity/default_full.toml"} <= expected
    with zipfile.ZipFile(wheel) as z:
        names = z.namelist()
        (info,) = {n.partition("/")[0] for n in names if n.partition("/")[0].endswith(".dist-info")}
        top_level = z.read(f"{info}/top_level.txt").decode().split()
        entry_points = z.read(f"{info}/entry_points.txt").decode()
    held = {n for n in names if not n.startswith(f"{info}/")}
    assert not expected - held, f"missing from the wheel (pyproject.toml packages/package-data): {sorted(expected - held)}"
    assert not held - expected, f"in the wheel but not shipped: {sorted(held - expected)}"
    assert top_level == ["llpmodel"]
    assert "llp = llpmodel.coupling.launch:main" in entry_points


def test_the_fresh_environment_imports_the_wheel_and_no_old_top_level_name(installed: Installed) -> None:
    probe = ("import importlib.util, json, llpmodel, llpmodel.coupling as c; "
             "print(json.dumps({'file': c.__file__, 'root': str(c.ROOT), 'docs': str(c.DOCS), "
             "'path': list(llpmodel.__path__), "
             "'old': [n for n in ('chem', 'mech', 'coupling') if importlib.util.find_spec(n)]}))")
    seen = json.loads(check([installed.python, "-c", probe], cwd=installed.elsewhere, env=installed.env).stdout)
    site = installed.site.resolve()
    assert Path(seen["file"]).resolve().is_relative_to(site), seen["file"]
    assert not Path(seen["file"]).resolve().is_relative_to(ROOT)
    assert Path(seen["root"]).resolve() == site / "llpmodel"
    assert seen["docs"] == "docs"            # the wheel carries no docs/: pages go to the working folder's
    assert [Path(p).resolve() for p in seen["path"]] == [site / "llpmodel"]
    assert seen["old"] == []


def test_llp_run_from_elsewhere_runs_the_bases_the_wheel_carries(installed: Installed, runs: dict[str, Path]) -> None:
    folder = runs["run"]
    cases = installed.site.resolve() / "llpmodel" / "cases"
    s = json.loads((folder / "summary.json").read_text())
    assert s["status"] == "complete" and s["cycles"] == 1 and s["steps"] == 10 and s["t_s"][-1] == 60.0
    assert s["chemistry"]["replayed_from_cache"] is False
    assert s["chemistry"]["final_region_means"]["W_front"] > 0.5       # W rises in the front within the minute
    config = json.loads((folder / "config.json").read_text())
    assert Path(config["chemistry"]["source"]) == cases / "wt.toml"
    assert Path(config["mechanics"]["source"]) == cases / "mech" / "coordinated.toml"
    # the wheel's physics is the checkout's, statement for statement
    assert json.loads((folder / "versions.json").read_text())["physics_code"] == source_version()


def test_llp_chem_by_name_from_elsewhere(installed: Installed, runs: dict[str, Path]) -> None:
    folder = runs["chem"]
    s = json.loads((folder / "summary.json").read_text())
    assert s["case"] == "wt" and s["t_end_h"] == 0.1 and s["region_means"]["t_h"][-1] == pytest.approx(0.1)
    front, rear = s["final_region_means"]["W_front"], s["final_region_means"]["W_rear"]
    assert front > 0.5 and rear < front                                # Wnt high in the front, as seeded
    config = json.loads((folder / "config.json").read_text())
    assert Path(config["source"]) == installed.site.resolve() / "llpmodel" / "cases" / "wt.toml"
