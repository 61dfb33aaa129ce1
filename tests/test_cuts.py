"""Style lines (--cuts): closed forms (a sphere cut at its equator, a cylinder cut along a helix, a
torus opened along a tube section), curves that close, end on other curves or inside the surface
(darts), the three curve formats, and clear errors for curves off the surface."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from flatten_cli.cli import app
from flatten_cli.cuts.curves import read_cuts
from flatten_cli.options import Division, Options
from flatten_cli.pipeline import flatten_file

from .checking import assert_check_passes
from .surfaces import cylinder, sphere

runner = CliRunner()


def _write_curves(path: Path, curves: dict[str, np.ndarray]) -> Path:
    with path.open("w") as fh:
        fh.write("curve,x,y,z\n")
        for name, pts in curves.items():
            for p in pts:
                fh.write(f"{name},{float(p[0])!r},{float(p[1])!r},{float(p[2])!r}\n")
    return path


def _run(surface: Path, cuts: Path, out: Path, tolerance: float, **extra) -> tuple:
    options = dataclasses.replace(Options(tolerance=tolerance), cuts=(str(cuts),), **extra)
    folder = out / surface.stem
    result = flatten_file(surface, folder, options)
    return result.pattern, out


def _meridian_arc(longitude: float, lat_from: float, lat_to: float, radius: float = 100.0) -> np.ndarray:
    """40 points of a meridian of the sphere between two latitudes (degrees)."""
    lat, lon = np.radians(np.linspace(lat_from, lat_to, 40)), np.radians(longitude)
    return radius * np.column_stack([np.cos(lat) * np.cos(lon), np.cos(lat) * np.sin(lon), np.sin(lat)])


def _triangles(pattern) -> np.ndarray:
    return np.vstack([pattern.points_3d[p.vertex_ids][p.triangles] for p in pattern.pieces])


def _straddling(tri: np.ndarray, side: np.ndarray, tolerance: float) -> int:
    """Triangles with a corner more than the tolerance on each side of a cut (side: signed distance
    of each corner (t, 3))."""
    return int(np.sum((side.max(axis=1) > tolerance) & (side.min(axis=1) < -tolerance)))


@pytest.fixture(scope="module")
def grids(tmp_path_factory: pytest.TempPathFactory) -> Path:
    tmp = tmp_path_factory.mktemp("cuts")
    pts, lon, lat = sphere(100.0, nu=181, nv=91)
    np.savez(tmp / "ball.npz", points=pts, u=lon, v=lat, units="mm")
    np.savez(tmp / "tube.npz", points=cylinder(50.0, 200.0, nu=121, nv=11), units="mm")
    u = np.linspace(0, 2 * np.pi, 121)
    v = np.linspace(0, 2 * np.pi, 61)
    uu, vv = np.meshgrid(u, v)
    ring = np.stack([(100 + 30 * np.cos(vv)) * np.cos(uu), (100 + 30 * np.cos(vv)) * np.sin(uu), 30 * np.sin(vv)], -1)
    np.savez(tmp / "ring.npz", points=ring, units="mm")
    return tmp


def test_a_sphere_cut_at_its_equator_gives_two_hemispheres_sewn_along_2_pi_r(grids: Path):
    t = np.linspace(0, 2 * np.pi, 240, endpoint=False)
    cuts = _write_curves(grids / "equator.csv", {"equator": np.column_stack([100 * np.cos(t), 100 * np.sin(t),
                                                                             0 * t])})
    pattern, out = _run(grids / "ball.npz", cuts, grids / "eq", 1.0)
    report = json.loads((out / "ball" / "ball.report.json").read_text())
    regions = report["cuts"]["regions"]
    assert [r["cuts"] for r in regions] == [["equator"], ["equator"]]
    assert sum(len(r["pieces"]) for r in regions) == report["summary"]["stripe_count"]
    # each region on its own side of the equator, no triangle across it
    tri = _triangles(pattern)
    assert _straddling(tri, tri[:, :, 2], 1.0) == 0
    # the seam: outline edges that pieces of both regions share (the same two 3D points), measured
    # in 3D and on the sheet on each side
    sides = []
    for region in regions:
        edges = {}
        for piece in pattern.pieces:
            if piece.id in region["pieces"]:
                a, b = piece.outline, np.roll(piece.outline, -1)
                ids = piece.vertex_ids
                for x, y in zip(a, b, strict=True):
                    edges[frozenset((int(ids[x]), int(ids[y])))] = float(np.linalg.norm(piece.flat[y] - piece.flat[x]))
        sides.append(edges)
    shared = set(sides[0]) & set(sides[1])
    a3 = sum(float(np.linalg.norm(np.subtract(*pattern.points_3d[list(e)]))) for e in shared)
    a2, b2 = sum(sides[0][e] for e in shared), sum(sides[1][e] for e in shared)
    assert a2 == pytest.approx(a3, rel=1e-9) and b2 == pytest.approx(a3, rel=1e-9)
    z = np.array([pattern.points_3d[list(e)][:, 2] for e in shared])
    assert np.abs(z).max() <= 1.0
    # the stripes lie within the tolerance inside the sphere: 2 pi (R - tol) <= seam <= 2 pi R
    assert 2 * np.pi * 99.0 <= a3 <= 2 * np.pi * 100.0
    assert_check_passes(out / "ball", surface=grids / "ball.npz", tolerance=1.0)


def test_a_cylinder_cut_along_a_helix_unrolls_to_a_parallelogram(grids: Path):
    turn = np.pi / 2  # a quarter turn from the bottom to the top
    s = np.linspace(0, 1, 80)
    helix = np.column_stack([50 * np.cos(turn * s), 50 * np.sin(turn * s), 200 * s])
    cuts = _write_curves(grids / "helix.csv", {"helix": helix})
    pattern, out = _run(grids / "tube.npz", cuts, grids / "hx", 1.0)
    assert len(pattern.pieces) == 1
    piece = pattern.pieces[0]
    from shapely.geometry import Polygon

    # straight to within the snap (0.15 tolerance: a cut point that close to a vertex or an edge is put on it)
    outline = Polygon(piece.flat[piece.outline]).simplify(0.25)
    corners = np.asarray(outline.exterior.coords)[:-1]
    assert len(corners) == 4
    chord = 2 * 50 * np.sin(np.pi / 120) * 120  # the grid's rows are 120-gons
    sides = np.linalg.norm(np.roll(corners, -1, axis=0) - corners, axis=1)
    slant = np.hypot(200.0, 50 * turn)
    # two sides the unrolled rows, two the unrolled helix (a straight line: a geodesic)
    assert sorted(sides)[2:] == pytest.approx([chord, chord], rel=1e-3) or \
        sorted(sides)[:2] == pytest.approx([chord, chord], rel=1e-3)
    assert sum(abs(x - slant) <= 1e-3 * slant + 0.5 for x in sides) == 2
    tri3 = pattern.points_3d[piece.vertex_ids][piece.triangles]
    area3 = 0.5 * np.linalg.norm(np.cross(tri3[:, 1] - tri3[:, 0], tri3[:, 2] - tri3[:, 0]), axis=1).sum()
    assert Polygon(piece.flat[piece.outline]).area == pytest.approx(area3, rel=1e-9)
    assert area3 == pytest.approx(2 * np.pi * 50 * 200, rel=2e-3)
    assert not outline.equals(outline.minimum_rotated_rectangle)  # sheared, not a rectangle
    assert_check_passes(out / "tube", surface=grids / "tube.npz", tolerance=1.0)


def test_a_torus_cut_along_a_tube_section_stays_one_region_opened_there(grids: Path):
    angle = np.radians(30)
    t = np.linspace(0, 2 * np.pi, 90, endpoint=False)
    section = np.column_stack([(100 + 30 * np.cos(t)) * np.cos(angle), (100 + 30 * np.cos(t)) * np.sin(angle),
                               30 * np.sin(t)])
    cuts = _write_curves(grids / "section.csv", {"section": section})
    plain = flatten_file(grids / "ring.npz", None, Options(tolerance=1.0)).pattern
    pattern, out = _run(grids / "ring.npz", cuts, grids / "rg", 1.0)
    report = json.loads((out / "ring" / "ring.report.json").read_text())
    assert len(report["cuts"]["regions"]) == 1
    # each ring of stripes is opened at the cut instead of its old seam: no more pieces than without
    assert len(pattern.pieces) == len(plain.pieces)
    tri = _triangles(pattern)
    normal = np.array([-np.sin(angle), np.cos(angle), 0.0])  # the plane of the section
    near = (tri @ np.array([np.cos(angle), np.sin(angle), 0.0])).min(axis=1) > 0  # its half, not the far one
    assert _straddling(tri[near], tri[near] @ normal, 1.0) == 0
    assert_check_passes(out / "ring", surface=grids / "ring.npz", tolerance=1.0)


def test_a_closed_loop_and_a_dart_on_a_sphere(grids: Path):
    axis = np.array([0.3, 0.2, 1.0]) / np.linalg.norm([0.3, 0.2, 1.0])
    e1 = np.cross(axis, [1.0, 0, 0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(axis, e1)
    theta = np.radians(40)
    t = np.linspace(0, 2 * np.pi, 200, endpoint=False)
    loop = 100 * (np.cos(theta) * axis + np.sin(theta) * (np.cos(t)[:, None] * e1 + np.sin(t)[:, None] * e2))
    # a dart: a great-circle arc that ends inside the surface at both ends
    lon = np.radians(200.0)
    dart = _meridian_arc(200.0, -10.0, -50.0)
    cuts = _write_curves(grids / "mix.csv", {"loop": loop, "dart": dart})
    pattern, out = _run(grids / "ball.npz", cuts, grids / "mix", 1.0)
    report = json.loads((out / "ball" / "ball.report.json").read_text())
    curves = {c["name"]: c for c in report["cuts"]["curves"]}
    assert curves["dart"]["ends"] == ["inside", "inside"] and curves["loop"]["closed"]
    assert len(report["cuts"]["regions"]) == 2
    tri = _triangles(pattern)
    assert _straddling(tri, tri @ axis - 100 * np.cos(theta), 1.0) == 0
    # across the dart: the plane of its great circle, near the dart only (between its ends)
    normal = np.array([-np.sin(lon), np.cos(lon), 0.0])
    centre = tri.mean(axis=1)
    r = np.linalg.norm(centre, axis=1)
    c_lat = np.arcsin(np.clip(centre[:, 2] / r, -1, 1))
    close = (np.abs(centre @ normal) < 5.0) & (c_lat < np.radians(-10)) & (c_lat > np.radians(-50)) & (
        centre @ np.array([np.cos(lon), np.sin(lon), 0]) > 0)
    assert close.sum() > 0 and _straddling(tri[close], tri[close] @ normal, 1.0) == 0
    assert report["summary"]["within_tolerance"]
    assert_check_passes(out / "ball", surface=grids / "ball.npz", tolerance=1.0)


def test_curve_files_obj_and_dxf_read_as_csv(tmp_path: Path):
    import ezdxf

    t = np.linspace(0, 2 * np.pi, 12, endpoint=False)
    ring = np.column_stack([np.cos(t), np.sin(t), 0 * t]) * 10
    line = np.array([[0.0, 0, 0], [1, 2, 3], [4, 5, 6]])
    csv = _write_curves(tmp_path / "c.csv", {"ring": ring, "line": line})
    obj = tmp_path / "c.obj"
    with obj.open("w") as fh:
        for p in np.vstack([ring, line]):
            fh.write(f"v {float(p[0])!r} {float(p[1])!r} {float(p[2])!r}\n")
        fh.write("o ring\nl " + " ".join(str(k + 1) for k in range(12)) + " 1\n")
        fh.write("o line\nl 13 14 15\n")
    doc = ezdxf.new()
    msp = doc.modelspace()
    msp.add_polyline3d([tuple(p) for p in ring], close=True, dxfattribs={"layer": "ring"})
    msp.add_line(tuple(line[0]), tuple(line[1]))
    msp.add_line(tuple(line[1]), tuple(line[2]))
    doc.saveas(tmp_path / "c.dxf")
    for path in (csv, obj, tmp_path / "c.dxf"):
        curves = read_cuts([path])
        closed = [c for c in curves if c.closed]
        opened = [c for c in curves if not c.closed]
        assert len(closed) == 1 and len(opened) == 1, path
        assert np.allclose(closed[0].points, ring) and np.allclose(opened[0].points, line)
        assert closed[0].length == pytest.approx(240 * np.sin(np.pi / 12))


def test_a_curve_off_the_surface_is_refused_with_its_name_and_distance(grids: Path):
    t = np.linspace(0, 2 * np.pi, 60, endpoint=False)
    cuts = _write_curves(grids / "far.csv", {"halo": np.column_stack([110 * np.cos(t), 110 * np.sin(t), 0 * t])})
    out = grids / "far-out"
    result = runner.invoke(app, ["run", str(grids / "ball.npz"), "-t", "1", "--cuts", str(cuts), "-o", str(out)])
    assert result.exit_code == 3
    line = result.output.strip().splitlines()[-1]
    assert "far.csv" in line and "halo" in line and "10" in line and "Traceback" not in result.output
    assert not (out / "ball").exists()
    # a wider --cut-distance lets it be projected
    result = runner.invoke(app, ["run", str(grids / "ball.npz"), "-t", "1", "--cuts", str(cuts), "-o", str(out),
                                 "--cut-distance", "20", "--quiet"])
    assert result.exit_code == 0, result.output


@pytest.mark.parametrize("text,expected", [
    ("x,y,z\n1,2,3\n", "expected the header curve,x,y,z"),
    ("curve,x,y,z\na,1,2\n", "line 2: expected 4 fields"),
    ("curve,x,y,z\na,1,b,3\n", "line 2, column y"),
    ("curve,x,y,z\na,1,2,3\n", "curve a has 1 distinct point"),
])
def test_bad_curve_files_give_one_line(grids: Path, text: str, expected: str):
    cuts = grids / "bad.csv"
    cuts.write_text(text)
    result = runner.invoke(app, ["run", str(grids / "tube.npz"), "--cuts", str(cuts), "-o", str(grids / "bad-out")])
    assert result.exit_code == 3
    assert expected in result.output and "bad.csv" in result.output and "Traceback" not in result.output


def test_a_mesh_divided_into_facets_grows_its_pieces_between_the_cuts(tmp_path: Path):
    """A scan (the sample pebble) cut by a closed belt: two regions of facet pieces, none across it."""
    import pyvista as pv

    from flatten_cli.readers import read_input

    source = Path(__file__).resolve().parents[1] / "sample_surfaces" / "pebble.ply"
    mesh = read_input(source)
    poly = pv.PolyData(mesh.vertices, np.hstack([np.full((len(mesh.faces), 1), 3), mesh.faces]).ravel())
    normal = np.array([0.3, 0.2, 1.0]) / np.linalg.norm([0.3, 0.2, 1.0])
    centre = mesh.vertices.mean(axis=0)
    section = poly.slice(normal=tuple(normal), origin=tuple(centre)).strip(join=True)
    loop = max((section.get_cell(k).point_ids for k in range(section.n_cells)), key=len)
    cuts = _write_curves(tmp_path / "belt.csv", {"belt": np.asarray(section.points)[loop][::3]})
    pattern, out = _run(source, cuts, tmp_path / "out", 0.5, division=Division.facets)
    report = json.loads((out / "pebble" / "pebble.report.json").read_text())
    assert report["surface"]["division"]["method"] == "facets, grown between the style lines"
    assert [r["cuts"] for r in report["cuts"]["regions"]] == [["belt"], ["belt"]]
    assert all(p.id.startswith(("R1-P", "R2-P")) for p in pattern.pieces)
    tri = _triangles(pattern)
    assert _straddling(tri, (tri - centre) @ normal, 0.5) == 0
    assert report["summary"]["within_tolerance"]
    assert_check_passes(out / "pebble", surface=source, tolerance=0.5)


def test_elastic_pieces_cut_at_the_equator_merge_within_each_hemisphere(tmp_path: Path):
    pts, lon, lat = sphere(100.0, nu=91, nv=46)
    np.savez(tmp_path / "ball.npz", points=pts, u=lon, v=lat, units="mm")
    t = np.linspace(0, 2 * np.pi, 120, endpoint=False)
    cuts = _write_curves(tmp_path / "equator.csv", {"equator": np.column_stack([100 * np.cos(t), 100 * np.sin(t),
                                                                                0 * t])})
    pattern, out = _run(tmp_path / "ball.npz", cuts, tmp_path / "out", 1.0, max_strain=0.03)
    report = json.loads((out / "ball" / "ball.report.json").read_text())
    summary = report["summary"]
    assert len(report["cuts"]["regions"]) == 2 and summary["within_tolerance"]
    assert summary["max_strain"] <= 0.03 and summary["seams_match"]
    tri = _triangles(pattern)
    assert _straddling(tri, tri[:, :, 2], 1.0) == 0
    assert summary["stripe_count"] <= 9  # 7 bands without the cut; the cut splits the equator's own
    assert_check_passes(out / "ball", surface=tmp_path / "ball.npz", tolerance=1.0, max_strain=0.03)


def test_a_curve_that_runs_a_little_past_the_loop_it_ends_on_stops_there(grids: Path):
    """A spur from inside the surface to a closed loop, drawn 1.4 mm past it: it ends on the loop
    (no stub beyond, so only its free tip splits a piece across)."""
    t = np.linspace(0, 2 * np.pi, 200, endpoint=False)
    lat = np.radians(30)
    loop = 100 * np.column_stack([np.cos(lat) * np.cos(t), np.cos(lat) * np.sin(t), np.full_like(t, np.sin(lat))])
    spur = _meridian_arc(40.0, -20.0, 30.8)
    cuts = _write_curves(grids / "spur.csv", {"loop": loop, "spur": spur})
    pattern, out = _run(grids / "ball.npz", cuts, grids / "spur", 1.0)
    report = json.loads((out / "ball" / "ball.report.json").read_text())
    curves = {c["name"]: c for c in report["cuts"]["curves"]}
    assert curves["spur"]["ends"] == ["inside", "cut"]
    assert curves["spur"]["length_3d"] == pytest.approx(100 * np.radians(50), abs=1.0)
    assert report["cuts"]["splits_across"] == 1
    assert_check_passes(out / "ball", surface=grids / "ball.npz", tolerance=1.0)


def _cube_obj(path: Path, size: float = 100.0, n: int = 10) -> Path:
    """A closed cube of 6 n^2 quads split into triangles, outward."""
    g = np.linspace(0, size, n + 1)
    vertices, faces = [], []
    for axis in range(3):
        for side in (0.0, size):
            u, w = np.meshgrid(g, g, indexing="ij")
            pts = np.zeros((n + 1, n + 1, 3))
            pts[..., axis] = side
            pts[..., (axis + 1) % 3], pts[..., (axis + 2) % 3] = u, w
            base = sum(len(v) for v in vertices)
            vertices.append(pts.reshape(-1, 3))
            idx = base + np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
            a, b, c, d = idx[:-1, :-1], idx[1:, :-1], idx[:-1, 1:], idx[1:, 1:]
            tri = np.concatenate([np.stack([a, b, d], -1).reshape(-1, 3), np.stack([a, d, c], -1).reshape(-1, 3)])
            faces.append(tri if side > 0 else tri[:, ::-1])
    v, f = np.vstack(vertices), np.vstack(faces)
    with path.open("w") as fh:
        fh.writelines(f"v {x!r} {y!r} {z!r}\n" for x, y, z in v.tolist())
        fh.writelines(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in f.tolist())
    return path


def test_a_cut_beside_a_crease_wins_over_it(tmp_path: Path):
    """A belt 0.4 mm below a cube's top edges (tolerance 0.5): the edges there are no seams of their
    own, so no sliver of a piece runs between them and the belt."""
    cube = _cube_obj(tmp_path / "cube.obj")
    z = 99.6
    side = np.linspace(0, 100, 21)[:-1]
    flat, level = 0 * side, z + 0 * side
    belt = np.vstack([np.column_stack([side, flat, level]), np.column_stack([100 + flat, side, level]),
                      np.column_stack([100 - side, 100 + flat, level]), np.column_stack([flat, 100 - side, level])])
    cuts = _write_curves(tmp_path / "belt.csv", {"belt": belt})
    pattern, out = _run(cube, cuts, tmp_path / "out", 0.5, division=Division.facets)
    report = json.loads((out / "cube" / "cube.report.json").read_text())
    assert len(report["cuts"]["regions"]) == 2
    areas = [p.stats.area_3d for p in pattern.pieces]
    assert min(areas) > 1000.0, sorted(areas)[:4]  # no strip 0.4 mm wide (40 mm^2 a side)
    tri = _triangles(pattern)
    assert _straddling(tri, tri[:, :, 2] - z, 0.5) == 0
    assert_check_passes(out / "cube", surface=cube, tolerance=0.5)


def test_a_curve_file_given_as_the_surface_says_what_it_is(tmp_path: Path):
    cuts = _write_curves(tmp_path / "lines.csv", {"a": np.array([[0.0, 0, 0], [1, 1, 1]])})
    result = runner.invoke(app, ["run", str(cuts), "-o", str(tmp_path / "out")])
    assert result.exit_code == 3 and "--cuts" in result.output and "lines.csv" in result.output
