"""Nesting with spyrrow, and the cutting files in LibreCAD."""

from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import ezdxf
import numpy as np
import pytest
import shapely
from typer.testing import CliRunner

from flatten_cli.cli import app
from flatten_cli.errors import LayoutError, OptionsError
from flatten_cli.layout import layout_nest
from flatten_cli.options import DxfFlavor, Layout, NestSettings, Options
from flatten_cli.pattern import prepare_pieces
from flatten_cli.pipeline import flatten_file

from .test_writers import cylinder_pattern

pytest.importorskip("spyrrow")

SAMPLES = Path(__file__).resolve().parents[1] / "sample_surfaces"
QUICK = NestSettings(max_evaluations=20_000, starts=1)


def _prepared(pieces: int = 3, allowance: float = 2.0, grain=None):
    pattern = cylinder_pattern(pieces)
    ready, _ = prepare_pieces(pattern.pieces, pattern.points_3d,
                              Options(seam_allowance=allowance, grain=grain), pattern.name)
    return pattern, ready


def _cut(piece) -> shapely.Polygon:
    return shapely.Polygon(piece.edges["cut"])


def test_nest_keeps_the_gap_between_cut_lines_and_stays_on_the_sheet():
    _, ready = _prepared(3)
    gap = 4.0
    placed, sheet = layout_nest(ready, gap, 300.0, None, 2.0, settings=QUICK)
    assert sheet[0] == 300.0
    cuts = [_cut(p) for p in placed]
    for i in range(len(cuts)):
        for j in range(i + 1, len(cuts)):
            assert cuts[i].distance(cuts[j]) >= gap * 0.98  # the solver's own simplification
    box = shapely.box(0.0, 0.0, *sheet)
    assert all(box.buffer(1e-6).contains(c) for c in cuts)
    bounds = np.array([c.bounds for c in cuts])
    assert bounds[:, :2].min() >= gap * 0.98 and bounds[:, 2].max() <= sheet[0] - gap * 0.98


def test_nest_moves_pieces_rigidly_with_their_marks():
    _, ready = _prepared(2)
    placed, _ = layout_nest(ready, 2.0, 300.0, None, 2.0, settings=QUICK)
    for before, after in zip(ready, placed, strict=True):
        d0 = np.linalg.norm(before.flat[:, None] - before.flat[None], axis=-1)
        d1 = np.linalg.norm(after.flat[:, None] - after.flat[None], axis=-1)
        np.testing.assert_allclose(d1, d0, atol=1e-9)
        e0 = np.linalg.det(np.stack([before.flat[1] - before.flat[0], before.flat[2] - before.flat[0]]))
        e1 = np.linalg.det(np.stack([after.flat[1] - after.flat[0], after.flat[2] - after.flat[0]]))
        assert np.sign(e0) == np.sign(e1)  # turned, never mirrored
        # the cut line and the notches moved with the piece
        assert shapely.Polygon(after.edges["cut"]).contains(shapely.Polygon(after.flat[after.outline]))
        base = shapely.points(after.edges["notches"][:, 0])
        assert (shapely.distance(base, shapely.Polygon(after.flat[after.outline]).exterior) < 1e-9).all()
        for label in after.edges["labels"]:
            assert shapely.Polygon(after.flat[after.outline]).contains(shapely.Point(label.at))


def test_nest_is_reproducible():
    _, ready = _prepared(3)
    a, sa = layout_nest(ready, 2.0, 300.0, None, 2.0, settings=QUICK)
    b, sb = layout_nest(ready, 2.0, 300.0, None, 2.0, settings=QUICK)
    assert np.array_equal(sa, sb)
    for p, q in zip(a, b, strict=True):
        assert np.array_equal(p.flat, q.flat)


def test_grain_keeps_every_piece_along_the_roll():
    _, ready = _prepared(3, grain=(0.0, 0.0, 1.0))  # the cylinder's axis: along its rulings
    placed, _ = layout_nest(ready, 2.0, 300.0, None, 2.0, grain=True, settings=QUICK)
    for piece in placed:
        angle = piece.edges["grain_angle"]
        assert abs(math.cos(angle)) < 1e-9  # along y, the length of the roll, one way or the other
        grain = piece.edges["grain"][0]
        assert abs(grain[1, 0] - grain[0, 0]) < 1e-9 * np.linalg.norm(grain[1] - grain[0])


def test_a_piece_nearly_as_wide_as_the_roll_is_nested_along_it():
    from flatten_cli.layout import _bounding_rectangle, _cut_loop

    _, ready = _prepared(1)
    narrowest = _bounding_rectangle(_cut_loop(ready[0], 2.0))[1]
    gap = 2.0
    placed, sheet = layout_nest(ready, gap, narrowest + 2 * gap + 0.01, None, 2.0, settings=QUICK)
    x0, y0, x1, y1 = _cut(placed[0]).bounds
    assert x0 >= gap * 0.999 and x1 <= sheet[0] - gap * 0.999 and y0 >= gap * 0.999


def test_piece_wider_than_the_sheet_is_named():
    _, ready = _prepared(1)
    with pytest.raises(LayoutError, match="piece S01 .* does not fit"):
        layout_nest(ready, 2.0, 20.0, None, 2.0, settings=QUICK)


def test_sheet_too_short_is_reported():
    _, ready = _prepared(3)
    with pytest.raises(LayoutError, match="longer than the sheet length"):
        layout_nest(ready, 2.0, 100.0, 50.0, 2.0, settings=QUICK)


def test_nest_without_spyrrow_says_what_to_install(monkeypatch):
    _, ready = _prepared(1)
    monkeypatch.setitem(sys.modules, "spyrrow", None)
    with pytest.raises(OptionsError, match=r"flatten_cli\[nest\]"):
        layout_nest(ready, 2.0, 300.0, None, 2.0, settings=QUICK)


def test_cli_nest_reports_the_utilisation(tmp_path):
    out = tmp_path / "out"
    result = CliRunner().invoke(app, ["run", str(SAMPLES / "sphere.npz"), "-o", str(out), "-t", "1",
                                      "--seam-allowance", "5", "--layout", "nest", "--sheet-width", "1000",
                                      "--max-piece-length", "200", "--nest-budget", "20000", "--quiet"])
    assert result.exit_code == 0, result.output
    summary = json.loads((out / "sphere" / "sphere.report.json").read_text())["summary"]
    assert summary["layout"] == "nest" and summary["sheet"][0] == 1000.0
    assert 0.5 < summary["utilisation"] < 1.0
    assert summary["utilisation"] == pytest.approx(summary["cut_area"] / np.prod(summary["sheet"]))
    assert summary["seams_match"] is True


# ---- LibreCAD ---------------------------------------------------------------------------------


def _librecad_pdf(dxf: Path, folder: Path) -> Path:
    """Print a DXF with LibreCAD's dxf2pdf; returns the PDF. A file LibreCAD cannot read hangs it."""
    env = {**os.environ, "QT_QPA_PLATFORM": "offscreen", "XDG_RUNTIME_DIR": str(folder)}
    run = subprocess.run(["librecad", "dxf2pdf", "-a", "-t", str(folder), str(dxf)], capture_output=True,
                         text=True, timeout=180, env=env, cwd=folder)
    assert run.returncode == 0, run.stdout + run.stderr
    pdf = folder / (dxf.stem + ".pdf")
    assert pdf.is_file(), run.stdout + run.stderr
    return pdf


@pytest.mark.skipif(shutil.which("librecad") is None, reason="librecad is not installed")
@pytest.mark.parametrize("flavor", list(DxfFlavor))
def test_librecad_prints_every_flavour(tmp_path, flavor):
    flatten_file(SAMPLES / "sphere.npz", tmp_path / "p",
                 Options(tolerance=1.0, seam_allowance=5.0, dxf_flavor=flavor, formats=("dxf",),
                         layout=Layout.nest, nest=QUICK))
    empty = tmp_path / "empty.dxf"
    ezdxf.new(dxfversion="R12").saveas(empty)
    blank = _librecad_pdf(empty, tmp_path).stat().st_size
    printed = _librecad_pdf(tmp_path / "p" / "sphere.dxf", tmp_path / "p").stat().st_size
    assert printed > 10 * blank  # the pieces were drawn, not an empty page


def test_a_start_spyrrow_refuses_keeps_its_layout(monkeypatch):
    """spyrrow re-checks a shortening search's start on its own shapes and may refuse a layout it
    found itself (the job of the sphere, torus and shoe last: 'Invalid initial_solution'): the layout
    is kept, no traceback."""
    import types

    _, ready = _prepared(2)
    searches = []

    class Solution:
        def __init__(self, width, items):
            self.width = width
            self.placed_items = [types.SimpleNamespace(id=item.id, rotation=0.0, translation=(150.0 * k, 0.0))
                                 for k, item in enumerate(items)]

    class Instance:
        def __init__(self, name, strip_height, items):
            self.items = items

        def solve(self, config, initial_solution=None):
            searches.append(initial_solution is not None)
            if initial_solution is not None:
                raise ValueError("Invalid initial_solution: it is not feasible for this instance")
            return Solution(300.0 + config["seed"], self.items)

    fake = types.SimpleNamespace(Item=lambda id, shape, demand, allowed_orientations: types.SimpleNamespace(id=id),
                                 StripPackingInstance=Instance, StripPackingConfig=lambda **kw: kw)
    monkeypatch.setitem(sys.modules, "spyrrow", fake)
    placed, sheet = layout_nest(ready, 2.0, 300.0, None, 2.0,
                                settings=NestSettings(starts=3, refine=1, refined=2, seed=7))
    assert searches == [False, False, False, True, True]
    assert sheet[1] == pytest.approx(307.0 + 2.0)  # the best start's length and the border gap
    assert len(placed) == 2


def test_the_default_budget_grows_with_the_pieces_up_to_a_cap():
    settings = NestSettings()
    assert settings.budget(13) == 13 * settings.evaluations_per_piece
    assert settings.budget(10_000) == settings.most_evaluations
    assert NestSettings(max_evaluations=1234).budget(10_000) == 1234
