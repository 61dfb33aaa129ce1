"""The hard procedural meshes of tests/corpus.py (limbs, a handle, creases and holes, scan noise,
genus 2, an open vessel with a spout, a figure of closed parts that run into each other) flattened at
0.5 % and 1 % of their bounding-box diagonal: every run passes `flatten check` (and the shared checker
where present), nothing uncovered. Small versions here; `make bench` runs the full-size ones."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from flatten_cli.cli import app

from . import corpus
from .checking import assert_check_passes

runner = CliRunner()

TINY = {"animal": 60, "mug": 30, "bracket": 30, "face": 70, "genus2": 50, "teapot": 45, "figure": 45}


def _save(name: str, folder: Path) -> tuple[Path, float]:
    import pyvista as pv

    v, f = corpus.CORPUS[name](resolution=TINY[name])
    path = folder / f"{name}.ply"
    pv.PolyData(v, np.hstack([np.full((len(f), 1), 3), f]).ravel()).save(path)
    return path, float(np.linalg.norm(v.max(axis=0) - v.min(axis=0)))


@pytest.mark.parametrize("share", [0.5, 1.0])
@pytest.mark.parametrize("name", sorted(TINY))
def test_hard_mesh_is_flattened_within_tolerance(tmp_path: Path, name: str, share: float) -> None:
    path, diagonal = _save(name, tmp_path)
    out = tmp_path / "out"
    result = runner.invoke(app, ["run", str(path), "-o", str(out), "-t", f"{share}%", "--quiet", "--strict"])
    assert result.exit_code == 0, result.output
    report = json.loads((out / name / f"{name}.report.json").read_text())
    tolerance = share / 100 * diagonal
    assert report["tolerance"] == pytest.approx(tolerance)
    summary = report["summary"]
    assert summary["within_tolerance"] and not summary.get("not_covered")
    assert summary["max_deviation"] <= tolerance and summary["seams_match"]
    assert_check_passes(out / name, path, tolerance, samples=50_000, shared=True)


def test_creases_of_a_cad_part_are_seams(tmp_path: Path) -> None:
    path, diagonal = _save("bracket", tmp_path)
    out = tmp_path / "out"
    assert runner.invoke(app, ["run", str(path), "-o", str(out), "-t", "0.5%", "--quiet"]).exit_code == 0
    division = json.loads((out / "bracket" / "bracket.report.json").read_text())["surface"]["division"]
    assert division["method"] == "facets" and division["crease_edges"] > 20
    # with the creases off the same part comes in fewer pieces that fold over its edges
    off = tmp_path / "off"
    assert runner.invoke(app, ["run", str(path), "-o", str(off), "-t", "0.5%", "--quiet", "--crease-angle", "off",
                               "--division", "facets"]).exit_code == 0
    joined = json.loads((off / "bracket" / "bracket.report.json").read_text())
    assert joined["surface"]["division"]["crease_edges"] == 0
    assert joined["summary"]["stripe_count"] <= len(division["pieces"])
