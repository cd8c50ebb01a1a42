"""The docs name files and functions that exist: docs/model.md maps each equation to the code that holds it."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
DOCS = sorted([ROOT / "README.md", *(ROOT / "docs").glob("*.md")])
#: `chem/model.py`, or `chem/model.py: VARIANTS` / `coupling/run/steptrackers.py: StressReadings`
REFERENCE = re.compile(r"`((?:chem|mech|coupling)/[\w/]+\.py)(?::\s*([A-Za-z_]\w*))?")


def defined(path: Path) -> set[str]:
    """The top-level and class-level names ``path`` defines."""
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            names.add(node.name)
        elif isinstance(node, ast.Assign):
            names.update(t.id for t in node.targets if isinstance(t, ast.Name))
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            names.add(node.target.id)
    return names


def references(text: str) -> list[tuple[str, str | None]]:
    return [(m.group(1), m.group(2)) for m in REFERENCE.finditer(text)]


def test_the_reference_pattern_reads_paths_and_names() -> None:
    assert references("a `chem/model.py: VARIANTS` b `coupling/llp/mesh.py` c `docs/x.py`") == [
        ("chem/model.py", "VARIANTS"), ("coupling/llp/mesh.py", None)]


def test_model_md_names_the_code_of_every_equation_section() -> None:
    text = (ROOT / "docs" / "model.md").read_text()
    sections = [s for s in re.split(r"\n## ", text)[1:] if re.search(r"Eqs?\.? \d", s.splitlines()[0])]
    assert len(sections) >= 5
    for section in sections:
        assert references(section), f"docs/model.md, section {section.splitlines()[0]!r}: names no code"


@pytest.mark.parametrize("doc", DOCS, ids=lambda p: p.name)
def test_every_file_and_name_a_doc_cites_exists(doc: Path) -> None:
    missing = []
    for path, name in references(doc.read_text()):
        file = ROOT / path
        if not file.exists():
            missing.append(path)
        elif name and name not in defined(file):
            missing.append(f"{path}: {name}")
    assert not missing, f"{doc.name} cites what does not exist: {sorted(set(missing))}"


@pytest.mark.parametrize("doc", [*DOCS, ROOT / "examples" / "README.md"], ids=lambda p: p.name)
def test_every_relative_link_of_a_doc_exists(doc: Path) -> None:
    links = re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", doc.read_text())
    missing = [link for link in links if "://" not in link and not (doc.parent / link).exists()]
    assert not missing, f"{doc.name} links to what does not exist: {missing}"
