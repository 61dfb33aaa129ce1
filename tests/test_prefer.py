"""--prefer material: the family of directrices whose pieces need less roll."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from typer.testing import CliRunner

from flatten_cli.cli import app
from flatten_cli.options import Direction, Options, Prefer
from flatten_cli.readers import read_input
from flatten_cli.striping import flatten_surface, roll_estimate
from flatten_cli.surface import GridSurface

from .surfaces import cylinder

ROOT = Path(__file__).resolve().parents[1]


def test_roll_estimate_of_a_rectangle_is_its_grown_hull():
    r, h, allowance, gap = 50.0, 200.0, 4.0, 3.0
    options = Options(tolerance=0.1, seam_allowance=allowance, gap=gap)
    stripes, _ = flatten_surface(GridSurface(cylinder(r, h)), options)
    assert len(stripes) == 1
    grown = allowance + gap / 2
    width = 2 * np.pi * r  # the unrolled cylinder, its polygon's perimeter a hair short of the circle's
    expected = width * h + 2 * (width + h) * grown + np.pi * grown**2
    assert abs(roll_estimate(stripes, options) - expected) < 2e-3 * expected


def test_torus_by_material_takes_the_family_that_needs_far_less_roll():
    data = read_input(ROOT / "sample_surfaces" / "torus.npz")
    surface = GridSurface(data.points, data.u, data.v)
    options = Options(tolerance=1.0, seam_allowance=5.0)
    by_pieces, way = flatten_surface(surface, options)
    by_material, other = flatten_surface(surface, Options(tolerance=1.0, seam_allowance=5.0, prefer=Prefer.material))
    assert way != other and len(by_pieces) < len(by_material)
    # the rings cut open (one family) leave their hollows empty; the other family's pieces are near convex
    assert roll_estimate(by_material, options) < 0.5 * roll_estimate(by_pieces, options)
    fixed, _ = flatten_surface(surface, Options(tolerance=1.0, direction=Direction(way), prefer=Prefer.material))
    assert len(fixed) == len(by_pieces)  # (a direction given is kept)


def test_run_reports_what_it_preferred(tmp_path: Path):
    out = tmp_path / "out"
    result = CliRunner().invoke(app, ["run", str(ROOT / "sample_surfaces" / "torus.npz"), "-t", "1", "--prefer",
                                      "material", "-o", str(out), "--quiet"])
    assert result.exit_code == 0, result.output
    report = json.loads((out / "torus" / "torus.report.json").read_text())
    assert report["prefer"] == "material" and report["direction"] == "u"
