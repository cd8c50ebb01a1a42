"""What a 2-worker LocalCluster buys: 8 equal runs by ``llp sweep`` beside the same 8 one after another.

    python benchmarks/sweep_parallel.py [--cycles 60] [--mesh-size "1.5 um"] [--workers 2]

Both halves run in this script, on the same sweep (8 seeds of ``llp mech
uncoordinated``), each run writing its whole run folder (fields, figures):
first one after another in this process (``run_mech``, as ``llp mech``
does), then by ``run_sweep`` on a fresh LocalCluster of single-threaded
worker processes (its start-up included).  Prints both wall times and their
ratio.  Run it on an otherwise idle machine.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from coupling.mechrun import run_mech
from coupling.runcase import CASES_DIR
from coupling.sweep import local_cluster, run_sweep
from coupling.sweepspec import load_sweep


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--cycles", type=int, default=60)
    parser.add_argument("--mesh-size", default="1.5 um")
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    from distributed import Client

    with tempfile.TemporaryDirectory() as tmp:
        spec = Path(tmp) / "bench.toml"
        spec.write_text(f'[sweep]\nbase = "{CASES_DIR / "mech" / "uncoordinated.toml"}"\nkind = "mech"\n'
                        f'cycles = {args.cycles}\nseeds = 8\n[grid]\n"geometry.mesh_size" = ["{args.mesh_size}"]\n')
        sweep = load_sweep(spec)
        start = time.perf_counter()
        serial = [run_mech(run.case, Path(tmp) / "serial", progress=False).summary["bow_displacement_um"]
                  for run in sweep.runs]
        t_serial = time.perf_counter() - start
        start = time.perf_counter()
        with Client(local_cluster(args.workers)) as client:
            rows = run_sweep(sweep, Path(tmp) / "out", client, log=lambda _: None)
            client.cluster.close()
        t_sweep = time.perf_counter() - start
    assert all(r["status"] == "complete" for r in rows)
    same = [r["distance_um"] for r in rows] == serial
    print(f"8 runs of llp mech uncoordinated, {args.cycles} cycles at h = {args.mesh_size}")
    print("| how | wall (s) | per run (s) |")
    print("|---|---|---|")
    print(f"| one after another (one process) | {t_serial:.1f} | {t_serial / 8:.1f} |")
    print(f"| llp sweep, LocalCluster of {args.workers} single-threaded workers | {t_sweep:.1f} | {t_sweep / 8:.1f} |")
    print(f"sweep / one after another: {t_sweep / t_serial:.3f}; distances bit-identical: {same}")


if __name__ == "__main__":
    main()
