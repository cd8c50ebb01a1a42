"""The suite's own rules, so that it passes on machines it was not written on (issue 36).

- No test compares floats with numbers or digests recorded on one machine bit for bit: no SHA-256
  (or other long hex) literal in a test; recorded series are compared within stated bounds.
- No test waits a fixed time for the program to get somewhere: ``time.sleep`` only inside a loop
  that polls for the program's own sign, and no assert on a wall-clock difference.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

TESTS = Path(__file__).resolve().parent
FILES = sorted(p for p in TESTS.rglob("*.py") if "mutation" not in p.parts)
#: a hex string as long as a digest that is stored, not computed: 32 or more hex digits
DIGEST = re.compile(r"^[0-9a-f]{32,}$")
CLOCKS = {"perf_counter", "monotonic", "time"}


def _parents(tree: ast.AST) -> dict[ast.AST, ast.AST]:
    return {child: node for node in ast.walk(tree) for child in ast.iter_child_nodes(node)}


def _is_call_of(node: ast.AST, names: set[str]) -> bool:
    return (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr in names
            and isinstance(node.func.value, ast.Name) and node.func.value.id == "time")


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.name)
def test_no_test_pins_a_digest_recorded_on_one_machine(path: Path) -> None:
    literals = [n.value for n in ast.walk(ast.parse(path.read_text()))
                if isinstance(n, ast.Constant) and isinstance(n.value, str) and DIGEST.match(n.value)]
    assert literals == [], f"{path.name}: a recorded digest; compare the values within stated bounds"


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.name)
def test_no_test_waits_a_fixed_time_or_asserts_on_the_clock(path: Path) -> None:
    tree = ast.parse(path.read_text())
    up = _parents(tree)
    fixed = []
    for node in ast.walk(tree):
        if _is_call_of(node, {"sleep"}):
            parent = up.get(node)
            while parent is not None and not isinstance(parent, (ast.While, ast.For, ast.FunctionDef)):
                parent = up.get(parent)
            # a sleep in a polling loop waits for a sign; a sleep in a program that a test runs (a
            # string) is the program's; anything else is a fixed wait
            if not isinstance(parent, (ast.While, ast.For)):
                fixed.append(node.lineno)
    clocked = [n.lineno for n in ast.walk(tree) if isinstance(n, ast.Assert)
               and any(_is_call_of(c, CLOCKS) for c in ast.walk(n.test))]
    assert fixed == [], f"{path.name}: time.sleep outside a polling loop at lines {fixed}"
    assert clocked == [], f"{path.name}: an assert on the wall clock at lines {clocked}"


def test_the_rules_see_what_they_forbid(tmp_path: Path) -> None:
    """The checks above, on a file that breaks each rule once."""
    bad = tmp_path / "bad.py"
    bad.write_text("import time\n"
                   "def test_a():\n"
                   "    time.sleep(3.0)\n"
                   "    start = time.perf_counter()\n"
                   "    assert time.perf_counter() - start < 1.0\n"
                   "    assert h == '552adcd64cef44f452934b6ca3ee3a052a7446ef5f62febc44cc373a95495b6a'\n"
                   "def test_b():\n"
                   "    while not done():\n"
                   "        time.sleep(0.05)\n")
    with pytest.raises(AssertionError, match=r"outside a polling loop at lines \[3\]"):
        test_no_test_waits_a_fixed_time_or_asserts_on_the_clock(bad)
    with pytest.raises(AssertionError, match="a recorded digest"):
        test_no_test_pins_a_digest_recorded_on_one_machine(bad)
    bad.write_text(bad.read_text().replace("    time.sleep(3.0)\n", ""))
    with pytest.raises(AssertionError, match=r"an assert on the wall clock at lines \[4\]"):
        test_no_test_waits_a_fixed_time_or_asserts_on_the_clock(bad)
