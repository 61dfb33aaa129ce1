"""Every sample surface, at 0.5 and 0.1, passes `flatten check` (and the independent shared checker,
where it is present)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from flatten_cli.cuts.curves import is_curve_file
from flatten_cli.readers import read_input

from .checking import SHARED_CHECKER, assert_check_passes

ROOT = Path(__file__).resolve().parents[1]
# Scans and CAD are checked against their own reference surface at the default tolerance (below).
SCANS = {"shoe_last.csv": "truth/shoe_last.ply", "pebble.ply": "pebble.ply", "hull_panel.step": "truth/hull_panel.ply"}
SAMPLES = sorted(p for p in (ROOT / "sample_surfaces").glob("*.*") if p.name not in SCANS and not is_curve_file(p))
# Done-criteria stripe counts at 0.1 (R=100 sphere: optimum 36 latitude bands; torus R=100, r=30:
# optimum 39 bands between parallels) and the directrices that must win with --direction auto.
COUNTS_AT_0_1 = {"sphere": (36, 40, "v"), "torus": (39, 44, "v")}


@pytest.mark.parametrize("tolerance", [0.5, 0.1])
@pytest.mark.parametrize("sample", SAMPLES, ids=[p.name for p in SAMPLES])
def test_sample_passes_the_acceptance_check(sample: Path, tolerance: float, tmp_path: Path):
    out = tmp_path / "out"
    run = subprocess.run([sys.executable, "-m", "flatten_cli", "run", str(sample), "-o", str(out),
                          "-t", str(tolerance), "--quiet"], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    shared_surface = sample
    if sample.suffix not in (".npz", ".npy") and SHARED_CHECKER.exists():  # it reads grids as numpy files only
        shared_surface = tmp_path / "surface.npz"
        np.savez(shared_surface, points=read_input(sample).points)
    assert_check_passes(out / sample.stem, sample, tolerance=tolerance, samples=60000, shared_surface=shared_surface,
                        shared=True)
    report = json.loads((out / sample.stem / f"{sample.stem}.report.json").read_text())
    assert report["summary"]["within_tolerance"] is True
    if tolerance == 0.1 and sample.stem in COUNTS_AT_0_1:
        low, high, direction = COUNTS_AT_0_1[sample.stem]
        assert low <= report["summary"]["strip_count"] <= high
        assert report["direction"] == direction



@pytest.mark.parametrize("name", sorted(SCANS))
def test_scan_and_cad_samples_pass_against_their_truth(name: str, tmp_path: Path):
    """The shoe-last sections (caps included) against the noise-free last, the closed pebble
    mesh against itself, the STEP hull panel against a fine mesh of the same STEP file."""
    sample = ROOT / "sample_surfaces" / name
    out = tmp_path / "out"
    run = subprocess.run([sys.executable, "-m", "flatten_cli", "run", str(sample), "-o", str(out), "-t", "0.5",
                          "--quiet"], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    assert_check_passes(out / sample.stem, ROOT / "sample_surfaces" / SCANS[name], tolerance=0.5, samples=60000,
                        shared=True)
    report = json.loads((out / sample.stem / f"{sample.stem}.report.json").read_text())
    assert report["summary"]["within_tolerance"] is True
    assert report["surface"]["kind"] == {".csv": "sections", ".ply": "mesh", ".step": "step"}[sample.suffix]
    assert report["surface"]["division"]["parts"]


def test_the_shoe_last_cut_along_its_style_lines_passes_the_acceptance_check(tmp_path: Path):
    sample, cuts = ROOT / "sample_surfaces" / "shoe_last.csv", ROOT / "sample_surfaces" / "shoe_last_cuts.csv"
    out = tmp_path / "out"
    run = subprocess.run([sys.executable, "-m", "flatten_cli", "run", str(sample), "-o", str(out), "-t", "0.5",
                          "--cuts", str(cuts), "--quiet"], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    truth = ROOT / "sample_surfaces" / "truth" / "shoe_last.ply"
    assert_check_passes(out / "shoe_last", truth, tolerance=0.5, samples=60000, shared=True)
    report = json.loads((out / "shoe_last" / "shoe_last.report.json").read_text())
    regions = {tuple(r["cuts"]) for r in report["cuts"]["regions"]}
    assert regions == {("featherline",), ("topline",), ("featherline", "vamp"),
                       ("featherline", "quarter_lateral", "quarter_medial", "topline"),
                       ("featherline", "quarter_lateral", "quarter_medial", "topline", "vamp")}
    assert report["summary"]["within_tolerance"]


def test_a_directory_run_skips_the_cut_files_beside_the_surfaces(tmp_path: Path):
    from flatten_cli.batch import find_inputs

    items, problems = find_inputs([ROOT / "sample_surfaces"], tmp_path)
    assert not problems and all(not is_curve_file(item.path) for item in items)
    assert any(item.path.name == "shoe_last.csv" for item in items)
