"""The package's import layers (issue 24), read from the syntax trees of every module.

Every import statement counts: at module level, inside functions, under ``TYPE_CHECKING``, in
``try`` blocks.  The rules, each naming the module, the line and the import that breaks it:

- the solvers know nothing of the rest: ``chem/`` and ``mech/`` import no ``llpmodel.coupling``,
  and neither imports the other;
- ``coupling/`` imports only downward, bottom to top
  ``[files, limits, stats, stops] < llp < cases < figures < run < studies < api < cli < launch`` (the same layer is
  allowed; figures import the LLP and the solvers, not the case files, so that runs and studies
  can both draw; see :data:`MAY_IMPORT`);
- no import cycle between modules, printed as one when there is;
- no import names the old layout's top-level ``chem``, ``mech`` or ``coupling``.

The checker is run on the repository and on small synthetic trees that break one rule each, so
that each rule is seen to fail.
"""

from __future__ import annotations

import ast
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = "llpmodel"
FOLDERS = ("chem", "mech", "coupling")
#: the modules at the base of coupling/: the package's own ``__init__`` (ROOT) and these (``stats``:
#: the subpackage of designs, emulators and history matching, which knows nothing of the model)
BASE = ("files", "limits", "stats", "stops")
#: what each layer may import (besides itself); the solvers are the layers ``chem`` and ``mech``
MAY_IMPORT: dict[str, frozenset[str]] = {
    "chem": frozenset(),
    "mech": frozenset(),
    "base": frozenset(),
    "llp": frozenset({"base", "chem", "mech"}),
    "cases": frozenset({"base", "chem", "mech", "llp"}),
    "figures": frozenset({"base", "chem", "mech", "llp"}),
    "run": frozenset({"base", "chem", "mech", "llp", "cases", "figures"}),
    "studies": frozenset({"base", "chem", "mech", "llp", "cases", "figures", "run"}),
    "api": frozenset({"base", "chem", "mech", "llp", "cases", "figures", "run", "studies"}),
    "cli": frozenset({"base", "chem", "mech", "llp", "cases", "figures", "run", "studies", "api"}),
    "launch": frozenset({"base", "chem", "mech", "llp", "cases", "figures", "run", "studies", "api", "cli"}),
}


@dataclass(frozen=True)
class Import:
    module: str     # the importing module, e.g. llpmodel.coupling.run.coupled
    target: str     # the module imported (for ``from M import N``: M.N if that is a module, else M)
    line: int
    text: str       # the statement as written

    def where(self) -> str:
        return f"{self.module} line {self.line}: `{self.text}`"


def modules(root: Path) -> dict[str, Path]:
    """Every module under ``root``'s chem/, mech/ and coupling/, by its name in the package."""
    found = {}
    for folder in FOLDERS:
        for path in sorted((root / folder).rglob("*.py")):
            parts = path.relative_to(root).with_suffix("").parts
            found[".".join((PACKAGE, *(parts[:-1] if parts[-1] == "__init__" else parts)))] = path
    return found


def imports(name: str, path: Path, known: set[str]) -> Iterator[Import]:
    """The imports of module ``name`` (file ``path``), relative ones resolved."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield Import(name, alias.name, node.lineno, ast.unparse(node))
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                anchor = ".".join(package.split(".")[:len(package.split(".")) - node.level + 1])
                base = f"{anchor}.{node.module}" if node.module else anchor
            else:
                base = node.module or ""
            for alias in node.names:
                sub = f"{base}.{alias.name}"
                yield Import(name, sub if sub in known else base, node.lineno, ast.unparse(node))


def layer(module: str) -> str:
    """The layer of a module of the package: ``chem``, ``mech``, ``base``, or coupling's subpackage."""
    parts = module.split(".")
    if parts[1] != "coupling":
        return parts[1]
    return "base" if len(parts) == 2 or parts[2] in BASE else parts[2]


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """One shortest cycle through each group of modules that import each other, from the group's first."""
    reach = {}
    for start in graph:
        seen, todo = set(), list(graph[start])
        while todo:
            if (n := todo.pop()) not in seen:
                seen.add(n)
                todo.extend(graph[n])
        reach[start] = seen
    on_cycle = sorted(n for n in graph if n in reach[n])
    found, covered = [], set()
    for start in on_cycle:
        if start in covered:
            continue
        group = {n for n in on_cycle if n in reach[start] and start in reach[n]}
        covered |= group
        paths, cycle = {start: [start]}, None       # breadth first: the shortest way back to start
        frontier = [start]
        while cycle is None:
            nxt = []
            for n in frontier:
                for m in sorted(graph[n] & group):
                    if m == start:
                        cycle = cycle or [*paths[n], start]
                    elif m not in paths:
                        paths[m] = [*paths[n], m]
                        nxt.append(m)
            frontier = nxt
        found.append(cycle)
    return found


def violations(root: Path) -> list[str]:
    """Every break of the rules in the tree at ``root``, one line each."""
    found = modules(root)
    known = set(found)
    out = []
    graph: dict[str, set[str]] = {name: set() for name in found}
    for name, path in found.items():
        for imp in imports(name, path, known):
            top = imp.target.partition(".")[0]
            if top in FOLDERS:
                out.append(f"{imp.where()} imports the old top-level `{top}` (now `{PACKAGE}.{top}`)")
                continue
            if top != PACKAGE:
                continue
            if imp.target not in known:
                out.append(f"{imp.where()} imports {imp.target}, which is no module of the package")
                continue
            if imp.target != name:
                graph[name].add(imp.target)
            mine, theirs = layer(name), layer(imp.target)
            if mine not in MAY_IMPORT:
                out.append(f"{imp.where()}: {name} is in no layer (add its subpackage to MAY_IMPORT)")
            elif theirs != mine and theirs not in MAY_IMPORT[mine]:
                out.append(f"{imp.where()}: {mine} may not import {theirs} ({imp.target})")
    out += [f"import cycle: {' -> '.join(c)}" for c in cycles(graph)]
    return out


def test_the_package_keeps_its_layers() -> None:
    found = modules(ROOT)
    # the checker reads the real tree: every subpackage and a module of each (else it proves nothing)
    assert {layer(m) for m in found} == set(MAY_IMPORT)
    assert {"llpmodel.chem.solver", "llpmodel.mech.fem", "llpmodel.coupling", "llpmodel.coupling.cli",
            "llpmodel.coupling.run.coupled", "llpmodel.coupling.studies.report"} <= set(found)
    broken = violations(ROOT)
    assert not broken, "\n".join(broken)


def test_the_checker_sees_imports_that_the_package_makes() -> None:
    """The rules are read from statements that exist: the layers import what they are allowed to."""
    found = modules(ROOT)
    edges = {(layer(i.module), layer(i.target)) for name, path in found.items()
             for i in imports(name, path, set(found)) if i.target in found}
    assert {("llp", "base"), ("cases", "llp"), ("cases", "chem"), ("figures", "llp"), ("run", "cases"),
            ("run", "figures"), ("studies", "run"), ("api", "studies"), ("cli", "api")} <= edges


# A small tree that keeps every rule, with a leaf in each layer that imports nothing back, so that
# one broken import breaks one rule.
CLEAN = {
    "chem/__init__.py": "from llpmodel.chem.model import SPECIES\n",
    "chem/model.py": "SPECIES = ('W', 'F', 'c4', 'c7')\n",
    "mech/__init__.py": "",
    "mech/fem.py": "import numpy as np\n",
    "coupling/__init__.py": "from pathlib import Path\nROOT = Path(__file__).parent\n",
    "coupling/files.py": "import os\n",
    "coupling/limits.py": "",
    "coupling/llp/__init__.py": "",
    "coupling/llp/mesh.py": "from llpmodel.chem.model import SPECIES\nfrom llpmodel.mech import fem\n"
                            "from llpmodel.coupling.files import os\n",
    "coupling/llp/units.py": "",
    "coupling/cases/__init__.py": "",
    "coupling/cases/case.py": "from llpmodel.coupling import ROOT\nfrom llpmodel.coupling.llp.mesh import SPECIES\n",
    "coupling/figures/__init__.py": "",
    "coupling/figures/run.py": "from llpmodel.coupling.llp import mesh\n",
    "coupling/run/__init__.py": "",
    "coupling/run/coupled.py": "from llpmodel.coupling.cases.case import ROOT\nfrom llpmodel.coupling.figures import run\n",
    "coupling/run/output.py": "",
    "coupling/studies/__init__.py": "",
    "coupling/studies/report.py": "from llpmodel.coupling.run.coupled import ROOT\n",
    "coupling/api.py": "from llpmodel.coupling.studies.report import ROOT\n",
    "coupling/cli.py": "import llpmodel.coupling.api as llp\n",
}

BROKEN = {
    "chem imports coupling": (
        {"chem/model.py": "def f():\n    from llpmodel.coupling.llp.units import x\n"},
        ["llpmodel.chem.model line 2: `from llpmodel.coupling.llp.units import x`: chem may not import llp "
         "(llpmodel.coupling.llp.units)"]),
    "mech imports chem": (
        {"mech/fem.py": "import llpmodel.chem.model\n"},
        ["llpmodel.mech.fem line 1: `import llpmodel.chem.model`: mech may not import chem (llpmodel.chem.model)"]),
    "mech imports coupling's base": (
        {"mech/fem.py": "from llpmodel.coupling import limits\n"},
        ["llpmodel.mech.fem line 1: `from llpmodel.coupling import limits`: mech may not import base "
         "(llpmodel.coupling.limits)"]),
    "base imports the LLP": (
        {"coupling/limits.py": "from llpmodel.coupling.llp.units import x\n"},
        ["llpmodel.coupling.limits line 1: `from llpmodel.coupling.llp.units import x`: base may not import llp "
         "(llpmodel.coupling.llp.units)"]),
    "upward under TYPE_CHECKING": (
        {"coupling/llp/units.py": "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n"
                                  "    from llpmodel.coupling.run.output import Folder\n"},
        ["llpmodel.coupling.llp.units line 3: `from llpmodel.coupling.run.output import Folder`: llp may not "
         "import run (llpmodel.coupling.run.output)"]),
    "upward, relative, in a function": (
        {"coupling/cases/case.py": CLEAN["coupling/cases/case.py"] + "def f():\n    from ..run import output\n"},
        ["llpmodel.coupling.cases.case line 4: `from ..run import output`: cases may not import run "
         "(llpmodel.coupling.run.output)"]),
    "figures import a case file": (
        {"coupling/figures/run.py": "from llpmodel.coupling.cases import case\n"},
        ["llpmodel.coupling.figures.run line 1: `from llpmodel.coupling.cases import case`: figures may not "
         "import cases (llpmodel.coupling.cases.case)"]),
    "a run imports a study": (
        {"coupling/run/output.py": "try:\n    import llpmodel.coupling.studies.report\nexcept ImportError:\n"
                                   "    pass\n"},
        ["llpmodel.coupling.run.output line 2: `import llpmodel.coupling.studies.report`: run may not import "
         "studies (llpmodel.coupling.studies.report)"]),
    "a study imports the command line": (
        {"coupling/studies/sweep.py": "from llpmodel.coupling.cli import llp\n"},
        ["llpmodel.coupling.studies.sweep line 1: `from llpmodel.coupling.cli import llp`: studies may not "
         "import cli (llpmodel.coupling.cli)"]),
    "two modules import each other": (
        {"coupling/run/output.py": "from llpmodel.coupling.run import coupled\n",
         "coupling/run/coupled.py": CLEAN["coupling/run/coupled.py"] + "from llpmodel.coupling.run.output import x\n"},
        ["import cycle: llpmodel.coupling.run.coupled -> llpmodel.coupling.run.output -> "
         "llpmodel.coupling.run.coupled"]),
    "a cycle of three": (
        {"coupling/llp/units.py": "from llpmodel.coupling.llp.mesh import SPECIES\n",
         "coupling/llp/mesh.py": CLEAN["coupling/llp/mesh.py"] + "from llpmodel.coupling.llp.extra import y\n",
         "coupling/llp/extra.py": "def f():\n    import llpmodel.coupling.llp.units\n"},
        ["import cycle: llpmodel.coupling.llp.extra -> llpmodel.coupling.llp.units -> llpmodel.coupling.llp.mesh "
         "-> llpmodel.coupling.llp.extra"]),
    "a package that imports its module that imports it": (
        {"chem/model.py": "from llpmodel.chem import SPECIES\n"},
        ["import cycle: llpmodel.chem -> llpmodel.chem.model -> llpmodel.chem"]),
    "the old top-level coupling": (
        {"coupling/run/output.py": "from coupling.mesh import llp_mesh\n"},
        ["llpmodel.coupling.run.output line 1: `from coupling.mesh import llp_mesh` imports the old top-level "
         "`coupling` (now `llpmodel.coupling`)"]),
    "the old top-level chem, in a function": (
        {"coupling/llp/units.py": "def f():\n    import chem.model as m\n"},
        ["llpmodel.coupling.llp.units line 2: `import chem.model as m` imports the old top-level `chem` "
         "(now `llpmodel.chem`)"]),
    "a module that does not exist": (
        {"coupling/llp/units.py": "from llpmodel.coupling.llp.meshes import x\n"},
        ["llpmodel.coupling.llp.units line 1: `from llpmodel.coupling.llp.meshes import x` imports "
         "llpmodel.coupling.llp.meshes, which is no module of the package"]),
    "a subpackage in no layer": (
        {"coupling/extra/__init__.py": "", "coupling/extra/x.py": "from llpmodel.coupling import files\n"},
        ["llpmodel.coupling.extra.x line 1: `from llpmodel.coupling import files`: llpmodel.coupling.extra.x is "
         "in no layer (add its subpackage to MAY_IMPORT)"]),
}


def tree(root: Path, files: dict[str, str]) -> Path:
    for name, text in files.items():
        (root / name).parent.mkdir(parents=True, exist_ok=True)
        (root / name).write_text(text)
    return root


def test_a_tree_that_keeps_the_rules_passes(tmp_path: Path) -> None:
    assert violations(tree(tmp_path, CLEAN)) == []


@pytest.mark.parametrize("name", sorted(BROKEN))
def test_each_rule_fails_on_a_tree_that_breaks_it(name: str, tmp_path: Path) -> None:
    change, expected = BROKEN[name]
    assert violations(tree(tmp_path, CLEAN | change)) == expected
