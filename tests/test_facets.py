"""Meshes divided into pieces of their simplified facets (flatten_cli/meshes): closed forms
(a box is six exact rectangles, a tube's facets unroll to its area) and the invariants every
piece keeps (its flat image keeps every 3D edge, no triangle folds, seams share their vertices,
nothing of the input is farther than the tolerance from the pieces)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from flatten_cli.cli import app
from flatten_cli.distance import TriangleSearch, lattice_points
from flatten_cli.meshes.clean import clean_mesh, edge_table, orient_consistently
from flatten_cli.meshes.simplify import simplify_within
from flatten_cli.meshes.unfold import TOUCH_SHARE, _touches
from flatten_cli.options import Division, Options
from flatten_cli.pipeline import flatten_file

from .checking import assert_check_passes

runner = CliRunner()


def _box(path: Path, size: tuple[float, float, float] = (100.0, 60.0, 40.0)) -> Path:
    import pyvista as pv

    pv.Cube(x_length=size[0], y_length=size[1], z_length=size[2]).triangulate().subdivide(3).save(path)
    return path


def _torus(path: Path, noise: float = 0.0) -> Path:
    import pyvista as pv

    m = pv.ParametricTorus(ringradius=50, crosssectionradius=18, u_res=160, v_res=60).triangulate().clean()
    if noise:
        m.points = m.points + np.random.default_rng(3).normal(0, noise, m.points.shape)
    m.save(path)
    return path


def _pieces_keep_their_shape(pattern, tolerance: float) -> None:
    """Every flat edge as long as in 3D, every flat triangle counter-clockwise, pieces apart."""
    import shapely

    polygons = []
    for piece in pattern.pieces:
        p3 = pattern.points_3d[piece.vertex_ids][piece.triangles]
        p2 = piece.flat[piece.triangles]
        for i, j in ((0, 1), (1, 2), (2, 0)):
            l3 = np.linalg.norm(p3[:, i] - p3[:, j], axis=1)
            l2 = np.linalg.norm(p2[:, i] - p2[:, j], axis=1)
            assert np.max(np.abs(l2 - l3) / l3) < 1e-9
        e1, e2 = p2[:, 1] - p2[:, 0], p2[:, 2] - p2[:, 0]
        assert np.all(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0] > 0)
        outline = shapely.Polygon(piece.flat[piece.outline])
        assert outline.is_valid and outline.exterior.is_simple
        polygons.append(outline)
    union = shapely.unary_union(polygons).area
    assert union == pytest.approx(sum(p.area for p in polygons), rel=1e-9)
    assert all(p.stats.max_deviation <= tolerance for p in pattern.pieces)


def test_box_is_six_exact_rectangles(tmp_path: Path) -> None:
    path = _box(tmp_path / "box.stl")
    result = flatten_file(path, tmp_path / "out", Options(tolerance=0.5, division=Division.facets))
    pieces = result.pattern.pieces
    areas = sorted(round(p.stats.area_flat, 6) for p in pieces)
    assert areas == sorted([6000.0, 6000.0, 4000.0, 4000.0, 2400.0, 2400.0])
    assert result.pattern.report["summary"]["max_deviation"] < 1e-9
    division = result.pattern.report["surface"]["division"]
    assert division["method"] == "facets" and division["crease_edges"] == 12
    _pieces_keep_their_shape(result.pattern, 0.5)
    # every edge of the box is a seam between two faces: 12 shared edges of the box's own lengths
    summary = result.pattern.report["summary"]
    assert summary["shared_edges"] == 12 and summary["worst_seam_mismatch"] < 1e-9


def test_crease_angle_off_joins_the_faces(tmp_path: Path) -> None:
    path = _box(tmp_path / "box.stl")
    result = flatten_file(path, tmp_path / "out", Options(tolerance=0.5, division=Division.facets,
                                                          crease_angle=None))
    assert len(result.pattern.pieces) < 6
    _pieces_keep_their_shape(result.pattern, 0.5)


@pytest.mark.parametrize("noise", [0.0, 0.05])
def test_torus_facets_cover_the_surface_within_tolerance(tmp_path: Path, noise: float) -> None:
    tolerance = 0.8
    path = _torus(tmp_path / "torus.stl", noise)
    result = flatten_file(path, tmp_path / "out", Options(tolerance=tolerance, division=Division.facets))
    pattern = result.pattern
    _pieces_keep_their_shape(pattern, tolerance)
    # measured here on the input itself, both ways
    from flatten_cli.readers import read_input

    mesh = read_input(path)
    triangles = np.vstack([pattern.points_3d[p.vertex_ids][p.triangles] for p in pattern.pieces])
    cover = TriangleSearch(triangles).distances(np.vstack([mesh.vertices, mesh.vertices[mesh.faces].mean(axis=1)]))
    hug = TriangleSearch(mesh.vertices[mesh.faces]).distances(
        lattice_points(triangles.reshape(-1, 3), np.arange(3 * len(triangles)).reshape(-1, 3), 4))
    assert max(cover.max(), hug.max()) <= tolerance
    assert pattern.report["summary"]["max_deviation"] == pytest.approx(max(cover.max(), hug.max()), rel=0.1)
    # the torus's area is 4 pi^2 R r; the facets lie within the tolerance of it, either side
    area = sum(p.stats.area_flat for p in pattern.pieces)
    assert area == pytest.approx(4 * np.pi**2 * 50 * 18, rel=0.02)
    # seams: both sides of every shared edge are the same 3D vertices, so equal lengths
    assert pattern.report["summary"]["seams_match"]


def test_simplification_meets_its_budget_and_collapses_noise() -> None:
    import pyvista as pv

    m = pv.Sphere(radius=50, theta_resolution=120, phi_resolution=60).triangulate().clean()
    v = np.array(m.points) + np.random.default_rng(0).normal(0, 0.03, (m.n_points, 3))
    mesh = clean_mesh(v, np.array(m.faces).reshape(-1, 4)[:, 1:])
    facets = simplify_within(mesh, 1.0)
    assert facets.deviation <= 0.8 and len(facets.faces) < len(mesh.faces) / 10
    # R (1 - cos(a / 2)) <= budget bounds the facet size on a sphere: some hundreds of facets
    assert 100 < len(facets.faces) < 2000
    _, _, neighbours = edge_table(facets.faces)
    assert (neighbours >= 0).all()  # still closed and consistently oriented


def test_a_step_faces_facets_keep_every_point_of_its_rim() -> None:
    """A STEP face's rim is its neighbours' too: with shared_rim the facets keep all its points (a
    coarser rim would meet the plane around a knob in only some of them), and still simplify inside."""
    import pyvista as pv

    m = pv.Sphere(radius=20, theta_resolution=90, phi_resolution=90, end_phi=70).triangulate().clean()
    mesh = clean_mesh(np.array(m.points), np.array(m.faces).reshape(-1, 4)[:, 1:])
    rim = np.unique(np.sort(np.vstack([mesh.faces[:, [0, 1]], mesh.faces[:, [1, 2]], mesh.faces[:, [2, 0]]]), axis=1),
                    axis=0, return_counts=True)
    edges = rim[0][rim[1] == 1]
    ring = mesh.vertices[np.unique(edges)]
    for shared, kept in ((True, len(ring)), (False, None)):
        facets = simplify_within(mesh, 0.2, shared_rim=shared)
        assert len(facets.faces) < len(mesh.faces) / 4
        found = np.linalg.norm(ring[:, None] - facets.vertices[None], axis=2).min(axis=1) < 1e-9
        if kept is not None:
            assert found.sum() == kept  # every rim point, where it was
        else:
            assert found.sum() < len(ring)  # (quadric collapse thins the rim out)


def test_relative_tolerance_is_a_share_of_the_diagonal(tmp_path: Path) -> None:
    path = _box(tmp_path / "box.stl")
    out = tmp_path / "out"
    result = runner.invoke(app, ["run", str(path), "-o", str(out), "-t", "1%", "--quiet"])
    assert result.exit_code == 0, result.output
    report = json.loads((out / "box" / "box.report.json").read_text())
    assert report["tolerance"] == pytest.approx(0.01 * np.sqrt(100**2 + 60**2 + 40**2))
    bad = runner.invoke(app, ["run", str(path), "-o", str(out), "-t", "abc%"])
    assert bad.exit_code == 2 and "percentage" in bad.output


def test_info_prints_the_division_of_a_mesh(tmp_path: Path) -> None:
    path = _box(tmp_path / "box.stl")
    result = runner.invoke(app, ["info", str(path), "-t", "0.5%"])
    assert result.exit_code == 0, result.output
    assert "division by facets at tolerance 0.616" in result.output and "6 pieces" in result.output


def test_a_tolerance_keeping_too_many_facets_is_refused_naming_one_that_works(tmp_path: Path, monkeypatch) -> None:
    import flatten_cli.meshes.divide as divide

    path = _torus(tmp_path / "torus.stl")
    monkeypatch.setattr(divide, "MAX_FACETS", 100)
    result = runner.invoke(app, ["run", str(path), "-o", str(tmp_path / "out"), "-t", "0.05", "--division", "facets"])
    assert result.exit_code == 3
    (line,) = [x for x in result.output.splitlines() if x.startswith("error:")]
    assert "torus.stl" in line and "facets of the mesh" in line and "try -t" in line
    assert not (tmp_path / "out" / "torus").exists()


def _tube_with_sliver_strip(width: float) -> tuple[np.ndarray, np.ndarray]:
    """An open tube R=40, H=80 whose grid has one extra column ``width`` beside another: a strip of
    slivers along its height, as marching cubes leaves where the surface grazes a grid plane."""
    grid = np.linspace(0, 2 * np.pi, 64, endpoint=False)
    angles = np.sort(np.concatenate([grid, [grid[10] + width / 40]]))
    heights = np.linspace(0, 80, 41)
    a, z = np.meshgrid(angles, heights, indexing="ij")
    v = np.column_stack([40 * np.cos(a.ravel()), 40 * np.sin(a.ravel()), z.ravel()])
    n, m = len(angles), len(heights)
    i, j = np.meshgrid(np.arange(n), np.arange(m - 1), indexing="ij")
    p, q = i * m + j, ((i + 1) % n) * m + j
    f = np.vstack([np.column_stack([p.ravel(), q.ravel(), q.ravel() + 1]),
                   np.column_stack([p.ravel(), q.ravel() + 1, p.ravel() + 1])])
    return v, f


def test_a_strip_of_slivers_is_collapsed_before_the_facets() -> None:
    from flatten_cli.meshes.clean import collapse_short_edges

    v, f = _tube_with_sliver_strip(0.02)
    mesh = clean_mesh(v, f)
    collapsed, moved = collapse_short_edges(mesh, 0.05)
    assert len(collapsed.vertices) == len(mesh.vertices) - 41  # the extra column joined its neighbour
    assert 0.009 < moved < 0.011  # each pair met halfway
    p = collapsed.vertices[collapsed.faces]
    height = np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1) / np.linalg.norm(
        np.roll(p, -1, axis=1) - p, axis=2).max(axis=1)
    assert height.min() > 1.0
    _, _, neighbours = edge_table(collapsed.faces)
    assert (neighbours >= 0).sum() == (neighbours >= 0).size - 2 * 64  # still a tube: only its two rims open
    same, none = collapse_short_edges(mesh, 0.01)
    assert none == 0.0 and same is mesh


def _plate_with_rounded_edge(radius: float, segments: int) -> tuple[np.ndarray, np.ndarray]:
    """A plate 2 x radius thick, 10 long (x) and 5 deep, its edge at y = 0 rounded in a half circle of
    the given segments; 21 columns of vertices along x."""
    x = np.linspace(0.0, 10.0, 21)
    a = np.linspace(np.pi / 2, 3 * np.pi / 2, segments + 1)  # top (z = +r) round to bottom (z = -r)
    section = [(5.0, radius)] + [(radius * np.cos(t), radius * np.sin(t))
                                 for t in a] + [(5.0, -radius)]
    ring = np.array(section)
    v = np.array([[xi, y, z] for xi in x for y, z in ring])
    m = len(ring)
    f = []
    for i in range(len(x) - 1):
        for j in range(m - 1):
            p, q = i * m + j, (i + 1) * m + j
            f += [[p, q, q + 1], [p, q + 1, p + 1]]
    return v, np.array(f)


def test_a_rounded_edge_finer_than_the_tolerance_becomes_a_sharp_one() -> None:
    from flatten_cli.meshes.clean import collapse_short_edges

    v, f = _plate_with_rounded_edge(0.3, 18)  # arc segments 0.052 long, the arc 0.3 from its chord's middle
    mesh = clean_mesh(v, f)
    edges, _, _ = edge_table(mesh.faces)
    short = np.linalg.norm(np.diff(mesh.vertices[edges], axis=1)[:, 0], axis=1) < 0.1
    assert short.sum() == 21 * 18
    kept, _ = collapse_short_edges(mesh, 0.1)  # each arc reaches farther than the short edges: kept
    assert kept is mesh
    sharp, moved = collapse_short_edges(mesh, 0.1, chain_reach=0.4)
    edges, _, _ = edge_table(sharp.faces)
    assert np.linalg.norm(np.diff(sharp.vertices[edges], axis=1)[:, 0], axis=1).min() >= 0.1
    assert len(sharp.vertices) == 21 * 3
    assert 0.15 < moved <= 0.3  # the arc's points to the sharp edge at its mean, both ways
    search = TriangleSearch(sharp.vertices[sharp.faces])
    assert search.distances(lattice_points(mesh.vertices, mesh.faces)).max() <= moved + 1e-9


def test_a_thin_tube_is_not_merged_into_a_line() -> None:
    from flatten_cli.meshes.clean import collapse_short_edges

    a = np.linspace(0, 2 * np.pi, 12, endpoint=False)
    v = np.array([[x, 0.1 * np.cos(t), 0.1 * np.sin(t)] for x in np.linspace(0, 10, 11) for t in a])
    f = [[i * 12 + j, (i + 1) * 12 + j, (i + 1) * 12 + (j + 1) % 12] for i in range(10) for j in range(12)]
    f += [[i * 12 + j, (i + 1) * 12 + (j + 1) % 12, i * 12 + (j + 1) % 12] for i in range(10) for j in range(12)]
    mesh = clean_mesh(v, np.array(f))
    same, moved = collapse_short_edges(mesh, 0.1, chain_reach=0.4)  # each loop (0.052 edges) would be a point
    assert same is mesh and moved == 0.0


def _box_mesh(low: tuple[float, float, float], size: tuple[float, float, float]) -> tuple[np.ndarray, np.ndarray]:
    corners = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)], dtype=float)
    faces = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                      [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])
    return np.asarray(low) + corners * np.asarray(size), faces


def _box_and_wire() -> tuple[np.ndarray, np.ndarray]:
    """A 2 x 2 x 1 block and, 1 away from it, a wire 0.001 x 0.001 across and 1.5 long (a STEP
    model's lead, drawn as a solid that thin)."""
    v1, f1 = _box_mesh((0.0, 0.0, 0.0), (2.0, 2.0, 1.0))
    v2, f2 = _box_mesh((3.0, 0.5, 0.5), (1.5, 0.001, 0.001))
    return np.vstack([v1, v2]), np.vstack([f1, f2 + len(v1)])


def test_a_part_thinner_than_the_short_edges_is_kept_as_it_is() -> None:
    from flatten_cli.meshes.clean import collapse_short_edges

    v, f = _box_and_wire()
    mesh = clean_mesh(v, f)
    out, moved = collapse_short_edges(mesh, 0.01, chain_reach=0.04)  # the wire's ends would be points
    search = TriangleSearch(out.vertices[out.faces])
    assert search.distances(lattice_points(mesh.vertices, mesh.faces)).max() < 1e-9
    assert len(out.faces) == 24 and moved == 0.0


def test_a_wire_beside_a_block_is_covered(tmp_path: Path) -> None:
    import pyvista as pv

    v, f = _box_and_wire()
    path = tmp_path / "wire.ply"
    pv.PolyData(v, np.hstack([np.full((len(f), 1), 3), f]).ravel()).save(path)
    out = tmp_path / "out"
    result = CliRunner().invoke(app, ["run", str(path), "-t", "0.02", "--division", "facets", "-o", str(out),
                                      "--quiet"])
    assert result.exit_code == 0, result.output
    report = json.loads((out / "wire" / "wire.report.json").read_text())
    assert report["summary"]["max_deviation"] < 0.02 and not report["summary"].get("not_covered")
    assert_check_passes(out / "wire", path, 0.02)


def test_a_finger_on_a_rim_is_no_crack() -> None:
    # a plate 4 x 4 with a finger 1.6 long on its rim: one triangle on an edge of 0.34, whose two ends lie
    # 3.2 apart along the rim (out to the tip and back) and 0.34 apart in space, within the crack's gap
    v = np.array([[0, 0, 0], [2.0, 0, 0], [2.34, 0, 0], [4, 0, 0], [4, 4, 0], [0, 4, 0], [2.17, -1.6, 0]], float)
    f = np.array([[0, 1, 5], [1, 2, 5], [2, 4, 5], [2, 3, 4], [1, 6, 2]])
    mesh = clean_mesh(v, f, crack=0.46)
    assert TriangleSearch(mesh.vertices[mesh.faces]).distances(v).max() < 1e-9
    assert len(mesh.faces) == 5


def test_a_part_collapsed_to_nothing_keeps_its_triangles(monkeypatch) -> None:
    import fast_simplification
    import pyvista as pv

    from flatten_cli.meshes.simplify import _collapse

    # Minetest's pipe (1.7 mm, 7 parts) at the default 0.5 mm: the decimation left no triangle, and
    # flatten info ended in a traceback
    monkeypatch.setattr(fast_simplification, "simplify", lambda v, f, **_: (np.zeros((0, 3)), np.zeros((0, 3), int)))
    rod = pv.Cylinder(radius=0.2, height=1.0, resolution=6).triangulate().clean()
    v, f = np.asarray(rod.points, dtype=float), rod.faces.reshape(-1, 4)[:, 1:]
    v2, f2 = _collapse(v, f, 4, np.zeros(len(f), dtype=bool))
    assert len(f2) == len(f) and np.array_equal(v2, v)


def test_a_lonely_peak_of_the_deviation_is_split_where_it_is() -> None:
    from flatten_cli.meshes.simplify import split_peaks

    # the input: a fine grid with one narrow bump 0.3 high; the facets: the flat 4 x 4 grid under it
    g = np.linspace(0.0, 4.0, 81)
    x, y = np.meshgrid(g, g, indexing="ij")
    z = 0.3 * np.exp(-((x - 1.3) ** 2 + (y - 2.6) ** 2) / 0.02)
    fine_v = np.column_stack([x.ravel(), y.ravel(), z.ravel()])
    n = 81
    p, q = np.meshgrid(np.arange(n - 1), np.arange(n - 1), indexing="ij")
    a = (p * n + q).ravel()
    fine_f = np.vstack([np.column_stack([a, a + n, a + n + 1]), np.column_stack([a, a + n + 1, a + 1])])
    mesh = clean_mesh(fine_v, fine_f)
    c = np.linspace(0.0, 4.0, 5)
    cx, cy = np.meshgrid(c, c, indexing="ij")
    v = np.column_stack([cx.ravel(), cy.ravel(), np.zeros(25)])
    p, q = np.meshgrid(np.arange(4), np.arange(4), indexing="ij")
    a = (p * 5 + q).ravel()
    f = np.vstack([np.column_stack([a, a + 5, a + 6]), np.column_stack([a, a + 6, a + 1])])
    search = TriangleSearch(mesh.vertices[mesh.faces])
    before = TriangleSearch(v[f]).distances(mesh.vertices).max()
    assert before > 0.29
    v2, f2 = split_peaks(v, f, mesh, search, tolerance=0.5)
    assert len(f2) > len(f)
    assert TriangleSearch(v2[f2]).distances(mesh.vertices).max() < 0.7 * before
    assert np.linalg.norm(v2[len(v):] - [1.3, 2.6, 0.3], axis=1).min() < 1e-9  # a corner on the bump's top
    flat_v, flat_f = split_peaks(v, f, clean_mesh(v, f), TriangleSearch(v[f]), tolerance=0.5)
    assert flat_f is f  # nothing stands out on the facets' own surface


def test_a_peak_at_a_facet_corner_is_not_split_into_facets_of_no_area() -> None:
    from flatten_cli.meshes.simplify import _split_at

    v = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]])
    f = np.array([[0, 1, 2], [1, 3, 2]])
    _, _, neighbours = edge_table(f)
    corner = (0, np.array([1e-3, 0, 0]), np.array([0.998, 0.001, 0.001]))  # (CGAL's lion at 0.5 %)
    same_v, same_f = _split_at(v, f, neighbours, [corner])
    assert same_f is f and same_v is v
    rim = (0, np.array([0.5, 1e-3, 0.0]), np.array([0.5, 0.5, 0.0]))  # by the rim edge 0-1: its points are shared
    assert _split_at(v, f, neighbours, [rim], shared_rim=True)[1] is f  # (a STEP face's rim: bracket(38))
    assert len(_split_at(v, f, neighbours, [rim])[1]) == 3  # (a scan's rim: its facet alone split in two)
    edge = (0, np.array([0.5, 0.5, 0.01]), np.array([0.0, 0.5, 0.5]))  # on the diagonal: both facets split
    v2, f2 = _split_at(v, f, neighbours, [edge])
    p = v2[f2]
    assert len(f2) == 4 and (np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1) > 0.1).all()


def test_no_piece_has_a_tongue_along_a_sliver_strip(tmp_path: Path) -> None:
    import pyvista as pv

    v, f = _tube_with_sliver_strip(0.02)
    path = tmp_path / "tube.ply"
    pv.PolyData(v, np.hstack([np.full((len(f), 1), 3), f]).ravel()).save(path)
    tolerance = 0.5
    result = flatten_file(path, tmp_path / "out", Options(tolerance=tolerance, division=Division.facets))
    _pieces_keep_their_shape(result.pattern, tolerance)
    import shapely

    reach = tolerance / 20  # the shared checker's seam reach: a tongue narrower than this is two seams at once
    for piece in result.pattern.pieces:  # opened by that reach, a piece loses no tongue (0.02 x 80 mm = 1.6 mm^2)
        outline = shapely.Polygon(piece.flat[piece.outline])
        assert outline.area - outline.buffer(-reach).buffer(reach).area < 0.2, piece.id
    assert_check_passes(tmp_path / "out", path, tolerance)


def test_a_scan_with_debris_islands_is_still_simplified() -> None:
    """An open height field (a range scan) with a few beads of debris floating above it: a collapse
    over the whole mesh shrinks the beads away, and then no reduction met the budget."""
    import pyvista as pv

    n = 160
    x, y = np.meshgrid(np.linspace(-80, 80, n), np.linspace(-80, 80, n), indexing="ij")
    z = 20 * np.exp(-(x**2 + y**2) / 2000)
    v = np.column_stack([x.ravel(), y.ravel(), z.ravel()])
    i, j = np.meshgrid(np.arange(n - 1), np.arange(n - 1), indexing="ij")
    p = (i * n + j).ravel()
    f = np.vstack([np.column_stack([p, p + n, p + n + 1]), np.column_stack([p, p + n + 1, p + 1])])
    bead = pv.Icosphere(radius=1.5, nsub=1)  # 80 triangles
    bead_v, bead_f = np.asarray(bead.points), np.asarray(bead.faces).reshape(-1, 4)[:, 1:]
    for cx, cy in [(-50, -50), (40, -30), (10, 60), (-60, 20)]:
        f = np.vstack([f, bead_f + len(v)])
        v = np.vstack([v, bead_v + [cx, cy, 30.0]])
    mesh = clean_mesh(v, f)
    facets = simplify_within(mesh, 0.5)
    assert facets.deviation <= 0.8 * 0.5
    assert len(facets.faces) < 0.05 * len(mesh.faces)
    beads = v[-4 * len(bead_v):]
    assert TriangleSearch(facets.vertices[facets.faces]).distances(beads).max() < 1e-9  # kept as they are


def test_a_growing_piece_never_touches_itself():
    """A facet joins only where its new corner and edges keep clear of the rest of its piece: a corner
    landing on another facet's edge (not on its corner), or an edge running through another facet's
    corner, would make the outline touch itself (CGAL's cheese: two self-touching outlines at 1 %)."""
    placed = np.array([[[0.0, 0.0], [2.0, 0.0], [1.0, 1.0]]])
    reach = TOUCH_SHARE * 4
    on_edge = np.array([1.0, 0.0])  # the middle of the placed facet's edge
    assert _touches(np.array([1.0, -2.0]), on_edge, np.array([3.0, -1.0]), placed, reach)
    # the new edge p -> r runs through the placed corner (1, 1)
    assert _touches(np.array([1.0, 3.0]), np.array([1.0, -0.5]), np.array([3.0, 3.0]), placed, reach)
    # clear of it by a little more than the reach
    assert not _touches(np.array([1.0, -2.0]), np.array([1.0, -1e-5]), np.array([3.0, -1.0]), placed, reach)
    # sharing the placed facet's edge (p and q its corners) is how pieces grow, not a touch
    assert not _touches(np.array([2.0, 0.0]), np.array([1.0, -1.0]), np.array([0.0, 0.0]), placed, reach)


def _heights(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    p = v[f]
    return np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1) / np.linalg.norm(
        np.roll(p, -1, axis=1) - p, axis=2).max(axis=1)


def test_a_piece_wrapped_round_a_thin_sheets_rim_never_lies_over_itself() -> None:
    """A facet closing a notch of its piece (its third corner placed already) joins only where it keeps
    clear of the piece's other facets: on a sheet 0.05 mm thick at a tolerance of 0.79 its rims judge no
    crease, a piece wraps from one side round the rim onto the other, and a notch's facet on one side
    lay over facets of the other (the outline crossed itself: no cutter takes it)."""
    import shapely
    from shapely.strtree import STRtree

    from flatten_cli.meshes.divide import divide_into_facets

    from .corpus import bent_sheet

    v, f = bent_sheet(thickness=0.05, size=10.0)
    division = divide_into_facets(v, f, Options(tolerance=0.79))
    for piece in division.pieces:
        polygons = [shapely.Polygon(t) for t in piece.flat[piece.triangles]]
        tree = STRtree(polygons)
        overlaps = [(i, int(j)) for i, a in enumerate(polygons) for j in tree.query(a)
                    if j > i and a.intersection(polygons[j]).area > 1e-9]
        assert overlaps == []
        assert shapely.LineString(piece.flat[np.r_[piece.outline, piece.outline[:1]]]).is_simple


def test_two_slivers_on_one_facet_are_both_flipped() -> None:
    """Two slivers whose longest edges are two edges of one facet both want it: the thinner is
    flipped first, the other the next round (were both to wait, neither would ever be)."""
    from flatten_cli.meshes.simplify import flip_slivers

    out = np.array([2.0, 1.0]) / np.sqrt(5.0)  # outward across edge 1 -> 2
    v = np.array([[0, 0, 0], [2, 0, 0], [1, 2, 0], [1, -0.05, 0], [1.5 + 0.06 * out[0], 1 + 0.06 * out[1], 0]])
    f = np.array([[0, 1, 2], [1, 0, 3], [2, 1, 4]])
    assert (_heights(v, f) < 0.1).sum() == 2
    flipped = flip_slivers(v, f, 0.5)
    assert _heights(v, flipped).min() > 0.1
    assert len({tuple(sorted(t)) for t in flipped.tolist()}) == 3  # still three facets, none twice
    _, _, nb = edge_table(flipped)
    assert (nb >= 0).sum() == 4  # two inner edges, oriented alike on both sides


def test_a_sliver_along_the_rim_is_dropped() -> None:
    """A sliver whose longest edge is on the rim has no neighbour to flip with; as a piece of its own
    its long side would run a hair from its short ones (CGAL's ALSTOM_TEST4 at 1 %). It goes, its
    corner joins the rim, and what it covered lies within its height of the facets beside it."""
    from flatten_cli.meshes.simplify import drop_rim_slivers

    # a fan of two facets under a corner 0.03 above the rim edge 0 -> 1: the sliver (0, 1, 4)
    v = np.array([[0, 0, 0], [10, 0, 0], [10, 5, 0], [0, 5, 0], [5, 0.03, 0]], dtype=float)
    f = np.array([[0, 1, 4], [1, 2, 4], [2, 3, 4], [3, 0, 4]])
    kept = drop_rim_slivers(v, f, 0.1)
    assert kept.tolist() == f[1:].tolist()
    assert drop_rim_slivers(v, f, 0.02) is f  # higher than asked: kept
    # a sliver whose corner is on the rim already would leave that corner on it twice: kept
    notched = f[[0, 1, 3]]  # (without the facet 2, 3, 4 the corner 4 is on the rim)
    assert drop_rim_slivers(v, notched, 0.1) is notched


def test_an_open_cube_reports_the_deviation_its_corners_have(tmp_path: Path) -> None:
    """Ten big triangles: whatever divides them, the report's largest deviation is what dense samples
    of the input find (a field's bands cut the corners by 1.6 where their own figure said 1.1)."""
    from flatten_cli.check import read_stripes
    from flatten_cli.distance import surface_samples

    v = np.array([[0, 0, 0], [100, 0, 0], [100, 100, 0], [0, 100, 0], [100, 0, 100], [100, 100, 100],
                  [0, 100, 100], [0, 0, 100]], dtype=float)
    f = np.array([[0, 1, 2], [0, 2, 3], [1, 4, 2], [2, 4, 5], [2, 5, 6], [2, 6, 3], [5, 4, 7], [5, 7, 6],
                  [6, 7, 3], [3, 7, 0]])
    path = tmp_path / "open_cube.obj"
    path.write_text("".join(f"v {x} {y} {z}\n" for x, y, z in v) + "".join(f"f {a + 1} {b + 1} {c + 1}\n"
                                                                            for a, b, c in f))
    out = tmp_path / "out"
    assert runner.invoke(app, ["run", str(path), "-o", str(out), "-t", "1%", "--quiet"]).exit_code == 0
    report = json.loads((out / "open_cube" / "open_cube.report.json").read_text())
    stripes = read_stripes(out / "open_cube" / "open_cube.stripes.obj")
    dense = surface_samples(v, f, 0.5)  # (a lattice 0.5 apart on every triangle)
    measured = max(float(TriangleSearch(stripes.v[stripes.tri_v]).distances(dense).max()),
                   float(TriangleSearch(v[f]).distances(surface_samples(stripes.v, stripes.tri_v, 0.5)).max()))
    assert measured <= report["summary"]["max_deviation"] * (1 + 1e-6) + 1e-9
    assert report["summary"]["max_deviation"] <= max(1.3 * measured, measured + 0.1 * report["tolerance"])


def test_a_sliver_folded_back_over_its_neighbour_is_flipped() -> None:
    """A rim sliver standing up from its neighbour and leaning back over it (its quadrangle is not
    convex in its mean plane): the flip lays two facets beside its corner, facing the neighbour's way."""
    from flatten_cli.meshes.simplify import flip_slivers

    v = np.array([[0, 0, 0], [2, 0, 0], [1, 2, 0], [1, 0.05, 0.2]])
    f = np.array([[0, 1, 2], [1, 0, 3]])
    assert _heights(v, f)[1] < 0.25
    flipped = flip_slivers(v, f, 0.5)
    assert _heights(v, flipped).min() > 0.25
    n = np.cross(v[flipped[:, 1]] - v[flipped[:, 0]], v[flipped[:, 2]] - v[flipped[:, 0]])
    assert (n[:, 2] / np.linalg.norm(n, axis=1) > 0.9).all()


def test_a_rim_corner_out_in_the_air_is_put_back_on_the_rim() -> None:
    """A corner of the facets' rim 0.4 out past a flat scan's rim is moved onto the rim; a corner
    over the inside of the scan stays where the simplification put it."""
    from flatten_cli.meshes.simplify import snap_to_rim

    x, y = np.meshgrid(np.linspace(0, 10, 21), np.linspace(0, 10, 21), indexing="ij")
    fine_v = np.column_stack([x.ravel(), y.ravel(), np.zeros(x.size)])
    i, j = np.meshgrid(np.arange(20), np.arange(20), indexing="ij")
    p = (i * 21 + j).ravel()
    fine = clean_mesh(fine_v, np.vstack([np.column_stack([p, p + 21, p + 22]), np.column_stack([p, p + 22, p + 1])]))
    x, y = np.meshgrid(np.linspace(0, 10, 3), np.linspace(0, 10, 3), indexing="ij")
    v = np.column_stack([x.ravel(), y.ravel(), np.zeros(x.size)])
    v[7] = [10.4, 5.0, 0.0]  # out past the rim x = 10
    v[4] = [5.0, 5.0, 0.4]  # above the inside
    i, j = np.meshgrid(np.arange(2), np.arange(2), indexing="ij")
    p = (i * 3 + j).ravel()
    f = np.vstack([np.column_stack([p, p + 3, p + 4]), np.column_stack([p, p + 4, p + 1])])
    search = TriangleSearch(fine.vertices[fine.faces])
    snapped = snap_to_rim(v, f, fine, search, 0.25)
    assert np.allclose(snapped[7], [10.0, 5.0, 0.0])
    assert np.array_equal(np.delete(snapped, 7, axis=0), np.delete(v, 7, axis=0))
    assert snap_to_rim(snapped, f, fine, search, 0.25) is snapped  # nothing left out there


def _tube_of_two_patches() -> tuple[np.ndarray, np.ndarray]:
    """An open tube R=40, H=80 made of two patches that meet at z = 40 without sharing their
    vertices there: 64 columns below, 48 above (a T-junction at most vertices of the joint, each
    within a chord's sagitta, 0.09 mm, of the other side's edge), as CAD exports leave them."""
    verts, faces = [], []
    for n, z0, z1 in ((64, 0.0, 40.0), (48, 40.0, 80.0)):
        a, z = np.meshgrid(np.linspace(0, 2 * np.pi, n, endpoint=False), np.linspace(z0, z1, 11), indexing="ij")
        base = sum(len(x) for x in verts)
        verts.append(np.column_stack([40 * np.cos(a.ravel()), 40 * np.sin(a.ravel()), z.ravel()]))
        i, j = np.meshgrid(np.arange(n), np.arange(10), indexing="ij")
        p, q = base + i * 11 + j, base + ((i + 1) % n) * 11 + j
        faces += [np.column_stack([p.ravel(), q.ravel(), q.ravel() + 1]),
                  np.column_stack([p.ravel(), q.ravel() + 1, p.ravel() + 1])]
    return np.vstack(verts), np.vstack(faces)


def test_two_patches_meeting_at_t_junctions_are_zipped_into_one_seam(tmp_path: Path) -> None:
    import pyvista as pv

    v, f = _tube_of_two_patches()
    welded = clean_mesh(v, f)
    _, _, neighbours = edge_table(welded.faces)
    assert (neighbours < 0).sum() == 2 * 64 + 2 * 48  # the joint is open on both sides
    zipped = clean_mesh(v, f, crack=0.125)
    _, _, neighbours = edge_table(zipped.faces)
    assert (neighbours < 0).sum() == 64 + 48  # only the tube's two ends are open
    path = tmp_path / "tube.ply"
    pv.PolyData(v, np.hstack([np.full((len(f), 1), 3), f]).ravel()).save(path)
    tolerance = 0.5
    result = flatten_file(path, tmp_path / "out", Options(tolerance=tolerance, division=Division.facets))
    _pieces_keep_their_shape(result.pattern, tolerance)
    z = [result.pattern.points_3d[piece.vertex_ids][:, 2] for piece in result.pattern.pieces]
    assert any(h.min() < 39 and h.max() > 41 for h in z)  # pieces run across the joint (47 pieces, 25 now)
    assert_check_passes(tmp_path / "out", path, tolerance)


def _area(v: np.ndarray, f: np.ndarray) -> float:
    return float(0.5 * np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1).sum())


def test_a_sliver_along_the_rim_is_not_zipped_into_its_own_edge() -> None:
    """Stitching cracks puts rim vertices into the rim edges of the other side; a rim sliver's own
    corner within the reach of its own long edge is no such vertex (CGAL's b9_mesh lost a triangle
    3.4 mm from everything that way, its split triangles having no area)."""
    # a square with a notch cut from its top down to z, 0.02 above the rim edge x -> y below it
    x, y, z, left, right, notch_left, notch_right = range(7)
    v = np.array([[0, 0, 0], [10, 0, 0], [5, 0.02, 0], [0, 5, 0], [10, 5, 0], [4.9, 5, 0], [5.1, 5, 0]])
    f = np.array([[x, y, z], [x, z, notch_left], [x, notch_left, left], [z, y, right], [z, right, notch_right]])
    cleaned = clean_mesh(v, f, crack=0.1)
    assert _area(cleaned.vertices, cleaned.faces) == pytest.approx(_area(v, f))
    assert len(cleaned.faces) == 5


def test_a_finely_sampled_crack_is_stitched_pair_by_pair() -> None:
    """Two sheets meeting along a crack 0.01 wide, each side sampled every 0.05 (finer than the reach
    0.2): every vertex merges with its twin only, not along the whole chain of near pairs."""
    x = np.linspace(0.0, 10.0, 201)
    top = np.column_stack([x, np.full_like(x, 0.005), np.zeros_like(x)])
    bottom = np.column_stack([x, np.full_like(x, -0.005), np.zeros_like(x)])
    far_top = top + [0, 1, 0]
    far_bottom = bottom - [0, 1, 0]
    v = np.vstack([top, far_top, bottom, far_bottom])
    n = len(x)
    quads = [(k, k + 1, n + k + 1, n + k) for k in range(n - 1)]  # the top sheet, y from 0.005 to 1.005
    quads += [(2 * n + k + 1, 2 * n + k, 3 * n + k, 3 * n + k + 1) for k in range(n - 1)]
    f = np.array([t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))])
    cleaned = clean_mesh(v, f, crack=0.2)
    assert len(cleaned.vertices) == 3 * n  # the crack's two rows are one
    assert _area(cleaned.vertices, cleaned.faces) == pytest.approx(2 * 10 * 1.005)  # (each side half the gap)
    _, _, nb = edge_table(cleaned.faces)
    assert (nb < 0).sum() == 2 * (n - 1) + 4  # only the far rims and the ends are open


def test_a_fin_root_over_another_parts_edge_is_put_into_it() -> None:
    from flatten_cli.meshes.divide import rims_into_edges

    # a square plate cut by its diagonal (0, 0) - (100, 100), and a fin standing on it whose
    # open root runs 0.05 above that diagonal (not joined to the plate): the diagonal, a seam of
    # the plate's pieces wherever the plate is cut there, ran along the root's edges
    plate = np.array([[0, 0, 0], [100, 0, 0], [100, 100, 0], [0, 100, 0]], dtype=float)
    root = np.array([[30, 30, 0.05], [70, 70, 0.05]])
    top = np.array([[30, 30, 20.0], [70, 70, 20.0]])
    v = np.vstack([plate, root, top])
    f = np.array([[0, 1, 2], [0, 2, 3], [4, 5, 7], [4, 7, 6]])
    out = rims_into_edges(v, f, 0.1)
    e = np.sort(np.concatenate([out[:, [0, 1]], out[:, [1, 2]], out[:, [2, 0]]]), axis=1)
    keys, counts = np.unique(e, axis=0, return_counts=True)
    assert counts[(keys == [4, 5]).all(axis=1)] == 3  # the root is an edge of the plate's facets too
    assert len(out) == 6 + 2  # both plate facets split in three along the diagonal
    assert rims_into_edges(v, f, 0.01) is f  # a root farther than the reach stays apart
    p = v[out]
    assert np.all(np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1) > 0)


def test_a_sliver_is_not_taken_by_its_short_edge_as_a_spike() -> None:
    from flatten_cli.meshes.unfold import grow_pieces

    # a sliver 0.02 wide and 10 long (p, q, r) on a wall's top edge p-q, two cap facets along its
    # long sides: the wall's piece, first, would take the sliver as a spike between the two caps'
    # pieces, its sides 0.01 from each other (CGAL's boeing at 1 %: a fan of cap slivers 0.005 wide)
    p, q, r = [0.0, 0, 0], [0.02, 0, 0], [0.01, 10, 0]
    w, b, c = [0.01, 0, -1], [-5.0, 5, 0], [5.0, 5, 0]
    v = np.array([p, q, r, w, b, c])
    f = np.array([[0, 1, 2], [1, 0, 3], [0, 2, 4], [2, 1, 5]])  # sliver, wall, cap beside p-r, cap beside r-q
    _, _, neighbours = edge_table(f)
    guide = np.array([[2.0] * 3, [0.0] * 3, [1.0] * 3, [1.0] * 3])
    blocked = np.zeros(f.shape, dtype=bool)
    spiked = grow_pieces(v, f, neighbours, blocked, guide)
    assert any({0, 1} <= set(piece.faces.tolist()) for piece in spiked)  # (as it was)
    pieces = grow_pieces(v, f, neighbours, blocked, guide, apart=0.055 * 0.5)
    home = next(piece for piece in pieces if 0 in piece.faces)
    assert 2 in home.faces or 3 in home.faces  # in a cap's piece, along one of its long sides
    assert sorted(np.concatenate([piece.faces for piece in pieces]).tolist()) == [0, 1, 2, 3]


def test_a_facet_across_an_edge_of_no_length_has_no_place() -> None:
    import warnings

    from flatten_cli.meshes.unfold import _apex

    # two corners of a simplified CAD mesh's fold land on one point of the plane (br38x4, bulldog):
    # the apex over them was 0 / 0, with numpy's warnings on the user's terminal
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert np.isnan(_apex(np.array([1.0, 2.0]), np.array([1.0, 2.0]), 1.0, 1.0)).all()
        assert np.allclose(_apex(np.zeros(2), np.array([2.0, 0.0]), np.sqrt(2), np.sqrt(2)), [1.0, -1.0])


def test_a_fan_of_needles_is_one_piece() -> None:
    from flatten_cli.meshes.unfold import grow_pieces

    # a strip 100 x 2 laid as a CAD export lays a planar face: a fan of needles from its corner
    # (100, 0), each 10 long on its short side, beside a row of squares grown into pieces 15 wide
    # across the strip (br38x4: needles 1056 mm long, 0.4 mm high). Grown with the rest, each needle
    # went by its short side to the squares' piece beyond it: five pieces, each with needles whose
    # long sides ran a hair from the next piece's for up to 100, which no seam check can pair. The
    # piece that takes one needle takes the others beside it first, beyond its band
    xs = np.arange(0, 101, 10.0)
    v = np.array([(x, 2.0, 0.0) for x in xs] + [(0.0, 0.0, 0.0), (100.0, 0.0, 0.0)] + [(x, 12.0, 0.0) for x in xs])
    fan = [[12, i + 1, i] for i in range(10)] + [[11, 12, 0]]
    squares = [[i, i + 1, 14 + i] for i in range(10)] + [[i, 14 + i, 13 + i] for i in range(10)]
    f = np.array(fan + squares)
    _, _, neighbours = edge_table(f)
    guide = v[f][:, :, 0]
    pieces = grow_pieces(v, f, neighbours, np.zeros(f.shape, dtype=bool), guide, band=15.0, apart=0.055)
    assert sorted(np.concatenate([piece.faces for piece in pieces]).tolist()) == list(range(len(f)))
    home = [piece for piece in pieces if set(piece.faces.tolist()) & set(range(len(fan)))]
    assert len(home) == 1 and set(range(len(fan))) <= set(home[0].faces.tolist())  # and the squares at its end
    flat = home[0].flat[home[0].triangles]
    local = home[0].vertices[home[0].triangles]
    np.testing.assert_allclose(np.linalg.norm(np.roll(flat, -1, axis=1) - flat, axis=2),
                               np.linalg.norm(v[np.roll(local, -1, axis=1)] - v[local], axis=2), atol=1e-9)
    assert len(pieces) == 5  # the squares in slabs as before, the first with the fan


def test_a_lone_sliver_piece_is_given_to_the_piece_along_its_long_side() -> None:
    from flatten_cli.meshes.unfold import grow_pieces

    # a needle (0.02 across its short side, 10 long) whose short side and one long side border one
    # piece's facets and whose other long side borders a second piece's: grown first from both
    # sides, the needle was left a piece of its own 0.01 wide (CGAL's blade at 1 %)
    p, q, r = [0.0, 0, 0], [0.02, 0, 0], [0.01, 10, 0]
    v = np.array([p, q, r, [0.01, -5, 0], [-5.0, 5, 0], [5.0, 5, 0]])
    f = np.array([[0, 1, 2], [1, 0, 3], [0, 2, 4], [2, 1, 5]])
    _, _, neighbours = edge_table(f)
    guide = np.array([[9.0] * 3, [0.0] * 3, [1.0] * 3, [0.5] * 3])
    blocked = np.zeros(f.shape, dtype=bool)
    blocked[1, :] = blocked[2, :] = True  # the facets below and left of the needle: a piece each
    blocked[0, 0] = blocked[0, 2] = True
    alone = grow_pieces(v, f, neighbours, blocked, guide, band=1.0)  # the needle beyond every piece's reach
    assert len(alone) == 4
    pieces = grow_pieces(v, f, neighbours, blocked, guide, band=1.0, apart=0.055 * 0.5)
    assert len(pieces) == 3
    home = next(piece for piece in pieces if 0 in piece.faces)
    assert 3 in home.faces and len(home.faces) == 2
    flat = home.flat[home.triangles]
    lengths = np.linalg.norm(np.roll(flat, -1, axis=1) - flat, axis=2)
    local = home.vertices[home.triangles]
    assert np.allclose(lengths, np.linalg.norm(v[np.roll(local, -1, axis=1)] - v[local], axis=2))


def _cone(top: float, rings: int) -> tuple[np.ndarray, np.ndarray]:
    """A cone of radius 10 at z = 0 up to an apex at z = 10, cut at z = top with a centre vertex
    there (top = 10: the whole cone), in rings of 24 vertices."""
    a = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    z = np.linspace(0, top, rings + 1)[:-1] if top < 10 else np.linspace(0, 10, rings + 1)[:-1]
    ring = [np.column_stack([(10 - h) * np.cos(a), (10 - h) * np.sin(a), np.full(24, h)]) for h in z]
    if top < 10:
        ring.append(np.column_stack([(10 - top) * np.cos(a), (10 - top) * np.sin(a), np.full(24, top)]))
    v = np.vstack(ring + [[[0.0, 0.0, top]]])
    f = []
    for r in range(len(ring) - 1):
        for i in range(24):
            p, q = r * 24 + i, r * 24 + (i + 1) % 24
            f += [[p, q, q + 24], [p, q + 24, p + 24]]
    centre, last = len(v) - 1, (len(ring) - 1) * 24
    f += [[last + i, last + (i + 1) % 24, centre] for i in range(24)]
    return v, np.array(f)


def test_a_facet_corner_goes_onto_a_tip_the_facets_cut_off() -> None:
    from flatten_cli.meshes.simplify import snap_to_tips

    mesh = clean_mesh(*_cone(10.0, 40))  # the input: a sharp cone
    v, f = _cone(9.5, 4)  # facets that cut its point off 0.5 below the apex
    moved = snap_to_tips(v, f, mesh, 0.1)
    assert np.allclose(moved[-1], [0, 0, 10]) and np.array_equal(moved[:-1], v[:-1])
    assert TriangleSearch(moved[f]).distances(mesh.vertices).max() < 0.45 * TriangleSearch(v[f]).distances(
        mesh.vertices).max()
    fixed = np.zeros(len(v), dtype=bool)
    fixed[-1] = True
    assert np.array_equal(snap_to_tips(v, f, mesh, 0.1, fixed)[-1], v[-1])  # a corner put on a tip stays there


def test_faces_flipped_at_random_are_turned_back():
    """An export with faces flipped at random meets along no edge where the flips are; cleaning turns
    them back, each part to the orientation most of its faces had (so no piece is mirrored)."""
    import pyvista as pv

    sphere = pv.Sphere(radius=20.0, theta_resolution=24, phi_resolution=16).triangulate()
    faces = np.asarray(sphere.faces).reshape(-1, 4)[:, 1:].astype(np.int64)
    upset = faces.copy()
    flipped = np.random.default_rng(5).random(len(faces)) < 0.3
    upset[flipped] = upset[flipped][:, ::-1]
    assert (edge_table(upset)[2] < 0).sum() > 100
    turned = orient_consistently(upset)
    assert (edge_table(turned)[2] < 0).sum() == 0
    # the same cyclic order as the original faces: back to the majority's (outward) orientation
    assert all(tuple(np.roll(t, -int(np.argmin(t)))) == tuple(np.roll(o, -int(np.argmin(o))))
               for t, o in zip(turned.tolist(), faces.tolist(), strict=True))
    assert (orient_consistently(faces) == faces).all()


def test_a_needle_at_the_end_of_a_piece_goes_to_its_neighbour(monkeypatch) -> None:
    """A piece ending in a facet with a 3-degree tip along another piece's edge: left there, the tip runs
    thinner than a seam's reach along that edge for many reaches (a seam check counts it on both of its
    sides). The neighbour takes it, laid flat beside its edge; without the needle rule it stays."""
    from flatten_cli.meshes import unfold

    v = np.array([[0, 0, 0], [10, 0, 0], [10, 9.5, 0], [10, 10, 0], [0, 10, 0], [20, 10, 0], [0, 20, 0],
                  [20, 20, 0]], float)
    a, b, p, q, d, r, d_far, r_far = range(8)
    faces = np.array([[a, b, p], [a, p, q], [a, q, d], [p, r, q],  # the first piece, its last facet the needle
                      [d, q, d_far], [q, r, r_far], [q, r_far, d_far]])  # beyond y = 10: the second
    _, _, neighbours = edge_table(faces)
    blocked = np.zeros_like(neighbours, dtype=bool)
    guide = v[faces][:, :, 0] + np.where(np.arange(len(faces)) >= 4, 100.0, 0.0)[:, None]  # two bands
    needle = 3

    def owners() -> tuple[dict[int, int], list]:
        pieces = unfold.grow_pieces(v, faces, neighbours, blocked, guide, band=15.0, apart=0.055)
        return {int(g): k for k, piece in enumerate(pieces) for g in piece.faces}, pieces

    owner, pieces = owners()
    assert owner[needle] == owner[5] and owner[0] != owner[5]
    second = pieces[owner[5]]
    flat, solid = second.flat[second.triangles], v[second.vertices][second.triangles]
    assert np.allclose(np.linalg.norm(np.roll(flat, -1, axis=1) - flat, axis=2),
                       np.linalg.norm(np.roll(solid, -1, axis=1) - solid, axis=2))
    monkeypatch.setattr(unfold, "NEEDLE_DEGREES", 0.0)
    owner, _ = owners()
    assert owner[needle] == owner[0]


def test_an_inner_corner_hugging_a_shared_rim_goes_onto_it() -> None:
    """A STEP face's facets with a long rim edge (0, 0, 0) - (100, 0, 0) and an inner corner 0.5 off it,
    60 along: moved onto the rim within the reach (the needle between them dropped, no facet turned
    over); farther off than the reach it stays."""
    from flatten_cli.meshes.divide import corners_onto_rim

    v = np.array([[0, 0, 0], [100, 0, 0], [60, 0.5, -0.2], [100, 20, 0], [0, 20, 0]], dtype=float)
    f = np.array([[0, 1, 2], [1, 3, 2], [2, 3, 4], [0, 2, 4]])
    moved, kept = corners_onto_rim(v, f, 1.0)
    assert np.allclose(moved[2], [60, 0, 0]) and len(kept) == 3
    p = moved[kept]
    normals = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    assert (normals[:, 2] > 0).all()  # every facet still faces up
    assert corners_onto_rim(v, f, 0.3) == (v, f) or corners_onto_rim(v, f, 0.3)[1] is f


def test_a_facet_of_no_area_along_a_cad_parts_edge_leaves_no_flap(tmp_path: Path, monkeypatch) -> None:
    """A CAD export's side face has a corner on the top face's edge, closed by a facet of no area
    (three corners in a row along that edge). Left in the side's piece, it would fold back over
    the piece's own outline (a flap the shared checker calls not simple); it is flipped with the top
    face's facet even where nothing of the mesh can be simplified (here: no collapse is allowed)."""
    import flatten_cli.meshes.simplify as simplify

    monkeypatch.setattr(simplify, "_collapse", lambda v, f, *args, **kwargs: (v, f))
    v, f = _box_mesh((0.0, 0.0, 0.0), (100.0, 60.0, 40.0))
    v = np.vstack([v, [50.0, 0.0, 40.0 - 3e-6]])  # 8: on the top edge 1 -> 5 (a rounding off it)
    f = np.vstack([f[f.tolist().index([0, 5, 1]) != np.arange(len(f))], [[0, 5, 8], [0, 8, 1], [5, 1, 8]]])
    assert _heights(v, f).min() < 1e-5
    kept = simplify_within(clean_mesh(v, f), 0.5)
    assert len(kept.faces) == len(f) and _heights(kept.vertices, kept.faces).min() > 1.0
    path = tmp_path / "box.ply"
    import pyvista as pv

    pv.PolyData(v, np.hstack([np.full((len(f), 1), 3), f]).ravel()).save(path)
    result = flatten_file(path, tmp_path / "out", Options(tolerance=0.5, division=Division.facets))
    _pieces_keep_their_shape(result.pattern, 0.5)
    areas = sorted(p.stats.area_flat for p in result.pattern.pieces)
    assert areas == pytest.approx([2400.0, 2400.0, 4000.0, 4000.0, 6000.0, 6000.0], abs=1e-3)
    assert_check_passes(tmp_path / "out", path, 0.5, shared=True)
