"""Elastic pieces (--max-strain): the strain of known maps, piece counts against the strain, seams
of equal flat length, caps of scanned sections, and the acceptance check in its strain mode."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from flatten_cli.cli import app
from flatten_cli.elastic.bands import grid_bands
from flatten_cli.elastic.flattening import set_seam_lengths
from flatten_cli.elastic.strain import StrainMeter, grain_strain, triangle_strain

from .checking import assert_check_passes
from .surfaces import cylinder, sphere

runner = CliRunner()


def _grid_faces(nv: int, nu: int) -> np.ndarray:
    idx = np.arange(nv * nu).reshape(nv, nu)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel()
    return np.concatenate([np.stack([a, b, d], 1), np.stack([a, d, c], 1)])


def test_an_exact_unrolling_has_no_strain():
    radius, height = 50.0, 200.0
    pts = cylinder(radius, height, nu=61, nv=11)
    t = np.linspace(0, 2 * np.pi, 61)
    z = np.linspace(0, height, 11)
    tt, zz = np.meshgrid(t, z)
    # the chord, not the arc, is the exact flat length of a facet's edge
    chord = 2 * radius * np.sin(np.pi / 60) * np.arange(61)
    flat = np.stack([np.broadcast_to(chord, tt.shape), zz], axis=-1).reshape(-1, 2)
    faces = _grid_faces(11, 61)
    v = pts.reshape(-1, 3)
    assert triangle_strain(v[faces], flat[faces]).max() < 1e-9
    assert StrainMeter(v, faces).worst(flat) < 1e-9


def test_a_conformally_flattened_cap_strains_as_the_closed_form():
    """Stereographic projection from the far pole: the plane is cos^2(theta / 2) times the sphere's
    length at polar angle theta, so the strain at the rim of a cap of angular radius a is sin^2(a / 2)."""
    radius, a = 100.0, np.radians(40.0)
    theta = np.linspace(np.radians(0.5), a, 120)
    phi = np.linspace(0, 2 * np.pi, 241)
    tt, pp = np.meshgrid(theta, phi, indexing="ij")
    pts = radius * np.stack([np.sin(tt) * np.cos(pp), np.sin(tt) * np.sin(pp), np.cos(tt)], axis=-1)
    r = 2 * radius * np.tan(tt / 2)
    flat = np.stack([r * np.cos(pp), r * np.sin(pp)], axis=-1).reshape(-1, 2)
    faces = _grid_faces(*tt.shape)[:, [0, 2, 1]]  # counter-clockwise in the plane: theta runs outward
    v = pts.reshape(-1, 3)
    strain = triangle_strain(v[faces], flat[faces])
    assert strain.max() == pytest.approx(np.sin(a / 2) ** 2, rel=1e-2)
    assert StrainMeter(v, faces).worst(flat) == pytest.approx(strain.max(), rel=1e-9)


def test_strain_along_the_grain():
    """A flat square stretched by 2 % along x: the material is 2 % short along x, 0 across."""
    t3 = np.array([[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]])
    t2 = np.array([[[0.0, 0.0], [1.0 / 1.02, 0.0], [0.0, 1.0]]])
    along, across = grain_strain(t3, t2, np.array([1.0, 0.0, 0.0]))
    assert along[0] == pytest.approx(0.02) and abs(across[0]) < 1e-12


def test_set_seam_lengths_sets_both_seams():
    """A flat annular sector's two arcs at new lengths, by one conformal map."""
    r = np.linspace(100.0, 140.0, 9)
    ang = np.linspace(0.0, 1.5, 31)
    rr, aa = np.meshgrid(r, ang, indexing="ij")
    flat = np.stack([rr * np.cos(aa), rr * np.sin(aa)], axis=-1).reshape(-1, 2)
    inner, outer = np.arange(31), 8 * 31 + np.arange(31)

    def length(f: np.ndarray, ids: np.ndarray) -> float:
        return float(np.linalg.norm(np.diff(f[ids], axis=0), axis=1).sum())

    want = (length(flat, inner) * 1.01, length(flat, outer) * 0.99)
    out = set_seam_lengths(flat, [(inner, want[0]), (outer, want[1])])
    assert length(out, inner) == pytest.approx(want[0], rel=1e-9)
    assert length(out, outer) == pytest.approx(want[1], rel=1e-9)


def test_piece_count_falls_as_the_strain_grows():
    pts, _, _ = sphere(100.0, nu=61, nv=31)  # (the same counts as on 91 x 46, in half the time)
    counts = []
    for strain in (0.01, 0.03, 0.05):
        bands = grid_bands(pts, True, False, strain, 1.0)
        assert max(b.strain for b in bands.bands) <= strain
        counts.append(len(bands.bands))
    assert counts[0] > counts[1] >= counts[2], counts
    assert counts[1] <= 7  # a 3 % stretch: bands about 40 degrees wide


@pytest.fixture(scope="module")
def sphere_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    tmp = tmp_path_factory.mktemp("elastic")
    pts, lon, lat = sphere(100.0, nu=91, nv=46)
    path = tmp / "ball.npz"
    np.savez(path, points=pts, u=lon, v=lat, units="mm")
    result = runner.invoke(app, ["run", str(path), "-o", str(tmp / "out"), "-t", "1", "--max-strain", "0.03",
                                 "--seam-allowance", "5"])
    assert result.exit_code == 0, result.output
    return path, tmp / "out" / "ball"


def test_a_sphere_at_3_percent_passes_the_check_in_strain_mode(sphere_run: tuple[Path, Path]):
    path, folder = sphere_run
    assert_check_passes(folder, surface=path, tolerance=1.0, max_strain=0.03)
    report = json.loads((folder / "ball.report.json").read_text())
    summary = report["summary"]
    assert summary["stripe_count"] <= 7 and summary["within_tolerance"]
    assert summary["max_strain"] <= 0.03 and summary["strain_limit"] == 0.03
    for entry in report["stripes"]:
        assert {"max", "p95", "area_change"} <= set(entry["strain"])
        assert entry["strain_p95"] <= entry["max_strain"] <= 0.03
    # the flat area is the 3D area over the job (each piece within its own strain)
    assert summary["area_flat"] == pytest.approx(summary["area_3d"], rel=1e-9)


def test_seams_between_elastic_pieces_sew(sphere_run: tuple[Path, Path]):
    """Both sides of a seam between two bands have the same flat length (no ease), and notches
    sit at the same 3D points on both sides."""
    _, folder = sphere_run
    summary = json.loads((folder / "ball.report.json").read_text())["summary"]
    between = [s for s in summary["seams"] if s["pieces"][0] != s["pieces"][1]]
    assert len(between) == summary["stripe_count"] - 1
    for seam in between:
        assert abs(seam["ease"]) <= 1e-6, seam
        assert seam["lengths"][0] == pytest.approx(seam["lengths"][1], rel=1e-6)
    assert summary["seams_match"] and summary["worst_ease"] <= summary["max_ease"] == 0.005
    assert summary["notches"] > 0


def test_a_developable_surface_is_one_piece_without_strain(tmp_path: Path):
    path = tmp_path / "can.npz"
    np.savez(path, points=cylinder(50.0, 200.0, nu=121, nv=11), units="mm")
    result = runner.invoke(app, ["run", str(path), "-o", str(tmp_path / "out"), "-t", "0.5", "--max-strain", "0.02"])
    assert result.exit_code == 0, result.output
    summary = json.loads((tmp_path / "out" / "can" / "can.report.json").read_text())["summary"]
    assert summary["stripe_count"] == 1 and summary["max_strain"] < 1e-3
    assert_check_passes(tmp_path / "out" / "can", surface=path, tolerance=0.5, max_strain=0.02)


def _egg(z: np.ndarray, t: np.ndarray) -> np.ndarray:
    """(len(z), len(t), 3) points of an egg-like body between two planar ends."""
    zz, tt = np.meshgrid(z, t, indexing="ij")
    r = 40.0 * np.sqrt(1.0 - (zz / 100.0) ** 2) * (1.0 + 0.15 * np.cos(tt))
    return np.stack([r * np.cos(tt), 0.7 * r * np.sin(tt), zz], axis=-1)


def _body_sections(path: Path, truth: Path, noise: float = 0.05) -> None:
    """The egg as 16 noisy planar sections (its end sections planar: caps), and its true surface
    (the side and both ends) as a mesh for the shared checker, which reads no sections."""
    import pyvista as pv

    rng = np.random.default_rng(3)
    pts = _egg(np.linspace(-80.0, 80.0, 16), np.linspace(0, 2 * np.pi, 96, endpoint=False))
    pts[..., :2] += rng.normal(0.0, noise, pts[..., :2].shape)
    rows = [f"{k},{x:.4f},{y:.4f},{z:.4f}" for k, ring in enumerate(pts) for x, y, z in ring]
    path.write_text("section,x,y,z\n" + "\n".join(rows) + "\n")
    side = _egg(np.linspace(-80.0, 80.0, 321), np.linspace(0, 2 * np.pi, 641))
    nv, nu, _ = side.shape
    idx = np.arange(nv * nu).reshape(nv, nu)
    faces = [np.stack([idx[:-1, :-1], idx[:-1, 1:], idx[1:, 1:]], -1).reshape(-1, 3),
             np.stack([idx[:-1, :-1], idx[1:, 1:], idx[1:, :-1]], -1).reshape(-1, 3)]
    points = [side.reshape(-1, 3)]
    for row in (0, nv - 1):  # the planar ends: fans from their centres
        centre = len(np.vstack(points))
        points.append(side[row].mean(axis=0)[None])
        ring = idx[row]
        faces.append(np.column_stack([np.full(nu - 1, centre), ring[:-1], ring[1:]]))
    tri = np.vstack(faces)
    pv.PolyData(np.vstack(points), np.hstack([np.full((len(tri), 1), 3), tri]).ravel()).save(truth)


def test_scanned_sections_take_fewer_pieces_than_exact_stripes(tmp_path: Path):
    path, truth = tmp_path / "egg.csv", tmp_path / "egg_truth.vtp"
    _body_sections(path, truth)
    counts = {}
    for strain in ("0", "0.03"):
        out = tmp_path / f"out{strain}"
        result = runner.invoke(app, ["run", str(path), "-o", str(out), "-t", "0.5", "--max-strain", strain])
        assert result.exit_code == 0, result.output
        report = json.loads((out / "egg" / "egg.report.json").read_text())
        counts[strain] = report["summary"]["stripe_count"]
    assert counts["0.03"] < counts["0"], counts
    ids = [e["id"] for e in report["stripes"]]
    assert "C1" in ids and "C2" in ids  # the planar end caps, exact
    caps = [e for e in report["stripes"] if e["id"].startswith("C")]
    assert all(e["max_strain"] < 0.03 for e in caps)
    assert report["summary"]["seams_match"]
    assert_check_passes(tmp_path / "out0.03" / "egg", surface=path, tolerance=0.5, max_strain=0.03,
                        shared_surface=truth)


def test_max_strain_does_not_mix_with_another_method(tmp_path: Path):
    pts, lon, lat = sphere(100.0, nu=61, nv=31)
    path = tmp_path / "ball.npz"
    np.savez(path, points=pts, u=lon, v=lat)
    result = runner.invoke(app, ["run", str(path), "-o", str(tmp_path / "out"), "--max-strain", "0.03",
                                 "--method", "gaussian"])
    assert result.exit_code == 3 and "--max-strain" in result.output
    assert not (tmp_path / "out" / "ball").exists()


def test_a_mesh_takes_fewer_elastic_pieces_with_seams_within_the_ease(tmp_path: Path):
    """The sample pebble scan: its exact facet pieces merged within 3 %, every seam's two flat
    lengths within --max-ease, and both checkers in strain mode."""
    sample = Path(__file__).resolve().parents[1] / "sample_surfaces" / "pebble.ply"
    out = tmp_path / "out"
    result = runner.invoke(app, ["run", str(sample), "-o", str(out), "-t", "0.5", "--max-strain", "0.03",
                                 "--division", "facets"])
    assert result.exit_code == 0, result.output
    report = json.loads((out / "pebble" / "pebble.report.json").read_text())
    summary, division = report["summary"], report["surface"]["division"]
    assert division["method"].startswith("facets") and summary["stripe_count"] < division["exact_pieces"]
    assert summary["max_strain"] <= 0.03 and summary["seams_match"]
    assert all(abs(s["ease"]) <= 0.005 for s in summary["seams"])
    assert_check_passes(out / "pebble", surface=sample, tolerance=0.5, max_strain=0.03)


def test_a_ball_mesh_takes_bands_of_its_sections(tmp_path: Path):
    """A sphere given as a mesh: one smooth run of sections, so elastic bands of them (its poles
    closed by the end bands), as few as on the grid."""
    import pyvista as pv

    path = tmp_path / "ball.ply"
    pv.Sphere(radius=100, theta_resolution=120, phi_resolution=60).triangulate().save(path)
    out = tmp_path / "out"
    result = runner.invoke(app, ["run", str(path), "-o", str(out), "-t", "1", "--max-strain", "0.03"])
    assert result.exit_code == 0, result.output
    report = json.loads((out / "ball" / "ball.report.json").read_text())
    assert report["surface"]["division"]["method"] == "sections, elastic bands"
    assert report["summary"]["stripe_count"] <= 7 and report["summary"]["seams_match"]
    assert_check_passes(out / "ball", surface=path, tolerance=1.0, max_strain=0.03)
