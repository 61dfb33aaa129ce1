"""Level sets of a harmonic field as directrices (flatten_cli/meshes/fields.py): the field's closed
forms (a sleeve's field is its height, a sphere's loops are circles of latitude), its topology
(one loop at every level), the shapes it refuses (handles, dead-end branches), and whole runs
checked against the input."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from flatten_cli.meshes.clean import clean_mesh
from flatten_cli.meshes.fields import STILL_SHARE, body_ends, field_surfaces, harmonic_field, still_share
from flatten_cli.options import Division, Options
from flatten_cli.pipeline import flatten_file

from .checking import assert_check_passes


def _mesh(poly) -> tuple[np.ndarray, np.ndarray]:
    poly = poly.triangulate().clean()
    m = clean_mesh(np.asarray(poly.points, float), np.asarray(poly.faces).reshape(-1, 4)[:, 1:])
    return m.vertices, m.faces


def _sleeve(radius: float = 30.0, height: float = 80.0):
    import pyvista as pv

    return pv.Cylinder(radius=radius, height=height, direction=(0, 0, 1), resolution=96, capping=False
                       ).triangulate().subdivide(2)


def _sphere(radius: float = 50.0):
    import pyvista as pv

    return pv.Sphere(radius=radius, theta_resolution=160, phi_resolution=80)


def _capsule_arc(path: Path, with_branch: bool = False) -> Path:
    """Marching cubes of a tube of radius 12 bent round a half circle of radius 60, round ends; with a
    branch: a second tube standing out of its middle (a leg)."""
    import pyvista as pv

    n = 96
    axis = np.linspace(-90, 90, n)
    x, y, z = np.meshgrid(axis, np.linspace(-30, 90, n), np.linspace(-30, 30, n // 2), indexing="ij")
    p = np.stack([x, y, z], axis=-1)
    t = np.linspace(0, np.pi, 400)
    spine = np.column_stack([60 * np.cos(t), 60 * np.sin(t), np.zeros_like(t)])
    flat = p.reshape(-1, 3)
    from scipy.spatial import cKDTree

    d = cKDTree(spine).query(flat)[0] - 12.0
    if with_branch:
        leg = np.column_stack([np.zeros(100), np.linspace(60, 0, 100) - 0.0, np.zeros(100)])
        leg[:, 1] = np.linspace(60, 10, 100)
        d = np.minimum(d, cKDTree(leg).query(flat)[0] - 8.0)
    grid = pv.ImageData(dimensions=x.shape, spacing=(axis[1] - axis[0], 120 / (n - 1), 60 / (n // 2 - 1)),
                        origin=(-90, -30, -30))
    grid.point_data["d"] = d.reshape(x.shape).ravel(order="F")
    surface = grid.contour([0.0], scalars="d").triangulate().clean()
    surface.save(path)
    return path


def _area(v: np.ndarray, f: np.ndarray) -> float:
    p = v[f]
    return float(0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1).sum())


def _loops_at(surface, level: float) -> int:
    return len([s for s in surface.slicer.sections(level) if s.component == surface.track.component])


def test_a_sleeves_field_is_its_height():
    v, f = _mesh(_sleeve())
    ends = body_ends(v, f)
    assert ends is not None and ends.shape == "sleeve"
    field = harmonic_field(v, f, ends.low, ends.high)
    height = (v[:, 2] - v[:, 2].min()) / np.ptp(v[:, 2])
    if field[ends.low[0]] == 1.0:  # whichever rim is low
        height = 1.0 - height
    assert np.abs(field - height).max() < 1e-6


def test_a_spheres_loops_are_circles_of_latitude():
    v, f = _mesh(_sphere())
    ends = body_ends(v, f)
    assert ends is not None and ends.shape == "sphere"
    poles = v[ends.low[0]], v[ends.high[0]]
    assert np.linalg.norm(poles[0] - poles[1]) > 99.0  # the longest shortest path joins antipodes
    (surface, _, _), = field_surfaces(v, f, 2.0, 0.0)
    axis = (poles[1] - poles[0]) / np.linalg.norm(poles[1] - poles[0])
    lo, hi = surface.v_range
    for level in np.linspace(lo, hi, 13)[1:-1]:
        assert _loops_at(surface, level) == 1
        loop = surface.curve(float(level))
        heights = loop @ axis
        assert np.ptp(heights) < 0.02 * 50  # a circle of latitude: one height along the axis


def test_handles_and_more_rims_get_no_field():
    import pyvista as pv

    torus = pv.ParametricTorus(ringradius=50, crosssectionradius=15, u_res=80, v_res=40)
    assert body_ends(*_mesh(torus)) is None
    plate = pv.Plane(i_resolution=20, j_resolution=20).triangulate()
    holes = plate.extract_cells(np.flatnonzero(~np.isin(np.arange(plate.n_cells), [42, 43, 300, 301])))
    assert body_ends(*_mesh(holes.extract_surface(algorithm=None))) is None  # three rims


def test_dead_end_branches_hold_the_field_still(tmp_path):
    import pyvista as pv

    plain = pv.read(_capsule_arc(tmp_path / "arc.ply"))
    branched = pv.read(_capsule_arc(tmp_path / "leg.ply", with_branch=True))
    shares = []
    for poly in (plain, branched):
        v, f = _mesh(poly)
        ends = body_ends(v, f)
        assert ends is not None and ends.shape == "sphere"
        shares.append(still_share(v, f, harmonic_field(v, f, ends.low, ends.high)))
    assert shares[0] < 0.001 < STILL_SHARE < shares[1]


def test_a_bent_tube_is_striped_along_its_bend(tmp_path):
    path = _capsule_arc(tmp_path / "arc.ply")
    out = tmp_path / "out"
    result = flatten_file(path, out, Options(tolerance=0.5, division=Division.field))
    division = result.pattern.report["surface"]["division"]
    assert division["method"] == "level sets of a harmonic field"
    facets = flatten_file(path, None, Options(tolerance=0.5, division=Division.facets))
    assert len(result.pattern.pieces) <= 1.5 * len(facets.pattern.pieces)

    def cut_length(pattern) -> float:
        return sum(float(np.linalg.norm(np.diff(p.flat[np.append(p.outline, p.outline[0])], axis=0), axis=1).sum())
                   for p in pattern.pieces)

    # bands along the bend, not facets' zigzag outlines: measured 3543 mm of outline against 8033 mm (with 8 %
    # of the tolerance in reserve; 15 % now)
    assert cut_length(result.pattern) < 0.6 * cut_length(facets.pattern)
    summary = result.pattern.report["summary"]
    assert summary["within_tolerance"] and not summary.get("not_covered")
    assert_check_passes(out, surface=path, tolerance=0.5)


def test_a_sphere_mesh_needs_the_bands_of_the_sphere_grid(tmp_path):
    """Circles of latitude, so as many bands as the same sphere given as a grid needs."""
    path = tmp_path / "ball.ply"
    _sphere().save(path)
    field = flatten_file(path, None, Options(tolerance=0.25, division=Division.field))
    assert field.pattern.report["summary"]["within_tolerance"]
    # a band of polar angle w between two circles of latitude stands R (1 - cos(w / 2)) ~ R w^2 / 8 off
    # the sphere at its middle, so pi / sqrt(8 t / R) bands from pole to pole
    expected = np.pi / np.sqrt(8 * 0.25 / 50)
    count = len(field.pattern.report["stripes"])
    assert expected - 1 <= count <= 1.15 * expected + 1


def test_field_division_refuses_a_handle_with_one_line(tmp_path):
    import pyvista as pv
    from typer.testing import CliRunner

    from flatten_cli.cli import app

    path = tmp_path / "ring.stl"
    pv.ParametricTorus(ringradius=50, crosssectionradius=15, u_res=80, v_res=40).triangulate().save(path)
    run = CliRunner().invoke(app, ["run", str(path), "-o", str(tmp_path / "o"), "-t", "1%",
                                   "--division", "field"])
    assert run.exit_code == 3
    assert "ring.stl" in run.output and "no sphere, disk or sleeve" in run.output
    assert not (tmp_path / "o" / "ring").exists()


# -- bodies with branches (branches.py) -----------------------------------------------------------


def test_a_level_cut_splits_every_crossing_triangle_and_keeps_the_area():
    from flatten_cli.meshes.branches import split_along_level

    v, f = _mesh(_sphere())
    g = v[:, 2].copy()
    v2, f2, g2 = split_along_level(v, f, g, 7.3)
    side = g2[f2] - 7.3
    assert not ((side.min(axis=1) < -1e-12) & (side.max(axis=1) > 1e-12)).any()  # nothing crosses the level

    assert abs(_area(v2, f2) - _area(v, f)) < 1e-9 * _area(v, f)
    new = np.arange(len(v), len(v2))
    assert np.allclose(v2[new, 2], 7.3)


def test_cutting_along_a_loop_of_edges_parts_the_mesh():
    from flatten_cli.meshes.branches import _level_edges, cut_along_edges, split_along_level
    from flatten_cli.meshes.slicing import mesh_components

    v, f = _mesh(_sphere())
    v2, f2, g2 = split_along_level(v, f, v[:, 2].copy(), 7.3)
    loop = _level_edges(f2, g2, 7.3, int(np.flatnonzero(g2 == 7.3)[0]))
    v3, f3 = cut_along_edges(v2, f2, loop)
    assert mesh_components(len(v3), f3)[0] == 2
    assert len(v3) - len(v2) == len(loop)  # a closed loop of k edges: k vertices doubled


def _tripod(path: Path) -> Path:
    """Marching cubes of three round arms meeting in a ball: three tips, two saddles."""
    import pyvista as pv
    from scipy.spatial import cKDTree

    n = 80
    axis = np.linspace(-80, 80, n)
    x, y, z = np.meshgrid(axis, axis, np.linspace(-30, 30, 32), indexing="ij")
    flat = np.stack([x, y, z], axis=-1).reshape(-1, 3)
    d = np.linalg.norm(flat, axis=1) - 25.0
    for angle in (90.0, 210.0, 330.0):
        a = np.radians(angle)
        arm = np.outer(np.linspace(0, 65, 100), [np.cos(a), np.sin(a), 0.0])
        d = np.minimum(d, cKDTree(arm).query(flat)[0] - 10.0)
    grid = pv.ImageData(dimensions=x.shape, spacing=(axis[1] - axis[0], axis[1] - axis[0], 60 / 31),
                        origin=(-80, -80, -30))
    grid.point_data["d"] = d.reshape(x.shape).ravel(order="F")
    grid.contour([0.0], scalars="d").triangulate().clean().save(path)
    return path


def test_a_tripod_is_cut_at_its_two_saddles_into_disks_and_sleeves(tmp_path):
    import pyvista as pv

    from flatten_cli.meshes.branches import cut_at_branches
    from flatten_cli.meshes.slicing import mesh_components

    v, f = _mesh(pv.read(_tripod(tmp_path / "tripod.ply")))
    found = cut_at_branches(v, f, 0.5)
    assert found is not None
    v2, f2, regions = found
    assert regions == 5  # a Reeb tree of three tips: 2 * 3 - 1 arcs
    _, _, part = mesh_components(len(v2), f2)
    shapes = sorted(body_ends(v2, f2[part == k]).shape for k in range(regions))
    assert shapes == ["disk", "disk", "disk", "sleeve", "sleeve"] or shapes == ["disk"] * 4 + ["sleeve"]
    # the cut mesh is the same surface: no area lost or gained
    assert abs(_area(v2, f2) - _area(v, f)) < 1e-9 * _area(v, f)


def test_a_tripod_is_striped_region_by_region(tmp_path):
    path = _tripod(tmp_path / "tripod.ply")
    out = tmp_path / "out"
    result = flatten_file(path, out, Options(tolerance=1.0, division=Division.field))
    division = result.pattern.report["surface"]["division"]
    assert division["method"] == "level sets of a harmonic field, regions cut at the branches"
    assert len(division["runs"]) == 5
    summary = result.pattern.report["summary"]
    assert summary["within_tolerance"] and not summary.get("not_covered")
    # the regions' seams are found across regions: pieces have neighbours in other regions
    neighbours = {s["id"]: s.get("neighbours", []) for s in result.pattern.report["stripes"]}
    assert any(n.split("-")[0] != k.split("-")[0] for k, ns in neighbours.items() for n in ns)
    assert_check_passes(out, surface=path, tolerance=1.0)


def test_info_prints_the_fields_plan(tmp_path):
    from typer.testing import CliRunner

    from flatten_cli.cli import app

    path = _tripod(tmp_path / "tripod.ply")
    run = CliRunner().invoke(app, ["info", str(path), "-t", "1"])
    assert run.exit_code == 0, run.output
    assert "field: level sets over 5 regions, the body cut where its branches leave it" in run.output
    ball = tmp_path / "ball.ply"
    _sphere().save(ball)
    run = CliRunner().invoke(app, ["info", str(ball), "-t", "1"])
    assert "field: level sets over the whole body (sphere)" in run.output


def test_info_weighs_the_field_as_the_run_does(tmp_path, monkeypatch):
    """Not across creases longer than FIELD_CREASES diagonals (a rough 1.3M-triangle sphere's field was
    solved over its own vertices in 3 minutes and 3.6 GB only to be told it serves), and on the run's coarse
    copy of the mesh (FIELD_FACES faces)."""
    from typer.testing import CliRunner

    import flatten_cli.meshes.fields as fields
    import flatten_cli.meshes.flatten as flatten
    from flatten_cli.cli import app

    ball = tmp_path / "ball.ply"
    _sphere().save(ball)
    sizes = []
    solve = fields.harmonic_field
    monkeypatch.setattr(fields, "harmonic_field", lambda v, f, *a: sizes.append(len(f)) or solve(v, f, *a))
    monkeypatch.setattr(flatten, "FIELD_FACES", 8000)
    run = CliRunner().invoke(app, ["info", str(ball), "-t", "1"])
    assert "field: level sets over the whole body (sphere)" in run.output
    assert sizes and max(sizes) <= 8000 * 1.01
    monkeypatch.setattr(flatten, "FIELD_CREASES", 0.0)
    monkeypatch.setattr(flatten, "crease_length", lambda division: 1.0)
    run = CliRunner().invoke(app, ["info", str(ball), "-t", "1"])
    assert run.exit_code == 0, run.output
    assert "field: not used (creases" in run.output
