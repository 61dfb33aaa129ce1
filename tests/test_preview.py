"""Pictures: `flatten preview` and `run --preview` write real PNGs (off screen), the deviation
drawn is the measured one, and the reports embed both pictures."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from flatten_cli.cli import app
from flatten_cli.options import Options
from flatten_cli.pipeline import flatten_file
from flatten_cli.preview import (
    BOUNDARY_COLOUR,
    deviation_mesh,
    draw_pattern,
    grid_triangles,
    refine_triangles,
    surface_triangles,
)

from .surfaces import sphere

runner = CliRunner()
ROOT = Path(__file__).resolve().parents[1]
RADIUS = 100.0


@pytest.fixture(scope="module")
def ball(tmp_path_factory: pytest.TempPathFactory) -> Path:
    pts, lon, lat = sphere(RADIUS, nu=73, nv=37)
    path = tmp_path_factory.mktemp("in") / "ball.npz"
    np.savez(path, points=pts, u=lon, v=lat, units="mm")
    return path


@pytest.fixture(scope="module")
def ball_result(ball: Path):
    return flatten_file(ball, None, Options(tolerance=2.0))


def read_png(path: Path) -> np.ndarray:
    from matplotlib import image

    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    return image.imread(path)


def test_refined_triangles_cover_the_triangle_exactly():
    corners = np.array([[[0.0, 0, 0], [4, 0, 0], [0, 3, 1]]])
    for order in (1, 3, 5):
        points, faces = refine_triangles(corners, order)
        assert len(points) == (order + 1) * (order + 2) // 2 and len(faces) == order**2
        tri = points[faces]
        area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
        whole = 0.5 * np.linalg.norm(np.cross(corners[0, 1] - corners[0, 0], corners[0, 2] - corners[0, 0]))
        assert area.sum() == pytest.approx(whole, rel=1e-12)
        assert np.allclose(area, whole / order**2)


def test_the_deviation_drawn_is_the_distance_to_the_sphere(ball_result):
    pattern = ball_result.pattern
    points, faces, values, piece = deviation_mesh(pattern, surface_triangles(ball_result.surface))
    assert len(piece) == len(faces) and faces.max() < len(points) == len(values)
    # against the sphere itself: |R - |p|| for points inside the sphere
    exact = RADIUS - np.linalg.norm(points, axis=1)
    assert np.abs(values - exact).max() < 0.02 * pattern.report["tolerance"]
    # zero on the directrices, and the lattice finds the reported maximum to a few per cent
    assert values.min() < 1e-6
    reported = pattern.report["summary"]["max_deviation"]
    assert 0.9 * reported <= values.max() <= reported * 1.01


def test_without_a_surface_each_stripe_has_its_reported_maximum(ball_result):
    pattern = ball_result.pattern
    _, faces, values, piece = deviation_mesh(pattern, None)
    per_face = values[faces[:, 0]]
    expected = np.array([p.stats.max_deviation for p in pattern.pieces])[piece]
    assert np.array_equal(per_face, expected)


def test_planar_caps_carry_their_reported_deviation_and_scans_are_measured_against_the_mesh():
    """A section CSV's caps close its end sections (nothing beyond them to measure against); a
    mesh's pieces are measured against the whole mesh, its caps and every run included."""
    root = Path(__file__).resolve().parents[1] / "sample_surfaces"
    last = flatten_file(root / "shoe_last.csv", None, Options(tolerance=0.5))
    points, faces, values, owner = deviation_mesh(last.pattern, surface_triangles(last.surface))
    caps = [k for k, p in enumerate(last.pattern.pieces) if p.stats.v_range[0] == p.stats.v_range[1]]
    assert caps
    for k in caps:
        np.testing.assert_array_equal(values[faces[owner == k]], last.pattern.pieces[k].stats.max_deviation)
    assert values.max() <= 0.5
    pebble = flatten_file(root / "pebble.ply", None, Options(tolerance=0.5))
    assert pebble.surface.kind == "mesh"
    _, _, values, _ = deviation_mesh(pebble.pattern, surface_triangles(pebble.surface))
    assert values.max() <= 0.5


def test_surface_triangles_of_grids_meshes_and_unknowns():
    grid = np.zeros((3, 4, 3))
    grid[..., 0], grid[..., 1] = np.meshgrid(np.arange(4.0), np.arange(3.0))
    assert grid_triangles(grid).shape == (2 * 2 * 3, 3, 3)
    assert surface_triangles(grid).shape == (12, 3, 3)

    class Mesh:
        vertices = np.eye(3)
        faces = np.array([[0, 1, 2]])

    assert surface_triangles(Mesh()).shape == (1, 3, 3)
    assert surface_triangles(object()) is None


def test_preview_command_writes_a_real_picture(ball: Path, tmp_path: Path):
    png = tmp_path / "pics" / "ball.png"
    result = runner.invoke(app, ["preview", str(ball), "-o", str(png), "-t", "2"])
    assert result.exit_code == 0, result.output
    image = read_png(png)
    assert image.shape[:2] == (1000, 1400)
    rgb = image[..., :3]
    assert rgb.std() > 0.1  # not a blank window
    # viridis at both ends (dark purple on the directrices, yellow between them) and red boundaries
    assert np.any((rgb[..., 0] < 0.35) & (rgb[..., 2] > 0.3) & (rgb[..., 1] < 0.2))
    assert np.any((rgb[..., 0] > 0.8) & (rgb[..., 1] > 0.8) & (rgb[..., 2] < 0.3))
    red = np.array([int(BOUNDARY_COLOUR[k:k + 2], 16) / 255 for k in (1, 3, 5)])
    assert (np.abs(rgb - red).max(axis=2) < 0.12).sum() > 500
    assert "ball.png" in result.output


def test_preview_command_errors(ball: Path, tmp_path: Path):
    assert runner.invoke(app, ["preview", str(ball), "-o", str(tmp_path / "x.jpg")]).exit_code == 2
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"junk")
    result = runner.invoke(app, ["preview", str(bad), "-o", str(tmp_path / "x.png")])
    assert result.exit_code == 3 and "bad.npz" in result.stderr and "Traceback" not in result.output
    assert not (tmp_path / "x.png").exists()


def test_run_preview_writes_pictures_and_reports_that_embed_them(ball: Path, tmp_path: Path):
    out = tmp_path / "out"
    result = runner.invoke(app, ["run", str(ball), "-o", str(out), "-t", "2", "--preview", "--format", "svg"])
    assert result.exit_code == 0, result.output
    folder = out / "ball"
    for name in ("ball.preview.png", "ball.pattern.png"):
        assert read_png(folder / name)[..., :3].std() > 0.05
    md = (folder / "ball.report.md").read_text()
    assert "](ball.preview.png)" in md and "](ball.pattern.png)" in md
    html = (folder / "ball.report.html").read_text()
    assert html.startswith("<!DOCTYPE html>") and html.count('src="data:image/png;base64,') == 2
    assert "<strong>PASS</strong>" in html and html.count("<tr") > 10
    assert not list(folder.glob("*.tmp"))
    assert json.loads((folder / "ball.report.json").read_text())["summary"]["within_tolerance"] is True


def test_pattern_picture_and_the_script_from_an_obj(ball_result, tmp_path: Path):
    png = draw_pattern(ball_result.pattern, tmp_path / "flat.png")
    image = read_png(png)
    assert image.shape[1] > 1000 and image[..., :3].std() > 0.05
    run = flatten_file(Path(ball_result.pattern.input_path), tmp_path / "run", Options(tolerance=2.0, formats=()))
    obj = next(p for p in run.outputs if p.name.endswith(".stripes.obj"))
    script = subprocess.run([sys.executable, str(ROOT / "scripts" / "plot_pattern.py"), str(obj),
                             str(tmp_path / "obj.png"), "--rulings"], capture_output=True, text=True)
    assert script.returncode == 0, script.stderr
    assert read_png(tmp_path / "obj.png")[..., :3].std() > 0.05


def test_ids_in_the_flat_picture_never_overlap():
    from matplotlib.figure import Figure

    from flatten_cli.preview import write_ids

    fig = Figure(figsize=(6, 4))
    ax = fig.add_subplot()
    ax.set_xlim(0, 100)
    ax.set_ylim(0, 100)
    # two ids on one spot (the larger one stays), one well apart
    texts = [(6.0, 50.0, 50.0, 0.0, "S01"), (9.0, 50.5, 50.0, 0.0, "S02"), (8.0, 10.0, 90.0, 0.0, "S03")]
    assert write_ids(fig, ax, texts) == ["S02", "S03"]
    assert sorted(t.get_text() for t in ax.texts) == ["S02", "S03"]
