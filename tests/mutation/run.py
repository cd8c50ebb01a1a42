"""Mutation testing with mutmut 2 of the physics modules and of those that decide what a user reads
and what a run reuses (coupling/run/output.py, steptrackers.py, checkpoint.py, ...), and its report.

    python tests/mutation/run.py                 # mutate, test, write docs/testing.md's table
    python tests/mutation/run.py --group chem    # one work tree only (chem, mech-material, mech-kernels, coupling)
    python tests/mutation/run.py --module coupling/llp/transfer.py   # only these modules (repeatable; with --recheck too)
    python tests/mutation/run.py --recheck       # re-run the recorded survivors and untested, one at a time
    python tests/mutation/run.py --verify 40     # re-run 40 recorded kills per tree, one at a time
    python tests/mutation/run.py --report        # only rewrite the report from the last results

mutmut 2 mutates the source file on disk, one mutant at a time, and runs a
test command; it is used (not mutmut 3) because mutmut 3 leaves decorated
functions alone, which would skip every numba-compiled kernel.  Each group of
modules (chem, mech-material, mech-kernels, coupling) runs in its own copy of
the tree under runs/mutation/<group> (your checkout is never mutated), two at a time by
default (--jobs), and keeps mutmut's cache there: a rerun retests only the mutants
that survived, or all of them when the tests changed, and keeps the killed.  When a
group ends or is stopped its cache is copied to tests/mutation/record/ (commit it),
from which a new work tree starts: a run spread over several sessions adds up.
Each module runs only the tests that pin it, on a numba cache cleared of the
mutated module and of the modules that compile it in
(tests/mutation/mutmut_config.py), importing the work tree's own ``llpmodel``
(mutmut_config.PACKAGE), not the checkout's that the editable install names.

Mutant kinds not run: string literals (error-message text and labels, not
physics; labels are validated on construction, so a mutated gate name fails
loudly anyway) and decorators (removing @njit keeps the same arithmetic, only
slower).  Mutants judged equivalent are listed with the reason in
tests/mutation/equivalent.toml and left out of the score.
"""

from __future__ import annotations

import argparse
import ast
import fcntl
import json
import os
import random
import shlex
import shutil
import signal
import sqlite3
import subprocess
import sys
import tempfile
import threading
import tomllib
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
HERE = Path(__file__).resolve().parent
WORK = ROOT / "runs" / "mutation"
#: mutmut's caches and the rechecks, kept in the repository: a later session, on a new machine
#: with no runs/, continues the run where this one stopped
RECORD = HERE / "record"
#: work trees, each with its own mutmut cache, run side by side (--jobs)
GROUPS = {"chem": ("chem/",), "mech-material": ("mech/material.py",),
          "mech-kernels": ("mech/body.py", "mech/fem.py"), "coupling": ("coupling/",)}
sys.path.insert(0, str(HERE))
from mutmut_config import PACKAGE, TESTS, WARM, command, fresh_cache, package_path  # noqa: E402

STATUS = {"ok_killed": "killed", "killed_on_recheck": "killed (on recheck)", "bad_survived": "survived",
          "bad_timeout": "timeout", "ok_suspicious": "killed (slow)", "skipped": "skipped", "untested": "untested"}


def sync_tree(tree: Path) -> None:
    """Copy the tracked and new files (not the ignored ones) into the work tree."""
    listed = subprocess.run(["git", "ls-files", "--cached", "--others", "--exclude-standard", "-z"],
                            cwd=ROOT, check=True, capture_output=True).stdout.decode().split("\0")
    for rel in filter(None, listed):
        src, dst = ROOT / rel, tree / rel
        if src.is_file():
            dst.parent.mkdir(parents=True, exist_ok=True)
            if not dst.exists() or dst.read_bytes() != src.read_bytes():
                shutil.copy2(src, dst)
    shutil.copy2(HERE / "mutmut_config.py", tree / "mutmut_config.py")
    for stale in tree.rglob("*.py.bak"):      # left by a mutmut run that was killed
        stale.unlink()
    link_package(tree)


def link_package(tree: Path) -> None:
    """The tree's ``llpmodel`` namespace (:data:`mutmut_config.PACKAGE`): a link to each of its
    top-level folders, as pyproject.toml's package-dir maps them for the install."""
    mapping = tomllib.loads((tree / "pyproject.toml").read_text())["tool"]["setuptools"]["package-dir"]
    package = tree / PACKAGE / "llpmodel"
    package.mkdir(parents=True, exist_ok=True)
    for name, folder in mapping.items():
        if name.count(".") == 1:          # llpmodel.X = "X"; the packages below it follow their folders
            link = package / name.partition(".")[2]
            if not link.is_symlink():
                link.symlink_to(Path("..", "..", folder))


def check_isolation(tree: Path, chosen: list[str]) -> None:
    """The tests in the work tree must import the work tree's copies of the mutated modules, not the
    checkout's (which the editable install maps ``llpmodel`` to)."""
    names = ["llpmodel." + rel.removesuffix(".py").replace("/", ".") for rel in chosen]
    out = subprocess.run([sys.executable, "-c", "import importlib, sys; print(*(importlib.import_module(n)"
                          ".__file__ for n in sys.argv[1:]))", *names], cwd=tree, check=True,
                         env={**os.environ, "PYTHONPATH": package_path(tree)},
                         capture_output=True, text=True).stdout.split()
    if not all(Path(p).resolve().is_relative_to(tree.resolve()) for p in out):
        raise SystemExit(f"the work tree imports {out}, not its own copies: mutants would not be tested")


def modules(group: str) -> list[str]:
    return [rel for rel in TESTS if rel.startswith(GROUPS[group])]


@contextmanager
def locked(group: str):
    """The group's work tree, held for this process alone and synced with the checkout."""
    tree = WORK / group
    tree.mkdir(parents=True, exist_ok=True)
    with (WORK / f"{group}.lock").open("w") as lock:
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            # two mutmut runs in one tree would restore each other's mutated files
            raise SystemExit(f"{tree}: another mutation run is using this tree") from None
        sync_tree(tree)
        cache, kept = tree / ".mutmut-cache", RECORD / f"{group}.sqlite"
        if not cache.exists() and kept.exists():
            shutil.copy2(kept, cache)
        yield tree


#: a stop (:func:`_stop`) and the group's own end both keep its cache: one at a time (two backups
#: into one temporary failed with "disk I/O error")
_KEEPING = threading.Lock()


def keep(group: str) -> None:
    """Copy the group's cache into :data:`RECORD` (sqlite's backup: consistent while mutmut writes)."""
    with _KEEPING:
        _keep(group)


def _keep(group: str) -> None:
    cache = WORK / group / ".mutmut-cache"
    if not cache.exists():
        return
    RECORD.mkdir(exist_ok=True)
    tmp = RECORD / f"{group}.sqlite.tmp"
    tmp.unlink(missing_ok=True)
    src, dst = sqlite3.connect(cache), sqlite3.connect(tmp)
    try:
        src.backup(dst)
        dst.execute("VACUUM")
    finally:
        src.close()
        dst.close()
    tmp.replace(RECORD / f"{group}.sqlite")


def run_group(group: str, only: list[str] | None = None) -> int:
    """Mutate the group's modules (``only``: those of them alone; mutmut keeps the others' results)."""
    chosen = [rel for rel in modules(group) if only is None or rel in only]
    if not chosen:
        return 0
    with locked(group) as tree:
        try:
            return _run_locked(tree, group, chosen)
        finally:
            keep(group)


def _run_locked(tree: Path, group: str, chosen: list[str]) -> int:
    check_isolation(tree, chosen)
    # the baseline runs every test of the chosen modules on the unmutated tree and fills the warm numba cache
    shutil.rmtree(tree / WARM, ignore_errors=True)
    tests = {t for rel in chosen for t in TESTS[rel]}
    every_test = sorted(t for t in tests if t.split("::")[0] == t or t.split("::")[0] not in tests)
    args = [sys.executable, "-m", "mutmut", "run", "--paths-to-mutate", ",".join(chosen),
            "--runner", command(every_test, tree / WARM, tree), "--tests-dir", "tests",
            "--disable-mutation-types", "string,fstring,decorator", "--simple-output"]
    with (WORK / f"{group}.log").open("w") as log:
        # its own process group: mutmut's worker processes outlive a killed mutmut and would
        # go on mutating the tree, so a stop (see _stop) ends the whole group
        proc = subprocess.Popen(args, cwd=tree, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
        RUNNING[group] = proc
        return proc.wait()


RUNNING: dict[str, subprocess.Popen] = {}


def _stop(signum: int, _frame: object) -> None:
    for proc in RUNNING.values():
        try:
            os.killpg(proc.pid, signal.SIGTERM)
        except ProcessLookupError:
            pass
    for group, proc in RUNNING.items():
        proc.wait()
        keep(group)          # what the stopped run had found is kept
    os._exit(128 + signum)


def compiled_lines(tree: Path, group: str) -> dict[str, set[int]]:
    """Line numbers inside numba-compiled functions, per module (to show mutants reach them)."""
    out: dict[str, set[int]] = {}
    for rel in modules(group):
        tree_ = ast.parse((tree / rel).read_text())
        lines: set[int] = set()
        for node in ast.walk(tree_):
            if isinstance(node, ast.FunctionDef) and any("njit" in ast.unparse(d) for d in node.decorator_list):
                lines.update(range(node.lineno, node.end_lineno + 1))
        out[rel] = lines
    return out


def mutated_line(tree: Path, pk: int) -> tuple[str, str]:
    """The original and the mutated source line of mutant ``pk`` (from ``mutmut show``)."""
    diff = subprocess.run([sys.executable, "-m", "mutmut", "show", str(pk)], cwd=tree,
                          capture_output=True, text=True).stdout.splitlines()
    minus = [d[1:].strip() for d in diff if d.startswith("-") and not d.startswith("---")]
    plus = [d[1:].strip() for d in diff if d.startswith("+") and not d.startswith("+++")]
    return (minus[0] if minus else ""), (plus[0] if plus else "")


def mutants(tree: Path, group: str) -> list[tuple[int, str, int, str]]:
    """(id, module, 0-based line, status) of the group's mutants in mutmut's cache, in source order."""
    db = sqlite3.connect(tree / ".mutmut-cache")
    try:
        rows = db.execute("SELECT m.id, s.filename, l.line_number, m.status FROM Mutant m "
                          "JOIN Line l ON m.line = l.id JOIN SourceFile s ON l.sourcefile = s.id "
                          "ORDER BY s.filename, l.line_number, m.\"index\"").fetchall()
    finally:
        db.close()
    return [row for row in rows if row[1] in modules(group)]


def results() -> list[dict]:
    equivalent = tomllib.loads((HERE / "equivalent.toml").read_text()).get("mutant", [])
    recheck = json.loads((RECORD / "recheck.json").read_text()) if (RECORD / "recheck.json").exists() else {}
    out = []
    for group in GROUPS:
        tree = WORK / group
        if (tree / ".mutmut-cache").exists():
            out += group_results(tree, group, equivalent, recheck.get(group, {}))
        elif (RECORD / f"{group}.sqlite").exists():
            # no work tree here (another machine, or only some groups run in this session): the
            # record, with the checkout's sources
            out += group_results(ROOT, group, equivalent, recheck.get(group, {}), RECORD / f"{group}.sqlite")
    return out


def snapshot(tree: Path, group: str, into: Path, cache: Path | None = None) -> Path:
    """mutmut's cache (``cache``, default the tree's) and the group's unmutated sources, copied so
    that reading them cannot disturb a run in progress (``mutmut show`` rewrites the cache's line table)."""
    shutil.copy2(cache or tree / ".mutmut-cache", into / ".mutmut-cache")
    # a record's mutants are numbered by the lines of the sources it was committed with, which the
    # checkout may since have moved (a docstring rewrapped): those sources, where git has them
    commit = subprocess.run(["git", "log", "-1", "--format=%H", "--", str(cache)], cwd=ROOT, capture_output=True,
                            text=True).stdout.strip() if cache is not None else ""
    for rel in modules(group):
        src = tree / (rel + ".bak") if (tree / (rel + ".bak")).exists() else tree / rel
        (into / rel).parent.mkdir(parents=True, exist_ok=True)
        then = subprocess.run(["git", "show", f"{commit}:{rel}"], cwd=ROOT, capture_output=True) if commit else None
        if then is not None and then.returncode == 0:
            (into / rel).write_bytes(then.stdout)
        else:
            shutil.copy2(src, into / rel)
    return into


def group_results(tree: Path, group: str, equivalent: list[dict], recheck: dict[str, bool],
                  cache: Path | None = None) -> list[dict]:
    with tempfile.TemporaryDirectory() as tmp:
        return _group_results(snapshot(tree, group, Path(tmp), cache), group, equivalent, recheck)


def _group_results(tree: Path, group: str, equivalent: list[dict], recheck: dict[str, bool]) -> list[dict]:
    compiled = compiled_lines(tree, group)
    out = []
    for pk, filename, line_number, status in mutants(tree, group):
        if status in ("bad_survived", "untested") and recheck.get(str(pk)):
            status = "killed_on_recheck"
        entry = {"id": pk, "file": filename, "line": line_number + 1, "status": STATUS[status],
                 "compiled": line_number + 1 in compiled[filename]}
        if status in ("bad_survived", "bad_timeout"):
            entry["original"], entry["mutant"] = mutated_line(tree, pk)
            for e in equivalent:
                if (e["file"], e["original"], e["mutant"]) == (filename, entry["original"], entry["mutant"]):
                    entry["status"], entry["why"] = "equivalent", e["why"]
        out.append(entry)
    return out


def report(entries: list[dict]) -> str:
    lines = ["| module | mutants | not yet run | killed | equivalent | survived | timeout | score | "
             "in compiled code (killed/run) |", "|---|---|---|---|---|---|---|---|---|"]
    keys = ("n", "untested", "killed", "equivalent", "survived", "timeout", "cn", "ck")
    totals = dict.fromkeys(keys, 0)
    for rel in TESTS:
        mine = [e for e in entries if e["file"] == rel]
        if not mine:
            continue
        ran = [e for e in mine if e["status"] not in ("untested", "skipped")]
        row = dict(n=len(mine), untested=len(mine) - len(ran),
                   killed=sum(e["status"].startswith("killed") for e in ran),
                   equivalent=sum(e["status"] == "equivalent" for e in ran),
                   survived=sum(e["status"] == "survived" for e in ran),
                   timeout=sum(e["status"] == "timeout" for e in ran),
                   cn=sum(e["compiled"] for e in ran),
                   ck=sum(e["compiled"] and e["status"].startswith("killed") for e in ran))
        for key in keys:
            totals[key] += row[key]
        lines.append(_row(f"`{rel}`", row))
    lines.append(_row("**all**", totals))
    lines += ["", "Score: killed / (mutants run - equivalent); a timeout counts as not killed.", ""]
    if (RECORD / "verify.json").exists():
        checks = json.loads((RECORD / "verify.json").read_text())
        lines += ["Recorded kills re-run one at a time in a clean tree (`--verify`): " + "; ".join(
            f"{c['group']}" + (f" ({', '.join(Path(m).stem for m in c['modules'])})" if c.get("modules") else "")
            + f" {c['killed_again']} of {c['sampled']} killed again" for c in checks) + ".", ""]
    open_ = [e for e in entries if e["status"] in ("survived", "timeout")]
    if open_:
        lines += ["Not killed and not explained:", ""]
        lines += [f"- `{e['file']}:{e['line']}` ({e['status']}): `{e['original']}` -> `{e['mutant']}`"
                  for e in open_]
        lines.append("")
    eq = [e for e in entries if e["status"] == "equivalent"]
    if eq:
        lines += ["Equivalent mutants (tests/mutation/equivalent.toml):", ""]
        lines += [f"- `{e['file']}:{e['line']}`: `{e['original']}` -> `{e['mutant']}`: {e['why']}" for e in eq]
    return "\n".join(lines) + "\n"


def _row(name: str, r: dict) -> str:
    ran = r["n"] - r["untested"]
    score = f"{100 * r['killed'] / (ran - r['equivalent']):.1f} %" if ran > r["equivalent"] else "-"
    return (f"| {name} | {r['n']} | {r['untested']} | {r['killed']} | {r['equivalent']} | {r['survived']} | "
            f"{r['timeout']} | {score} | {r['ck']}/{r['cn']} |")


def write_report(text: str) -> None:
    """Replace the generated part of docs/testing.md (between its two markers)."""
    doc = ROOT / "docs" / "testing.md"
    begin, end = "<!-- mutation-table: begin -->", "<!-- mutation-table: end -->"
    old = doc.read_text()
    head, rest = old.split(begin)
    _, tail = rest.split(end)
    tmp = doc.with_suffix(".md.tmp")
    tmp.write_text(f"{head}{begin}\n{text}{end}{tail}")
    tmp.replace(doc)


def rerun(group: str, status: str, pick=lambda pks: pks, only: list[str] | None = None) -> dict[int, bool]:
    """Apply each chosen mutant of ``status`` (of the modules ``only``, default all) alone to a clean
    tree and run its tests: True where they fail."""
    failed, cwd = {}, Path.cwd()
    with locked(group) as tree:
        chosen = {pk: rel for pk, rel, _, st in mutants(tree, group)
                  if st == status and (only is None or rel in only)}
        os.chdir(tree)
        try:
            for pk in pick(sorted(chosen)):
                rel = chosen[pk]
                subprocess.run([sys.executable, "-m", "mutmut", "apply", str(pk)], check=True,
                               capture_output=True)
                try:
                    cmd = command(TESTS[rel], fresh_cache(rel), tree)
                    failed[pk] = subprocess.run(shlex.split(cmd), capture_output=True).returncode != 0
                finally:
                    shutil.copy2(ROOT / rel, rel)
        finally:
            os.chdir(cwd)
    return failed


def verify(group: str, n: int, only: list[str] | None = None) -> dict:
    """Re-run ``n`` mutants recorded as killed (a seeded sample; of the modules ``only``, default
    all), one at a time in a clean tree: each must fail its tests again.  A check on the recorded
    kills themselves."""
    again = rerun(group, "ok_killed", lambda pks: sorted(random.Random(0).sample(pks, min(n, len(pks)))), only)
    return {"group": group, **({"modules": sorted(only)} if only else {}), "sampled": len(again),
            "killed_again": sum(again.values()), "not_killed_again": [pk for pk, ok in again.items() if not ok]}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--report", action="store_true", help="only rewrite the report from the last run")
    parser.add_argument("--group", choices=GROUPS, action="append", help="work tree(s) to run (default: all)")
    parser.add_argument("--module", action="append", metavar="PATH", choices=TESTS,
                        help="only this module (e.g. coupling/llp/transfer.py; repeatable), in its group's tree")
    parser.add_argument("--jobs", type=int, default=min(2, os.cpu_count() or 1), help="work trees at a time")
    parser.add_argument("--recheck", action="store_true",
                        help="re-run the recorded survivors against the current tests, one at a time")
    parser.add_argument("--verify", type=int, metavar="N",
                        help="re-run N recorded kills per work tree in a clean tree (after a run)")
    args = parser.parse_args(argv)
    groups = args.group or ([g for g in GROUPS if any(m.startswith(GROUPS[g]) for m in args.module)]
                            if args.module else list(GROUPS))
    if args.recheck:
        # survivors recorded against older tests, and mutants mutmut left untested, re-run against
        # the current tests one at a time; the record keeps the earlier rechecks of other groups and modules
        done = json.loads((RECORD / "recheck.json").read_text()) if (RECORD / "recheck.json").exists() else {}
        for g in groups:
            if (WORK / g / ".mutmut-cache").exists():
                done.setdefault(g, {}).update({str(pk): ok for status in ("bad_survived", "untested")
                                               for pk, ok in rerun(g, status, only=args.module).items()})
        RECORD.mkdir(exist_ok=True)
        (RECORD / "recheck.json").write_text(json.dumps(done, indent=1))
        print(json.dumps(done, indent=1))
        return 0
    if args.verify:
        checks = [verify(g, args.verify, args.module) for g in groups if (WORK / g / ".mutmut-cache").exists()]
        # the record keeps the earlier checks of other groups and module sets
        done = {(c["group"], tuple(c.get("modules", ()))) for c in checks}
        kept = json.loads((RECORD / "verify.json").read_text()) if (RECORD / "verify.json").exists() else []
        checks = [c for c in kept if (c["group"], tuple(c.get("modules", ()))) not in done] + checks
        RECORD.mkdir(exist_ok=True)
        (RECORD / "verify.json").write_text(json.dumps(checks, indent=1))
        print(json.dumps(checks, indent=1))
        return 0
    if not args.report:
        signal.signal(signal.SIGTERM, _stop)
        signal.signal(signal.SIGINT, _stop)
        with ThreadPoolExecutor(max_workers=args.jobs) as pool:
            list(pool.map(lambda g: run_group(g, args.module), groups))
    entries = results()
    (WORK / "results.json").write_text(json.dumps(entries, indent=1))
    text = report(entries)
    print(text)
    write_report(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
