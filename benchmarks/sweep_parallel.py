"""What a 2-worker LocalCluster buys: 8 equal runs by ``llp sweep`` beside the same 8 one after another.

    python benchmarks/sweep_parallel.py [--cycles 60] [--mesh-size "1.5 um"] [--workers 2]

All three run in this script, on the same sweep (8 seeds of ``llp mech
uncoordinated``), each run writing its whole run folder (fields, figures):
one after another as eight ``llp mech`` commands (each its own process, as a
user would type them); one after another in this process (``run_mech``,
warm: imports and numba's cache loaded once); then by ``run_sweep`` on a
fresh LocalCluster of single-threaded worker processes (its start-up
included).  Prints the wall times and the sweep's ratio to each.  Run it on
an otherwise idle machine.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from llpmodel.coupling.run.mechrun import run_mech
from llpmodel.coupling.cases.runcase import CASES_DIR
from llpmodel.coupling.studies.sweep import local_cluster, run_sweep
from llpmodel.coupling.cases.sweepspec import load_sweep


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
        base = (CASES_DIR / "mech" / "uncoordinated.toml").read_text()
        for run in sweep.runs:
            case = Path(tmp) / f"{run.name}.toml"       # the sweep's run: its seed in the case file
            case.write_text(base.replace("seed = 0", f"seed = {run.seed}", 1))
            subprocess.run([sys.executable, "-m", "llpmodel.coupling.cli", "mech", str(case), "--cycles",
                            str(args.cycles), "--mesh-size", args.mesh_size.split()[0], "--no-progress",
                            "--out", str(Path(tmp) / "cli" / run.name)], check=True, capture_output=True)
        t_cli = time.perf_counter() - start
        cli = [json.loads((Path(tmp) / "cli" / r.name / r.name / "summary.json").read_text())["bow_displacement_um"]
               for r in sweep.runs]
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
    same = [r["distance_um"] for r in rows] == serial == cli
    print(f"8 runs of llp mech uncoordinated, {args.cycles} cycles at h = {args.mesh_size}")
    print("| how | wall (s) | per run (s) |")
    print("|---|---|---|")
    print(f"| one after another, eight `llp mech` commands | {t_cli:.1f} | {t_cli / 8:.1f} |")
    print(f"| one after another in one warm process | {t_serial:.1f} | {t_serial / 8:.1f} |")
    print(f"| llp sweep, LocalCluster of {args.workers} single-threaded workers | {t_sweep:.1f} | {t_sweep / 8:.1f} |")
    print(f"sweep / eight commands: {t_sweep / t_cli:.3f}; sweep / one warm process: {t_sweep / t_serial:.3f}; "
          f"distances bit-identical: {same}")


if __name__ == "__main__":
    main()
