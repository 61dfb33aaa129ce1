"""Run flatten on every sample surface and the independent acceptance check on each result.

usage: python scripts/check_samples.py [--tolerance T ...] [--samples N] [FILES...]
Prints one line per (sample, tolerance) and exits 1 if any check failed. Grids the checker cannot
read itself (CSV, VTS) are handed to it as an equivalent .npz.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
CHECKER = ROOT.parent / "shared" / "tools" / "check_pattern.py"


# scans and CAD: the reference each is checked against (see make_samples.py)
TRUTH = {"shoe_last.csv": "truth/shoe_last.ply", "hull_panel.step": "truth/hull_panel.ply"}


def checker_surface(path: Path, work: Path) -> Path:
    if path.name in TRUTH:
        return path.parent / TRUTH[path.name]
    if path.suffix in (".npz", ".npy", ".obj", ".stl", ".ply", ".vtp"):
        return path
    from flatten_cli.readers import read_input

    out = work / f"{path.stem}.surface.npz"
    np.savez(out, points=read_input(path).points)
    return out


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("files", nargs="*", type=Path)
    ap.add_argument("--tolerance", type=float, action="append")
    ap.add_argument("--samples", type=int, default=100_000)
    args = ap.parse_args()
    files = args.files or sorted((ROOT / "sample_surfaces").glob("*.*"))
    tolerances = args.tolerance or [0.5, 0.1]
    failed = 0
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        for f in files:
            for tol in tolerances:
                out = work / f"t{tol}"
                started = time.perf_counter()
                run = subprocess.run([sys.executable, "-m", "flatten_cli", "run", str(f), "-o", str(out),
                                      "-t", str(tol), "--quiet"], capture_output=True, text=True)
                seconds = time.perf_counter() - started
                if run.returncode != 0:
                    print(f"FAIL {f.name} t={tol}: flatten exited {run.returncode}: {run.stderr.strip()}")
                    failed += 1
                    continue
                check = subprocess.run([sys.executable, str(CHECKER), str(out / f.stem), "--surface",
                                        str(checker_surface(f, work)), "--tolerance", str(tol),
                                        "--samples", str(args.samples)], capture_output=True, text=True)
                import json

                summary = json.loads((out / f.stem / f"{f.stem}.report.json").read_text())["summary"]
                lines = [line for line in check.stdout.splitlines() if line.startswith(("FAIL", "INFO dev"))]
                verdict = "PASS" if check.returncode == 0 else "FAIL"
                failed += check.returncode != 0
                print(f"{verdict} {f.name} t={tol}: {summary['stripe_count']} pieces, max deviation "
                      f"{summary['max_deviation']:.4g}, {seconds:.1f} s; " + "; ".join(lines), flush=True)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
