"""The sweep's distance figure (coupling/figures/sweep.py): what each panel draws, for a grid of values
and for runs that each change one key from one base case."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from llpmodel.coupling.figures import sweep as F


def row(distance: float, status: str = "complete", **keys) -> dict:
    return {"status": status, "distance_um": distance, **keys}


@pytest.fixture
def drawn(monkeypatch):
    """The figures distance_png makes, kept open instead of closed."""
    figs = []
    monkeypatch.setattr(F.plt, "close", figs.append)
    return figs


def points(ax) -> list[tuple[list[float], list[float]]]:
    """(x, y) of each errorbar's data line in the panel."""
    return [(list(line.get_xdata()), list(line.get_ydata())) for line in ax.lines if line.get_marker() == "o"]


def test_one_key_at_a_time_draws_the_base_and_that_keys_runs_in_its_panel(tmp_path: Path, drawn):
    rows = [row(156.5), row(231.9, margin="50 um"), row(108.8, margin="200 um"), row(349.3, width="260 um"),
            row(80.0, margin="50 um", width="260 um")]
    F.distance_png(tmp_path / "d.png", rows, ("margin", "width"), "t")
    fig = drawn[0]
    margin, width = fig.axes[:2]
    assert [t.get_text() for t in margin.get_xticklabels()] == ["base", "50 um", "200 um"]
    assert [t.get_text() for t in width.get_xticklabels()] == ["base", "260 um"]
    # each value its own point, none joined to the base by a line, the run changing both keys in neither
    assert points(margin) == [([0, 1, 2], [156.5, 231.9, 108.8])]
    assert points(width) == [([0, 1], [156.5, 349.3])]
    assert all(line.get_linestyle() == "None" for line in margin.lines if line.get_marker() == "o")
    assert margin.get_shared_y_axes().joined(margin, width)
    assert "1 runs changing several keys not drawn" in fig._suptitle.get_text()
    assert (tmp_path / "d.png").stat().st_size > 0


def test_a_grid_draws_one_line_per_value_of_the_other_keys(tmp_path: Path, drawn):
    rows = [row(1.0 + i + 10 * j, a=a, b=b) for i, a in enumerate(("1", "2")) for j, b in enumerate(("x", "y"))]
    rows.append(row(5.0, a="2", b="y"))          # a second seed: the mean and its spread
    F.distance_png(tmp_path / "d.png", rows, ("a", "b"), "t")
    a_panel = drawn[0].axes[0]
    lines = {tuple(line.get_ydata()) for line in a_panel.lines if line.get_marker() == "o"}
    assert lines == {(1.0, 2.0), (11.0, 8.5)}
    assert [line.get_linestyle() for line in a_panel.lines if line.get_marker() == "o"] == ["-", "-"]
    assert sorted(t.get_text() for t in a_panel.get_legend().get_texts()) == ["b = x", "b = y"]
    assert "not drawn" not in drawn[0]._suptitle.get_text()


def test_more_than_four_keys_wrap_into_rows_and_spare_panels_are_hidden(tmp_path: Path, drawn):
    keys = tuple("abcde")
    rows = [row(100.0)] + [row(100.0 + i, **{k: "1"}) for i, k in enumerate(keys)]
    F.distance_png(tmp_path / "d.png", rows, keys, "t")
    axes = np.asarray(drawn[0].axes).reshape(2, 4)
    assert [ax.get_visible() for ax in axes.flat] == [True] * 5 + [False] * 3
    assert [ax.get_xlabel() for ax in axes.flat[:5]] == list(keys)


def test_a_failed_run_is_marked_where_it_stopped_in_its_keys_panel(tmp_path: Path, drawn):
    rows = [row(100.0), row(40.0, status="failed", a="1"), row(120.0, b="2")]
    F.distance_png(tmp_path / "d.png", rows, ("a", "b"), "t")
    a_panel, b_panel = drawn[0].axes[:2]
    assert [list(c.get_offsets()[0]) for c in a_panel.collections if c.get_label().startswith("failed")] == [[1, 40.0]]
    assert not [c for c in b_panel.collections if c.get_label().startswith("failed")]
    assert "1 runs failed" in drawn[0]._suptitle.get_text()
