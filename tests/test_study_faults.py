"""A study's page (``llp report``, ``llp robustness``) is replaced only by a page made from runs, and
only whole: a folder with no runs is refused in one line, and a failure while writing leaves the old
page and figures as they were."""

from __future__ import annotations

import pytest

from llpmodel.coupling.cli import main

PAGES = {"robustness": ("robustness.md", "robustness.png"),
         "report": ("reproduction.md", "reproduction_fig4.png", "reproduction_fig5.png")}


def committed_pages(docs, command: str) -> dict[str, bytes]:
    docs.mkdir()
    for name in PAGES[command]:
        (docs / name).write_bytes(f"the committed {name}".encode())
    return {p.name: p.read_bytes() for p in docs.iterdir()}


@pytest.mark.parametrize("command", ["robustness", "report"])
@pytest.mark.parametrize("runs", ["no_such_runs", "empty"])
def test_a_study_with_no_runs_to_read_refuses_and_leaves_its_page(command: str, runs: str, tmp_path, capsys) -> None:
    docs = tmp_path / "docs"
    before = committed_pages(docs, command)
    folder = tmp_path / runs
    if runs == "empty":
        folder.mkdir()
    assert main([command, "--no-run", "--runs", str(folder), "--docs", str(docs)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"llp: error: --runs {folder}: ") and err.count("\n") == 1, err
    assert {p.name: p.read_bytes() for p in docs.iterdir()} == before
    assert folder.exists() == (runs == "empty") and not any(tmp_path.glob("**/*.partial*"))


def test_a_page_that_fails_half_way_leaves_the_old_page_and_figure(tmp_path, monkeypatch) -> None:
    """The figure is drawn, then the text fails: neither replaces its committed file."""
    from llpmodel.coupling.studies import robustness, robustness_doc

    from .test_robustness import test_the_map_is_written_from_runs

    test_the_map_is_written_from_runs(tmp_path)       # made-up runs under tmp_path, a first page
    docs = tmp_path / "docs"
    for page in docs.iterdir():          # the same runs would draw the same bytes: mark the old ones
        page.write_bytes(b"the committed " + page.name.encode())
    before = {p.name: p.read_bytes() for p in docs.iterdir()}

    def broken(*args, **kwargs):
        raise RuntimeError("the text fails")

    monkeypatch.setattr(robustness_doc, "markdown", broken)
    with pytest.raises(RuntimeError, match="the text fails"):
        robustness.main(tmp_path, docs, client=None, full=False)
    assert {p.name: p.read_bytes() for p in docs.iterdir()} == before
