"""Mutation testing of the physics modules with mutmut 2, and its report.

    python tests/mutation/run.py            # mutate, test, write docs/testing.md's table
    python tests/mutation/run.py --report   # only rewrite the report from the last results

mutmut 2 mutates the source file on disk, one mutant at a time, and runs a
test command; it is used (not mutmut 3) because mutmut 3 leaves decorated
functions alone, which would skip every numba-compiled kernel.  The run
works in a copy of the tree under runs/mutation/tree (your checkout is never
mutated) and keeps mutmut's cache there: a rerun retests only the mutants
that survived, or all of them when the tests changed, and keeps the killed.
Each module runs only the tests that pin it, with a fresh numba cache per
mutant (tests/mutation/mutmut_config.py).

Mutant kinds not run: string literals (error-message text and labels, not
physics; labels are validated on construction, so a mutated gate name fails
loudly anyway) and decorators (removing @njit keeps the same arithmetic, only
slower).  Mutants judged equivalent are listed with the reason in
tests/mutation/equivalent.toml and left out of the score.
"""

from __future__ import annotations

import argparse
import ast
import json
import shutil
import sqlite3
import subprocess
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
HERE = Path(__file__).resolve().parent
WORK = ROOT / "runs" / "mutation"
TREE = WORK / "tree"
sys.path.insert(0, str(HERE))
from mutmut_config import TESTS, command  # noqa: E402

STATUS = {"ok_killed": "killed", "bad_survived": "survived", "bad_timeout": "timeout",
          "ok_suspicious": "killed (slow)", "skipped": "skipped", "untested": "untested"}


def sync_tree() -> None:
    """Copy the tracked and new files (not the ignored ones) into the work tree."""
    listed = subprocess.run(["git", "ls-files", "--cached", "--others", "--exclude-standard", "-z"],
                            cwd=ROOT, check=True, capture_output=True).stdout.decode().split("\0")
    for rel in filter(None, listed):
        src, dst = ROOT / rel, TREE / rel
        if src.is_file():
            dst.parent.mkdir(parents=True, exist_ok=True)
            if not dst.exists() or dst.read_bytes() != src.read_bytes():
                shutil.copy2(src, dst)
    shutil.copy2(HERE / "mutmut_config.py", TREE / "mutmut_config.py")


def check_isolation() -> None:
    """The tests in the work tree must import the work tree's modules, not the checkout's."""
    out = subprocess.run([sys.executable, "-c", "import chem, mech, coupling; print(chem.__file__, "
                          "mech.__file__, coupling.__file__)"], cwd=TREE, check=True,
                         capture_output=True, text=True).stdout.split()
    if not all(Path(p).resolve().is_relative_to(TREE.resolve()) for p in out):
        raise SystemExit(f"the work tree imports {out}, not its own copies: mutants would not be tested")


def run_mutmut() -> int:
    every_test = sorted({t for tests in TESTS.values() for t in tests})
    args = [sys.executable, "-m", "mutmut", "run", "--paths-to-mutate", ",".join(TESTS),
            "--runner", command(every_test), "--tests-dir", "tests",
            "--disable-mutation-types", "string,fstring,decorator", "--simple-output"]
    return subprocess.run(args, cwd=TREE).returncode


def compiled_lines() -> dict[str, set[int]]:
    """Line numbers inside numba-compiled functions, per module (to show mutants reach them)."""
    out: dict[str, set[int]] = {}
    for rel in TESTS:
        tree = ast.parse((TREE / rel).read_text())
        lines: set[int] = set()
        for node in ast.walk(tree):
            if isinstance(node, ast.FunctionDef) and any("njit" in ast.unparse(d) for d in node.decorator_list):
                lines.update(range(node.lineno, node.end_lineno + 1))
        out[rel] = lines
    return out


def mutated_line(pk: int) -> tuple[str, str]:
    """The original and the mutated source line of mutant ``pk`` (from ``mutmut show``)."""
    diff = subprocess.run([sys.executable, "-m", "mutmut", "show", str(pk)], cwd=TREE,
                          capture_output=True, text=True).stdout.splitlines()
    minus = [d[1:].strip() for d in diff if d.startswith("-") and not d.startswith("---")]
    plus = [d[1:].strip() for d in diff if d.startswith("+") and not d.startswith("+++")]
    return (minus[0] if minus else ""), (plus[0] if plus else "")


def results() -> list[dict]:
    db = sqlite3.connect(TREE / ".mutmut-cache")
    rows = db.execute("SELECT m.id, s.filename, l.line_number, m.status FROM Mutant m "
                      "JOIN Line l ON m.line = l.id JOIN SourceFile s ON l.sourcefile = s.id "
                      "ORDER BY s.filename, l.line_number, m.\"index\"").fetchall()
    compiled = compiled_lines()
    equivalent = tomllib.loads((HERE / "equivalent.toml").read_text()).get("mutant", [])
    out = []
    for pk, filename, line_number, status in rows:
        if filename not in TESTS:
            continue
        entry = {"id": pk, "file": filename, "line": line_number + 1, "status": STATUS[status],
                 "compiled": line_number + 1 in compiled[filename]}
        if status != "ok_killed":
            entry["original"], entry["mutant"] = mutated_line(pk)
            for e in equivalent:
                if (e["file"], e["original"], e["mutant"]) == (filename, entry["original"], entry["mutant"]):
                    entry["status"], entry["why"] = "equivalent", e["why"]
        out.append(entry)
    return out


def report(entries: list[dict]) -> str:
    lines = ["| module | mutants | killed | equivalent | survived | timeout | score | in compiled code (killed/all) |",
             "|---|---|---|---|---|---|---|---|"]
    totals = dict.fromkeys(("n", "killed", "equivalent", "survived", "timeout", "cn", "ck"), 0)
    for rel in TESTS:
        mine = [e for e in entries if e["file"] == rel]
        if not mine:
            continue
        n = len(mine)
        killed = sum(e["status"].startswith("killed") for e in mine)
        eq = sum(e["status"] == "equivalent" for e in mine)
        surv = sum(e["status"] == "survived" for e in mine)
        tout = sum(e["status"] == "timeout" for e in mine)
        cn = sum(e["compiled"] for e in mine)
        ck = sum(e["compiled"] and e["status"].startswith("killed") for e in mine)
        for key, v in zip(totals, (n, killed, eq, surv, tout, cn, ck)):
            totals[key] += v
        score = killed / max(n - eq, 1)
        lines.append(f"| `{rel}` | {n} | {killed} | {eq} | {surv} | {tout} | {100 * score:.1f} % | "
                     f"{ck}/{cn} |")
    t = totals
    lines.append(f"| **all** | {t['n']} | {t['killed']} | {t['equivalent']} | {t['survived']} | "
                 f"{t['timeout']} | **{100 * t['killed'] / max(t['n'] - t['equivalent'], 1):.1f} %** | "
                 f"{t['ck']}/{t['cn']} |")
    lines += ["", "Score: killed / (mutants - equivalent); a timeout counts as not killed.", ""]
    open_ = [e for e in entries if e["status"] in ("survived", "timeout", "untested", "skipped")]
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


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--report", action="store_true", help="only rewrite the report from the last run")
    args = parser.parse_args(argv)
    if not args.report:
        TREE.mkdir(parents=True, exist_ok=True)
        sync_tree()
        check_isolation()
        run_mutmut()
    entries = results()
    (WORK / "results.json").write_text(json.dumps(entries, indent=1))
    text = report(entries)
    print(text)
    write_report(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
