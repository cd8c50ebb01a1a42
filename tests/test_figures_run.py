"""The movie's outlines (coupling/figures/run.py): each cell and the whole LLP drawn as one polygon."""

from pathlib import Path

import numpy as np
import pytest

from llpmodel.coupling.figures.run import outline
from llpmodel.coupling.llp.mesh import LLPMesh


def _shoelace(points: np.ndarray) -> float:
    x, y = points[:, 0], points[:, 1]
    return 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


def test_each_outline_encloses_exactly_its_triangles(coarse_mesh: LLPMesh) -> None:
    m = coarse_mesh
    for region in [np.ones(len(m.triangles), bool)] + [m.cell_id == k for k in range(m.cell_id.max() + 1)]:
        loop = outline(m.triangles[region])
        assert len(set(loop.tolist())) == len(loop)
        assert _shoelace(m.points[loop]) == pytest.approx(m.areas[region].sum(), rel=1e-12)


def test_a_region_with_holes_is_refused(coarse_mesh: LLPMesh) -> None:
    with pytest.raises(ValueError, match="one simple loop"):
        outline(coarse_mesh.triangles[coarse_mesh.cell_id < 0])      # the ECM: the cells are its holes


@pytest.mark.parametrize("failure, written", [(OSError(28, "No space left on device"), []),
                                              (ValueError("no backend for .mp4"), ["movie.gif"])])
def test_the_movie_quiets_ffmpeg_and_a_full_disk_is_no_reason_for_a_gif(failure, written, coarse_mesh: LLPMesh,
                                                                         tmp_path, monkeypatch) -> None:
    """Issue 36: on a full disk ffmpeg printed two lines of its own beside llp's one, and the error was
    taken for a missing backend (a GIF was tried on the same full disk)."""
    import imageio.v2 as imageio

    from llpmodel.coupling.figures.run import movie

    calls = []

    def mimwrite(path, images, **kwargs):
        calls.append((Path(path).name, kwargs))
        if Path(path).suffix == ".mp4":
            raise failure

    monkeypatch.setattr(imageio, "mimwrite", mimwrite)
    x = coarse_mesh.points.copy()
    frames = [(0.0, x, np.ones(coarse_mesh.n_triangles), None)]
    if isinstance(failure, OSError):
        with pytest.raises(OSError):
            movie(tmp_path / "movie.mp4", coarse_mesh, frames, "t")
    else:
        assert movie(tmp_path / "movie.mp4", coarse_mesh, frames, "t") == "movie.gif"
    assert calls[0] == ("movie.mp4", {"fps": 12, "macro_block_size": 1, "ffmpeg_log_level": "quiet"})
    assert [name for name, _ in calls[1:]] == written
