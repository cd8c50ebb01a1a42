"""Cost and mesh convergence of one simulated day of chemistry, per embryo.

    python benchmarks/chem_mesh.py [--factor 4] [--hours 24]

For each case in cases/ (wt, apc, su5402, dkk1): the wall time of the run at
the case's mesh size h and on the coarsest mesh with at least ``factor`` times
as many triangles (h / 2 gives only 3x: resolving the cells sets a floor), and
the largest change of any region mean (8 of them) between the two at 2 h and
at the end.  Prints a Markdown table (docs/benchmarks.md).
Do not run it beside other heavy work: the times are wall-clock.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from llpmodel.coupling.cases.case import load_case
from llpmodel.coupling.run.chemrun import simulate
from llpmodel.coupling.llp.mesh import llp_mesh

CASES = Path(__file__).resolve().parent.parent / "cases"


def means_at(series: dict[str, list[float]], hours: float) -> np.ndarray:
    t = np.asarray(series["t_h"])
    k = int(np.argmin(np.abs(t - hours)))
    if abs(t[k] - hours) > 1e-9:
        raise RuntimeError(f"no step landed on {hours} h")
    return np.array([v[k] for name, v in series.items() if name != "t_h"])


def run(path: Path, mesh_size: float, hours: float) -> tuple[float, int, np.ndarray, np.ndarray]:
    case = load_case(path).with_overrides(mesh_size=mesh_size, hours=hours)
    mesh = llp_mesh(case.geometry.layout(), case.geometry.mesh_size)   # cached: not timed
    start = time.perf_counter()
    _, _, means, _ = simulate(case, mesh)
    wall = time.perf_counter() - start
    return wall, mesh.n_triangles, means_at(means.series, 2.0), means_at(means.series, hours)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--factor", type=float, default=4.0)
    ap.add_argument("--hours", type=float, default=24.0)
    args = ap.parse_args()
    print("| embryo | h (µm) | triangles | wall (s) | fine h (µm) | triangles | wall (s) | ratio "
          f"| max Δ region mean at 2 h | at {args.hours:g} h |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name in ("wt", "apc", "su5402", "dkk1"):
        path = CASES / f"{name}.toml"
        case = load_case(path)
        h = case.geometry.mesh_size
        n_default = llp_mesh(case.geometry.layout(), h).n_triangles
        fine = h / 2
        while llp_mesh(case.geometry.layout(), fine).n_triangles < args.factor * n_default:
            fine *= 0.9
        w0, n0, a0, b0 = run(path, h, args.hours)
        w1, n1, a1, b1 = run(path, fine, args.hours)
        print(f"| {name} | {h:g} | {n0} | {w0:.1f} | {fine:.3g} | {n1} | {w1:.1f} | {w1 / w0:.1f} "
              f"| {np.abs(a1 - a0).max():.2e} | {np.abs(b1 - b0).max():.2e} |", flush=True)


if __name__ == "__main__":
    main()
