"""Measure what `flatten run DIR --jobs N` gains over one process on a folder of sample copies.

usage: python scripts/batch_speedup.py [--jobs 2] [--repeat 3] [--copies 2] [--json OUT.json]

Each round runs the CLI once with --jobs 1 and once with --jobs N on the same folder (in
alternating order, so a neighbour's load hits both alike); the best wall time of each is kept,
as the machine may be shared. Prints the times, the speed-up and the load average.

On a shared Linux machine with scheduler autogroups (/proc/sys/kernel/sched_autogroup_enabled),
each terminal session gets one equal share of the CPU however many processes it runs, so a busy
neighbour hides any gain from --jobs. Measure when the machine is quiet, or give this session's
group the weight of a quiet machine first (as root): echo -10 > /proc/$$/autogroup
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SAMPLES = ("sphere.npz", "vase.npz", "torus.npz", "saddle.vts")


def one_run(folder: Path, out: Path, jobs: int) -> float:
    shutil.rmtree(out, ignore_errors=True)
    command = [sys.executable, "-m", "flatten_cli", "run", str(folder), "-o", str(out), "--quiet",
               "--jobs", str(jobs), "--format", "dxf,svg"]
    started = time.perf_counter()
    subprocess.run(command, check=True, env={**os.environ, "CI": "1"})
    return time.perf_counter() - started


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--copies", type=int, default=2)
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp) / "parts"
        folder.mkdir()
        for name in SAMPLES:
            for k in range(args.copies):
                shutil.copy(ROOT / "sample_surfaces" / name, folder / f"{Path(name).stem}_{k}{Path(name).suffix}")
        times: dict[int, list[float]] = {1: [], args.jobs: []}
        loads = []
        for r in range(args.repeat):
            order = (1, args.jobs) if r % 2 == 0 else (args.jobs, 1)
            for jobs in order:
                loads.append(os.getloadavg()[0])
                times[jobs].append(one_run(folder, Path(tmp) / f"out{jobs}", jobs))
                print(f"round {r + 1}: --jobs {jobs}: {times[jobs][-1]:.2f} s (load {loads[-1]:.2f})", flush=True)
    best1, bestn = min(times[1]), min(times[args.jobs])
    result = {"inputs": len(SAMPLES) * args.copies, "jobs": args.jobs, "cores": os.cpu_count(),
              "best_seconds_jobs_1": best1, f"best_seconds_jobs_{args.jobs}": bestn,
              "speedup": best1 / bestn, "times": {str(k): v for k, v in times.items()},
              "load_average_1min": loads}
    print(f"{result['inputs']} inputs: --jobs 1 {best1:.2f} s, --jobs {args.jobs} {bestn:.2f} s,"
          f" speed-up {best1 / bestn:.2f}x (best of {args.repeat})")
    if args.json:
        args.json.write_text(json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    main()
