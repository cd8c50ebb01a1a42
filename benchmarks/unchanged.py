"""Behaviour unchanged: three short runs at a git revision and at this checkout, compared key for key.

    python benchmarks/unchanged.py [--before REV] [--keep DIR]

Issue 24 moved ``coupling/`` into subpackages and the three top-level folders under one import
namespace (``llpmodel.chem``, ``llpmodel.mech``, ``llpmodel.coupling``).  A move must not change a number.  This
script runs the same three runs on the code at ``REV`` (default: the last commit before the move,
:data:`BEFORE`, checked out into a temporary git worktree) and on this checkout, each in a fresh
interpreter with its own case files:

- a chemistry day: ``llp chem wt`` (24 h at h = 3 µm);
- a 3-cycle mechanics run: ``llp mech coordinated --cycles 3`` at h = 2 µm;
- a 5-cycle coupled run: the wild type meeting every cycle, ``--hours`` 5 min at h = 2 µm.

Every value of the two ``summary.json`` files must be equal, floats bit for bit (JSON keeps a
float's ``repr``, which round-trips exactly), except the keys that describe the run rather than the
model (:data:`RUN_KEYS`: wall time, paths, versions and the source hash, which may differ by
design).  It prints each difference and exits 1 if there is one.  It needs a git checkout
(the worktree) and about 5 min on 2 cores.
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent

#: the last commit before the move (issue 23's end)
BEFORE = "1d1e83b"

#: summary keys that say how, where and by which code a run was made, not what it computed
RUN_KEYS = frozenset({"wall_s", "wall_time_s", "seconds", "elapsed_s", "wall_per_cycle_s",
                      "source_version", "code_version", "versions", "out", "folder", "path",
                      "started", "finished", "host", "recording", "cache", "cache_file",
                      "timing", "timings", "time_per_step_s", "wall"})

#: the coupled case: the shipped wild type meeting every cycle, so that 5 cycles are whole
COUPLED = """
[case]
description = "issue 24's before/after comparison: the wild type, coupled every cycle"
chemistry = "{chem}"
mechanics = "{mech}"

[coupling]
c4_reading = "per_cell"
sync_interval = "60 s"

[run]
duration = "300 s"
snapshots = 2
"""

#: the runs, as ``llp`` arguments; {cases} is the revision's case folder, {work} the side's folder, {out} the run's
RUNS = {
    "chem_day": ["chem", "{cases}/wt.toml", "--no-progress", "--out", "{out}"],
    "mech_3_cycles": ["mech", "{cases}/mech/coordinated.toml", "--cycles", "3", "--mesh-size", "2",
                      "--no-progress", "--out", "{out}"],
    "coupled_5_cycles": ["run", "{work}/wt5.toml", "--mesh-size", "2", "--no-progress", "--no-cache",
                         "--out", "{out}"],
}

#: the command line's entry point: the flat layout's ``coupling.cli``, or ``llpmodel.coupling.cli``
#: of the namespace on the path, which must be the tree's (an editable install maps llpmodel to
#: this checkout, whatever the working folder)
MAIN = ("import sys, pathlib\n"
        "tree = pathlib.Path(sys.argv[1]).resolve()\n"
        "if (tree / 'coupling' / 'case.py').exists():\n"
        "    import coupling.cli as cli\n"
        "else:\n"
        "    import llpmodel.coupling.cli as cli\n"
        "where = pathlib.Path(cli.__file__).resolve()\n"
        "assert where.is_relative_to(tree), f'{where} is not in {tree}'\n"
        "sys.exit(cli.main(sys.argv[2:]))\n")


def namespace(tree: Path, parent: Path) -> Path:
    """A folder whose ``llpmodel`` links to ``tree``'s folders, to put first on the path."""
    ns = parent / "namespace"
    (ns / "llpmodel").mkdir(parents=True, exist_ok=True)
    for name in ("chem", "mech", "coupling", "cases"):
        link = ns / "llpmodel" / name
        if not link.exists():
            link.symlink_to(tree / name)
    return ns


def run_all(tree: Path, out: Path) -> dict[str, dict[str, Any]]:
    """The three runs on the code in ``tree``; their summaries by run name."""
    out.mkdir(parents=True, exist_ok=True)
    cases = tree / "cases"
    (out / "wt5.toml").write_text(COUPLED.format(chem=cases / "wt.toml", mech=cases / "mech" / "coordinated.toml"))
    summaries = {}
    for name, args in RUNS.items():
        argv = [a.format(cases=cases, work=out, out=out / name) for a in args]
        print(f"  {tree.name}: llp {' '.join(argv[:2])} ...", flush=True)
        path = tree if (tree / "coupling" / "case.py").exists() else namespace(tree, out)
        subprocess.run([sys.executable, "-c", MAIN, str(tree), *argv], cwd=tree, check=True,
                       env={"PYTHONPATH": str(path), "PATH": "/usr/bin:/bin", "HOME": str(Path.home()),
                            "LLP_CACHE_DIR": str(out / "cache")})
        (summary,) = (out / name).glob("*/summary.json")
        summaries[name] = json.loads(summary.read_text())
    return summaries


def differences(a: Any, b: Any, where: str = "") -> list[str]:
    """Where ``a`` and ``b`` differ, floats compared bit for bit, :data:`RUN_KEYS` skipped."""
    if isinstance(a, dict) and isinstance(b, dict):
        out = [f"{where}.{k}: only before" for k in a.keys() - b.keys() if k not in RUN_KEYS]
        out += [f"{where}.{k}: only after" for k in b.keys() - a.keys() if k not in RUN_KEYS]
        for k in sorted(a.keys() & b.keys()):
            if k not in RUN_KEYS:
                out += differences(a[k], b[k], f"{where}.{k}")
        return out
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return [f"{where}: {len(a)} items before, {len(b)} after"]
        return [d for i, (x, y) in enumerate(zip(a, b)) for d in differences(x, y, f"{where}[{i}]")]
    same = (a == b and type(a) is type(b)) or (isinstance(a, float) and isinstance(b, float)
                                                 and math.isnan(a) and math.isnan(b))
    return [] if same else [f"{where}: {a!r} before, {b!r} after"]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--before", default=BEFORE, help=f"the revision to compare with (default {BEFORE})")
    parser.add_argument("--keep", type=Path, help="keep the runs in this folder")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="llp-unchanged-") as tmp:
        work = args.keep or Path(tmp)
        old = Path(tmp) / "before"
        subprocess.run(["git", "worktree", "add", "--detach", str(old), args.before], cwd=ROOT, check=True,
                       capture_output=True)
        try:
            before = run_all(old, work / "before")
            after = run_all(ROOT, work / "after")
        finally:
            subprocess.run(["git", "worktree", "remove", "--force", str(old)], cwd=ROOT, check=True)
    found = 0
    for name in RUNS:
        diff = differences(before[name], after[name], name)
        found += len(diff)
        compared = len(before[name].keys() - RUN_KEYS)
        print(f"{name}: {compared} keys compared, {len(diff)} differences")
        for d in diff:
            print(f"  {d}")
    print("unchanged" if not found else f"{found} differences")
    return 1 if found else 0


if __name__ == "__main__":
    sys.exit(main())
