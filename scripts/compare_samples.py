"""Reproduce the paper's comparison (its Figures 5 and 6) on the sample sphere and torus.

    .venv/bin/python scripts/compare_samples.py [TOLERANCE] [OUT_DIR]

Runs `flatten compare` on sample_surfaces/sphere.npz and torus.npz (default 1.0 mm), copies the
pictures to docs/compare-sphere.png and docs/compare-torus.png, runs the acceptance checker on
every method's pattern, and prints the markdown tables used in docs/comparison.md.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CHECKER = ROOT.parent / "shared" / "tools" / "check_pattern.py"


def main() -> int:
    tolerance = float(sys.argv[1]) if len(sys.argv) > 1 else 1.0
    out = Path(sys.argv[2]) if len(sys.argv) > 2 else ROOT / "flat-compare"
    flatten = ROOT / ".venv" / "bin" / "flatten"
    for name in ("sphere", "torus"):
        surface = ROOT / "sample_surfaces" / f"{name}.npz"
        subprocess.run([str(flatten), "compare", str(surface), "-o", str(out), "-t", f"{tolerance:g}", "--quiet"],
                       check=True)
        folder = out / name
        shutil.copyfile(folder / "compare.png", ROOT / "docs" / f"compare-{name}.png")
        rows = json.loads((folder / "compare.json").read_text())["methods"]
        print(f"\n### {name}, tolerance {tolerance:g} mm\n")
        print("| method | pieces | max dev | mean dev | max edge strain | max diagonal strain | overlap area | "
              "seam length | seconds | check_pattern |")
        print("|---|---|---|---|---|---|---|---|---|---|")
        for row in rows:
            verdict = "–"
            if CHECKER.exists() and row.get("pieces"):
                run = subprocess.run([sys.executable, str(CHECKER), str(folder / row["method"]), "--surface",
                                      str(surface), "--tolerance", f"{tolerance:g}", "--samples", "100000"],
                                     capture_output=True, text=True)
                failed = [line[5:] for line in run.stdout.splitlines() if line.startswith("FAIL")]
                verdict = "pass" if run.returncode == 0 else "fails: " + "; ".join(f.split(":")[0] for f in failed)
            if row.get("error"):
                print(f"| {row['method']} | not run: {row['error']} |||||||||")
                continue
            print(f"| {row['method']} | {row['pieces']} | {row['max_deviation']:.3f} | {row['mean_deviation']:.3f} "
                  f"| {row['max_edge_strain']:.2g} | {row['max_diagonal_strain']:.2g} | {row['overlap_area']:.3g} "
                  f"| {row['seam_length']:.0f} | {row['seconds']:.1f} | {verdict} |")
        gaussian = json.loads((folder / "gaussian" / f"{name}.report.json").read_text())["method_details"]
        hoschek = json.loads((folder / "hoschek" / f"{name}.report.json").read_text())["method_details"]
        print(f"\nGaussian: layout {gaussian['layout']!r}, {gaussian['dart_count']} darts, "
              f"mean edge strain {gaussian['mean_edge_strain']:.4f}, p95 {gaussian['p95_edge_strain']:.4f}, "
              f"max tension {gaussian['max_tension']:.4f}, max compression {gaussian['max_compression']:.4f}, "
              f"total angle deficit {gaussian['angle_deficit']['total']:.4f}")
        print(f"Hoschek: {hoschek['gores']} gores (k-gon bound {hoschek['k_bound']}, with the meridian chords "
              f"{hoschek['k_formula']}), {hoschek['parallels']} parallels, polygon error "
              f"{hoschek['polygon_error']:.4f}, meridian chord error {hoschek['meridian_chord_error']:.4f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
