"""What running the chemistry beside the mechanics would save: the lever measured before it is built.

    python benchmarks/chem_overlap.py [--hours 6]

The coupling is one-way (ledger X1), so a coupled run's chemistry could run ahead
in a second process. Whether that pays on 2 cores depends on how much the two
processes slow each other: the mechanics uses both cores in PARDISO and its
parallel loops. Three runs of the wild type, no output folder:

1. live: the chemistry in the loop, as ``llp run`` does on a first run;
2. replay: the chemistry replayed from its recording (the mechanics alone);
3. overlap: the replayed run while a second process computes the same chemistry
   (into a temporary cache): its wall time is what a run with the chemistry ahead
   would take, if the mechanics never waited.

Wall-clock times: run it on an otherwise idle machine.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from llpmodel.coupling.run.coupledrun import prepare_chemistry, run_coupled
from llpmodel.coupling.llp.mesh import cache_dir
from llpmodel.coupling.cases.runcase import CASES_DIR, load_run_case

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--hours", type=float, default=6.0)
    args = parser.parse_args()
    case = load_run_case(CASES_DIR / "run" / "wt.toml").with_overrides(hours=args.hours)

    def timed(use_cache: bool) -> float:
        start = time.perf_counter()
        run_coupled(case, None, progress=False, use_cache=use_cache)
        return time.perf_counter() - start

    prepare_chemistry(case)                       # the recording the replays read
    live = timed(False)
    replay = timed(True)
    with tempfile.TemporaryDirectory() as cache:
        code = (f"import time; from llpmodel.coupling.run.coupledrun import prepare_chemistry; "
                f"from llpmodel.coupling.cases.runcase import load_run_case, CASES_DIR; "
                f"case = load_run_case(CASES_DIR / 'run' / 'wt.toml').with_overrides(hours={args.hours}); "
                f"s = time.perf_counter(); prepare_chemistry(case); print(time.perf_counter() - s)")
        env = dict(os.environ, LLP_CACHE_DIR=cache, PYTHONPATH=str(ROOT), OMP_NUM_THREADS="1",
                   OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1")
        for mesh in cache_dir().glob("*.npz"):
            os.symlink(mesh, Path(cache) / mesh.name)          # the meshes, not the chemistry
        child = subprocess.Popen([sys.executable, "-c", code], env=env, stdout=subprocess.PIPE, text=True)
        overlap = timed(True)
        chem_alone_beside = float(child.communicate()[0].strip().splitlines()[-1])
    print(f"wild type, {args.hours:g} h, no output")
    print("| run | wall (s) |")
    print("|---|---|")
    print(f"| live chemistry in the loop | {live:.1f} |")
    print(f"| chemistry replayed (mechanics alone) | {replay:.1f} |")
    print(f"| replayed, the chemistry computed beside it | {overlap:.1f} |")
    print(f"| that chemistry's own wall time | {chem_alone_beside:.1f} |")
    ahead = max(overlap, chem_alone_beside)
    print(f"chemistry ahead would take about {ahead:.1f} s against {live:.1f} s: {ahead / live:.3f}")


if __name__ == "__main__":
    main()
