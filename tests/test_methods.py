"""The paper's comparison methods (Hoschek, Elber, Gaussian) and `flatten compare`: closed forms,
the flat pieces' validity, and the command line."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import shapely
from typer.testing import CliRunner

from flatten_cli.cli import app
from flatten_cli.compare import FIELDS
from flatten_cli.methods import elber, gaussian, hoschek
from flatten_cli.methods.common import boundary_loop, signed_areas
from flatten_cli.options import Method, Options
from flatten_cli.surface import GridSurface

from .checking import assert_check_passes
from .surfaces import cone_frustum, cylinder, sphere

runner = CliRunner()


def _surface(points: np.ndarray, u: np.ndarray | None = None, v: np.ndarray | None = None) -> GridSurface:
    return GridSurface(points, u, v)


def _run(method: Method, surface: GridSurface, tolerance: float):
    options = Options(tolerance=tolerance, method=method)
    gap = surface.interpolation_gap()
    module = {Method.hoschek: hoschek, Method.elber: elber, Method.gaussian: gaussian}[method]
    return module.flatten(surface, options, gap), gap


def _torus(major: float = 100.0, minor: float = 30.0, nu: int = 121, nv: int = 61) -> np.ndarray:
    u = np.linspace(0, 2 * np.pi, nu)
    v = np.linspace(0, 2 * np.pi, nv)
    uu, vv = np.meshgrid(u, v)
    ring = major + minor * np.cos(vv)
    pts = np.stack([ring * np.cos(uu), ring * np.sin(uu), minor * np.sin(vv)], axis=-1)
    pts[:, -1] = pts[:, 0]
    pts[-1] = pts[0]
    return pts


def assert_flat_triangles_never_overlap(flat: np.ndarray, tri: np.ndarray) -> None:
    """Every flat triangle counter-clockwise, and no two of them share any area."""
    assert signed_areas(flat, tri).min() > 0
    polygons = shapely.polygons(flat[tri])
    i, j = shapely.STRtree(polygons).query(polygons, predicate="intersects")
    keep = i < j
    shared = shapely.area(shapely.intersection(polygons[i[keep]], polygons[j[keep]]))
    assert shared.sum() <= 1e-9 * shapely.area(polygons).sum(), f"{int(np.sum(shared > 0))} overlapping pairs"


@pytest.fixture(scope="module")
def sphere_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    pts, lon, lat = sphere(100.0, nu=181, nv=91)
    path = tmp_path_factory.mktemp("in") / "ball.npz"
    np.savez(path, points=pts, u=lon, v=lat, units="mm")
    return path


# ---- Hoschek ----------------------------------------------------------------------------------


def test_gore_count_is_the_k_gon_bound():
    # k >= pi / arccos(1 - eps / r): r = 100 gives 23 at 1 mm and 71 at 0.1 mm (methods-notes)
    assert hoschek.gore_count(100.0, 1.0) == 23
    assert hoschek.gore_count(100.0, 0.1) == 71
    for r, eps in ((50.0, 0.5), (130.0, 1.0), (80.0, 0.05)):
        k = hoschek.gore_count(r, eps)
        assert r * (1 - math.cos(math.pi / k)) <= eps < r * (1 - math.cos(math.pi / (k - 1)))


def test_hoschek_sphere_gore_count_against_the_formula():
    pts, lon, lat = sphere(100.0)
    result, gap = _run(Method.hoschek, _surface(pts, lon, lat), 1.0)
    d = result.details
    budget = 1.0 - gap - d["fit_residual"]
    assert d["r_max"] == pytest.approx(100.0, rel=1e-9)
    assert d["k_bound"] == hoschek.gore_count(100.0, budget) == 23
    # the meridian's chord error takes its share of the tolerance first
    assert d["k_formula"] == hoschek.gore_count(100.0, budget - d["meridian_chord_error"])
    # 23 on the 1-degree sample grid; this 2-degree grid keeps 0.03 mm of the budget for itself
    assert d["gores"] == d["k_formula"] == len(result.pieces)
    assert 23 <= d["gores"] <= 30
    assert d["meridian_chord_error"] <= 0.05 * budget + 1e-12
    assert d["measured_max_deviation"] <= 1.0 - gap
    assert all(p.stats.max_edge_strain < 1e-12 for p in result.pieces)


def test_hoschek_cylinder_gores_are_rectangles():
    pts = cylinder(50.0, 200.0)
    result, gap = _run(Method.hoschek, _surface(pts), 0.5)
    k = result.details["gores"]
    assert k == hoschek.gore_count(50.0, 0.5 - gap - result.details["fit_residual"])
    for piece in result.pieces:
        size = np.ptp(piece.flat, axis=0)
        assert size[0] == pytest.approx(2 * 50.0 * math.sin(math.pi / k), rel=1e-9)
        assert size[1] == pytest.approx(200.0, rel=1e-9)
        assert piece.stats.area_flat == pytest.approx(size[0] * size[1], rel=1e-9)


def test_hoschek_cone_gores_are_isosceles_trapezoids():
    alpha, s1, s2 = math.radians(30.0), 60.0, 160.0
    pts = cone_frustum(alpha, s1, s2)
    result, _ = _run(Method.hoschek, _surface(pts), 0.5)
    k = result.details["gores"]
    r1, r2 = s1 * math.sin(alpha), s2 * math.sin(alpha)
    dz = (s2 - s1) * math.cos(alpha)
    flat = result.pieces[0].flat
    widths = {round(w, 9) for w in 2 * np.abs(flat[:, 0])}
    assert sorted(widths) == pytest.approx(sorted({2 * r1 * math.sin(math.pi / k), 2 * r2 * math.sin(math.pi / k)}),
                                           rel=1e-9)
    height = math.sqrt(dz**2 + (r2 - r1) ** 2 * math.cos(math.pi / k) ** 2)
    assert np.ptp(flat[:, 1]) == pytest.approx(height, rel=1e-9)


def test_hoschek_finds_a_tilted_axis():
    pts, lon, lat = sphere(100.0)
    upright, _ = _run(Method.hoschek, _surface(pts, lon, lat), 1.0)
    angle = 0.7
    rot = np.array([[1, 0, 0], [0, math.cos(angle), -math.sin(angle)], [0, math.sin(angle), math.cos(angle)]])
    moved = pts @ rot.T + np.array([10.0, -20.0, 5.0])
    result, _ = _run(Method.hoschek, _surface(moved, lon, lat), 1.0)
    axis = np.asarray(result.details["axis_direction"])
    assert abs(float(axis @ rot[:, 2])) == pytest.approx(1.0, abs=1e-9)
    assert result.details["fit_residual"] < 1e-9
    assert result.details["gores"] == upright.details["gores"]
    assert result.details["measured_max_deviation"] == pytest.approx(upright.details["measured_max_deviation"])


def test_hoschek_refuses_a_surface_not_of_revolution(tmp_path: Path):
    x = np.linspace(-100, 100, 41)
    xx, yy = np.meshgrid(x, x)
    path = tmp_path / "saddle.npz"
    np.savez(path, points=np.stack([xx, yy, (xx**2 - yy**2) / 200.0], axis=-1))
    result = runner.invoke(app, ["run", str(path), "-o", str(tmp_path / "out"), "--method", "hoschek"])
    assert result.exit_code == 3
    assert "not a surface of revolution" in result.output and "from circles about it" in result.output
    assert "Traceback" not in result.output
    assert not (tmp_path / "out" / "saddle" / "saddle.dxf").exists()


def test_hoschek_gores_pass_the_acceptance_check(sphere_file: Path, tmp_path: Path):
    out = tmp_path / "out"
    result = runner.invoke(app, ["run", str(sphere_file), "-o", str(out), "-t", "1.0", "--method", "hoschek"])
    assert result.exit_code == 0, result.output
    assert_check_passes(out / "ball", sphere_file, tolerance=1.0, samples=50000, shared=True)


# ---- Elber ------------------------------------------------------------------------------------


def test_elber_splits_at_the_curvature_peak():
    levels = np.linspace(0.0, 1.0, 101)
    peaked = 1.0 + np.exp(-(((levels - 0.3) / 0.05) ** 2))
    assert elber.split_level(0.0, 1.0, levels, peaked, 0.05) == (pytest.approx(0.3), True)
    # constant curvature, or rising to one end: no peak inside, the middle
    assert elber.split_level(0.0, 1.0, levels, np.ones(101), 0.05) == (0.5, False)
    assert elber.split_level(0.2, 0.6, levels, levels.copy(), 0.05) == (pytest.approx(0.4), False)


def test_elber_ruled_stripes_pass_the_acceptance_check(sphere_file: Path, tmp_path: Path):
    out = tmp_path / "out"
    result = runner.invoke(app, ["run", str(sphere_file), "-o", str(out), "-t", "1.0", "--method", "elber"])
    assert result.exit_code == 0, result.output
    report = json.loads((out / "ball" / "ball.report.json").read_text())
    assert report["method"] == "elber"
    # constant curvature on a sphere: no peak, Elber bisects; 16 bands where 12 would do
    assert report["summary"]["stripe_count"] == 16
    # u' = u is Elber's method, not a fallback for want of developable rulings
    assert report["summary"]["ruled_fallbacks"] == 0
    assert not any(s["ruled_fallback"] for s in report["stripes"])
    assert_check_passes(out / "ball", sphere_file, tolerance=1.0, samples=50000, shared=True)


# ---- Gaussian ---------------------------------------------------------------------------------


def test_boundary_loop_orders_a_disc():
    idx = np.arange(12).reshape(3, 4)
    a, b, c, d = idx[:-1, :-1], idx[:-1, 1:], idx[1:, :-1], idx[1:, 1:]
    tri = np.concatenate([np.stack([a, b, d], -1).reshape(-1, 3), np.stack([a, d, c], -1).reshape(-1, 3)])
    loop = boundary_loop(tri, 12)
    assert sorted(loop.tolist()) == [0, 1, 2, 3, 4, 7, 8, 9, 10, 11]
    start = int(np.flatnonzero(loop == 0)[0])
    assert np.roll(loop, -start).tolist() == [0, 1, 2, 3, 7, 11, 10, 9, 8, 4]


def test_gaussian_sphere_is_one_piece_with_darts_and_never_overlaps():
    pts, lon, lat = sphere(100.0)
    result, _ = _run(Method.gaussian, _surface(pts, lon, lat), 1.0)
    assert len(result.pieces) == 1
    piece = result.pieces[0]
    d = result.details
    # a closed sphere cannot be one undistorted piece: the strain is real, and reported
    assert piece.stats.max_edge_strain > 1e-3
    assert d["max_edge_strain"] == pytest.approx(piece.stats.max_edge_strain)
    assert len(d["triangle_strain"]) == len(piece.triangles)
    assert d["angle_deficit"]["total"] == pytest.approx(4 * math.pi, rel=1e-6)  # Gauss-Bonnet
    assert d["dart_count"] == len(d["darts"]) > 0
    assert all(dart["opening"] > 0 for dart in d["darts"])
    assert_flat_triangles_never_overlap(piece.flat, piece.triangles)
    assert shapely.is_simple(shapely.linearrings(piece.flat[piece.outline]))
    assert piece.stats.max_deviation <= 1.0


def test_gaussian_torus_runs_and_never_overlaps():
    result, _ = _run(Method.gaussian, _surface(_torus()), 1.0)
    piece = result.pieces[0]
    assert len(result.pieces) == 1
    assert result.details["max_compression"] > 0.01  # the inside of a torus cannot lie flat
    assert_flat_triangles_never_overlap(piece.flat, piece.triangles)
    assert shapely.is_simple(shapely.linearrings(piece.flat[piece.outline]))


def test_gaussian_cylinder_unrolls_exactly():
    result, _ = _run(Method.gaussian, _surface(cylinder(50.0, 200.0)), 0.5)
    piece = result.pieces[0]
    assert piece.stats.max_edge_strain < 1e-9
    assert result.details["dart_count"] == 0
    assert piece.stats.area_flat == pytest.approx(piece.stats.area_3d, rel=1e-9)
    assert_flat_triangles_never_overlap(piece.flat, piece.triangles)


# ---- compare ----------------------------------------------------------------------------------


def test_compare_writes_the_table_the_pictures_and_each_method(tmp_path: Path):
    path = tmp_path / "can.npz"
    np.savez(path, points=cylinder(50.0, 100.0, nu=91, nv=6), units="mm")
    out = tmp_path / "out"
    result = runner.invoke(app, ["compare", str(path), "-o", str(out), "-t", "0.5"])
    assert result.exit_code == 0, result.output
    folder = out / "can"
    table = json.loads((folder / "compare.json").read_text())
    assert [row["method"] for row in table["methods"]] == ["dc", "elber", "hoschek", "gaussian", "max-strain 0.01",
                                                           "max-strain 0.03", "max-strain 0.05", "lscm"]
    for row in table["methods"]:
        assert set(FIELDS) <= set(row)
        assert row["overlap_area"] == 0.0
        if row["method"] != "lscm":  # libigl's one-piece map is a figure, not a pattern
            folder_name = row["method"].replace(" ", "-")
            assert (folder / folder_name / "can.report.json").is_file()
            assert (folder / folder_name / "can.dxf").is_file()
    rows = {row["method"]: row for row in table["methods"]}
    # a cylinder is developable: elastic pieces and the conformal map barely stretch it
    assert rows["max-strain 0.03"]["pieces"] == 1 and rows["max-strain 0.03"]["max_strain"] < 1e-2
    assert rows["lscm"]["pieces"] == 1 and rows["lscm"]["max_strain"] < 1e-2
    assert rows["dc"]["pieces"] == 1 and rows["gaussian"]["pieces"] == 1
    # one closing seam on a cylinder, the height long; Hoschek sews k of them
    assert rows["dc"]["seam_length"] == pytest.approx(100.0, rel=1e-6)
    assert rows["hoschek"]["seam_length"] == pytest.approx(100.0 * rows["hoschek"]["pieces"], rel=1e-6)
    md = (folder / "compare.md").read_text()
    assert "| method | pieces | max deviation" in md and "| gaussian |" in md
    assert (folder / "compare.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_compare_reports_a_method_that_cannot_run(tmp_path: Path):
    x = np.linspace(-50, 50, 21)
    xx, yy = np.meshgrid(x, x)
    path = tmp_path / "bump.npz"
    np.savez(path, points=np.stack([xx, yy, (xx**2 - yy**2) / 200.0], axis=-1))
    result = runner.invoke(app, ["compare", str(path), "-o", str(tmp_path / "out"), "-t", "1.0"])
    assert result.exit_code == 0, result.output
    rows = {r["method"]: r for r in json.loads((tmp_path / "out" / "bump" / "compare.json").read_text())["methods"]}
    assert "not a surface of revolution" in rows["hoschek"]["error"] and rows["hoschek"]["pieces"] is None
    assert rows["dc"]["pieces"] >= 1 and rows["gaussian"]["pieces"] == 1


def test_compare_of_a_missing_file_is_exit_3(tmp_path: Path):
    result = runner.invoke(app, ["compare", str(tmp_path / "nothing.npz"), "-o", str(tmp_path / "out")])
    assert result.exit_code == 3
    assert "nothing.npz" in result.output
