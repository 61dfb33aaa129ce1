"""STEP parts read by OpenCASCADE (cadquery-ocp): the faces by type in mm, seams shared between
neighbouring faces, planes, cylinders and cones unrolled exactly as one piece each, a run that
passes `flatten check`, and corrupt files that fail in one line. The part is built by OCP itself
(tests/step_models.py, 19 faces)."""

from __future__ import annotations

import json
import subprocess
import sys
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("OCP")

from typer.testing import CliRunner  # noqa: E402

from flatten_cli.cli import app  # noqa: E402
from flatten_cli.options import Options  # noqa: E402
from flatten_cli.readers import read_input  # noqa: E402
from flatten_cli.readers.step_files import boundary_loops  # noqa: E402

from .step_models import boss_plate, bracket, filleted_box, write_step  # noqa: E402

runner = CliRunner()

BOSS_FACES = {"Plane": 8, "Cylinder": 8, "Torus": 1, "Cone": 1, "BSpline surface": 1}


@pytest.fixture(scope="module")
def boss(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_step(boss_plate(), tmp_path_factory.mktemp("step") / "boss.step")


@pytest.fixture(scope="module")
def boss_data(boss: Path):
    return read_input(boss)


def test_faces_by_type_in_millimetres(boss: Path, boss_data, tmp_path: Path) -> None:
    assert boss_data.kind == "step" and boss_data.units == "mm"
    assert Counter(f.kind for f in boss_data.faces) == BOSS_FACES
    pts = boss_data.points.reshape(-1, 3)
    np.testing.assert_allclose(pts.min(axis=0), [0, 0, -7], atol=1e-5)
    np.testing.assert_allclose(pts.max(axis=0), [60, 40, 14], atol=1e-5)
    # the same part written in metres reads the same, in mm
    metres = read_input(write_step(boss_plate(), tmp_path / "boss_m.step", unit="M"))
    np.testing.assert_allclose(metres.points.reshape(-1, 3).max(axis=0), [60, 40, 14], atol=1e-5)
    # a cylinder's mesh lies on it: its points are at its radius from its axis
    for face in boss_data.faces:
        if face.kind == "Cylinder":
            rel = face.mesh_vertices - face.params["origin"]
            radial = rel - np.outer(rel @ face.params["z"], face.params["z"])
            np.testing.assert_allclose(np.linalg.norm(radial, axis=1), face.params["radius"], rtol=1e-9)


def test_neighbouring_faces_share_their_seam_points(boss_data) -> None:
    """BRepMesh discretises every edge once: each boundary point of a face's mesh is a boundary
    point of the face across that edge too (or of its own other side, on a periodic face's seam)."""
    from scipy.spatial import cKDTree

    points = np.vstack([f.mesh_vertices[np.concatenate(boundary_loops(f.mesh_triangles))]
                        for f in boss_data.faces])
    twins = cKDTree(points).query(points, k=2)[0][:, 1]
    assert twins.max() < 1e-9


def test_planes_cylinders_and_cones_are_exact_pieces(boss_data) -> None:
    from flatten_cli.meshes.step_faces import step_parts

    parts, division = step_parts(boss_data, Options(tolerance=0.5))
    by_face = {f["face"]: f for f in division["faces"]}
    for face in boss_data.faces:
        info = by_face[face.tag]
        holes = len(boundary_loops(face.mesh_triangles)) - 1
        if face.kind in ("Cylinder", "Cone") or (face.kind == "Plane" and holes == 0):
            assert info["as"] == "exact" and info["pieces"] == 1, info
        elif face.kind == "Plane":  # cut across its holes into pieces without holes
            assert info["as"] == "exact" and 2 <= info["pieces"] <= holes + 1, info
    for part in parts:
        for end, _, build in part.caps:
            cap = build(None, end)
            tri = cap.points[cap.triangles]
            flat = cap.flat[cap.triangles]
            l3 = np.linalg.norm(tri - np.roll(tri, 1, axis=1), axis=2)
            l2 = np.linalg.norm(flat - np.roll(flat, 1, axis=1), axis=2)
            assert np.abs(l3 - l2).max() <= 1e-9 * l3.max()  # an exact isometry
            if part.info["type"] == "Plane":
                assert cap.max_deviation == 0.0


@pytest.mark.parametrize("tolerance", ["0.5%", "0.5"])
def test_a_run_passes_flatten_check(boss: Path, tmp_path: Path, tolerance: str) -> None:
    """`flatten check` against the STEP file itself, its outlines within a twentieth of the tolerance
    of each other included: the knob's facets keep their rim's points (the plane around them has the
    same ones: before, their coarser rim met it in only some points, 6 pairs failed the shared
    checker's mating edges), and where the cone meets the plane below it each side has the other's
    points (before: 20.42 on the plane, 20.62 on the cone). At the default 0.5 mm a plane is cut
    0.11 mm from a vertex of its hole's polygon: the hole's cylinder takes that point too (before:
    8.59 on the plane, 8.37 on the cylinder)."""
    from flatten_cli.check import check_run

    out = tmp_path / "out"
    run = subprocess.run([sys.executable, "-m", "flatten_cli", "run", str(boss), "-o", str(out), "-t", tolerance,
                          "--quiet"], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    report = json.loads((out / "boss" / "boss.report.json").read_text())
    assert report["summary"]["within_tolerance"] is True
    assert Counter(f["as"] for f in report["surface"]["division"]["faces"]) == {"exact": 18, "facets": 1}
    findings = check_run(out / "boss", surface=boss, tolerance=report["tolerance"])
    assert not any(f.failed for f in findings), "\n".join(f.line for f in findings)
    assert any(f.check == "near-seams" and not f.failed for f in findings)
    assert len([f for f in findings if f.check == "deviation" and not f.failed]) == 2


def test_faces_narrower_than_the_tolerance_fall_back_to_the_facets_of_the_triangulation(tmp_path: Path) -> None:
    """A box whose edges are filleted 0.05 mm, at 1 % of its diagonal (0.54 mm): flattened face by face,
    the fillets and corner blends make pieces of no area (the shared checker failed their DXF outlines
    and seams); the part's own triangulation divided by facets passes every check, in a few pieces
    that bend over the fillets within the tolerance."""
    from .checking import assert_check_passes

    step = write_step(filleted_box(0.05), tmp_path / "box.step")
    out = tmp_path / "out"
    result = runner.invoke(app, ["run", str(step), "-o", str(out), "-t", "1%", "--quiet"])
    assert result.exit_code == 0, result.output
    report = json.loads((out / "box" / "box.report.json").read_text())
    division = report["surface"]["division"]
    assert division["method"] == "facets of the part's triangulation"
    assert division["why"].startswith("the faces one by one: ")
    assert report["surface"]["kind"] == "step" and report["surface"]["faces"] == 26
    assert report["summary"]["within_tolerance"] and report["summary"]["stripe_count"] <= 12
    assert_check_passes(out / "box", step, report["tolerance"])


def test_faces_whose_seams_part_at_corners_stay_one_piece_each(tmp_path: Path) -> None:
    """The bracket at 1 % of its diagonal: three pairs of its faces' pieces measured a seam up to
    0.056 unevenly (under a seam's reach, 0.075), where two faces' edges part at a corner and one
    of them runs in long edges; the whole part fell back to its triangulation's facets. Those edges
    cut short, the planes and cylinders stay exact pieces, and the shared checks pass."""
    from .checking import assert_check_passes

    step = write_step(bracket(), tmp_path / "bracket.step")
    out = tmp_path / "out"
    result = runner.invoke(app, ["run", str(step), "-o", str(out), "-t", "1%", "--quiet"])
    assert result.exit_code == 0, result.output
    report = json.loads((out / "bracket" / "bracket.report.json").read_text())
    division = report["surface"]["division"]
    assert "method" not in division, division.get("why")  # (the facets' division names its method)
    assert Counter(f["as"] for f in division["faces"]) == {"exact": 30, "facets": 1}  # (its one B-spline face)
    assert report["summary"]["seams_match"] is True
    assert_check_passes(out / "bracket", step, report["tolerance"])


def test_corrupt_step_exits_3_in_one_line(boss: Path, tmp_path: Path) -> None:
    good = boss.read_bytes()
    cases = {"garbled.step": good[:3000] + b"\n#99999 = GARBAGE(((;\nENDSEC;\nEND-ISO-10303-21;\n",
             "nodata.step": b"ISO-10303-21;\nHEADER;\nENDSEC;\nDATA;\nnot step\nENDSEC;\nEND-ISO-10303-21;\n"}
    for name, data in cases.items():
        path = tmp_path / name
        path.write_bytes(data)
        result = runner.invoke(app, ["info", str(path)])
        assert result.exit_code == 3, result.output
        lines = [line for line in result.stderr.splitlines() if line.strip()]
        assert len(lines) == 1 and str(path) in lines[0] and "Traceback" not in result.output, result.stderr


def test_help_does_not_import_opencascade() -> None:
    code = "import sys, flatten_cli.cli; assert 'OCP' not in sys.modules and 'gmsh' not in sys.modules"
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0
