"""Bodies whose sections split and merge: a torus sliced across its ring is one loop at both
ends and two loops in between, so it is divided into four runs that meet at two junctions,
where the three runs share one section vertex for vertex. Checked against the ring's closed
form and by the independent acceptance checker."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from flatten_cli.distance import points_to_triangles
from flatten_cli.options import Axis, Division, Options
from flatten_cli.pipeline import flatten_file
from flatten_cli.stripes import SLIVER_FRACTION

from .checking import assert_check_passes

TOLERANCE = 0.5


@pytest.fixture(scope="module")
def torus(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, np.ndarray, object]:
    import pyvista as pv

    mesh = pv.ParametricTorus(ringradius=60, crosssectionradius=20, u_res=160, v_res=80).triangulate().clean()
    folder = tmp_path_factory.mktemp("torus")
    path = folder / "ring.ply"
    mesh.save(path, binary=True)
    result = flatten_file(path, folder / "out", Options(tolerance=TOLERANCE, axis=Axis.x, division=Division.sections))
    triangles = np.asarray(mesh.points)[np.asarray(mesh.faces).reshape(-1, 4)[:, 1:]]
    return path, triangles, result


def test_a_ring_sliced_across_is_four_runs_meeting_at_junctions(torus) -> None:
    _, _, result = torus
    runs = result.pattern.report["surface"]["division"]["runs"]
    assert [r["sections_at_level"] for r in runs] == [1, 2, 2, 1]
    assert [r["ends"] for r in runs][1:3] == [["junction", "junction"]] * 2
    lo_two, hi_two = runs[1]["levels"]
    # the two-loop runs start and stop a hair beyond the split, at the ring's inner radius, 40
    # (to the facets of the mesh), where the one-loop runs meet them
    assert abs(lo_two + 40.0) < 0.05 and abs(hi_two - 40.0) < 0.05
    assert runs[0]["levels"][1] == lo_two and runs[3]["levels"][0] == hi_two
    junctions = result.pattern.report["surface"]["division"]["junctions"]
    assert [(j["merged"], j["split"]) for j in junctions] == [("B1", ["B2", "B3"]), ("B4", ["B2", "B3"])]


def test_the_runs_meeting_at_a_junction_share_its_section(torus) -> None:
    """The merged run's first directrix is the union of the two split runs' last ones, less the
    chord across the neck that those two share: the same polyline on both sides of every seam."""
    _, _, result = torus
    pattern = result.pattern
    points = np.asarray(pattern.points_3d)

    def boundary_edges(prefix: str) -> set[tuple[tuple[float, ...], tuple[float, ...]]]:
        edges: set[tuple[tuple[float, ...], tuple[float, ...]]] = set()
        for piece in pattern.pieces:
            if piece.id.startswith(prefix):
                loop = points[np.asarray(piece.vertex_ids)[np.asarray(piece.outline)]]
                ends = np.round(np.stack([loop, np.roll(loop, -1, axis=0)], axis=1), 9)
                edges |= {tuple(sorted((tuple(a), tuple(b)))) for a, b in ends}  # type: ignore[misc]
        return edges

    level = result.pattern.report["surface"]["division"]["junctions"][1]["level"]

    def at_level(edges: set) -> set:
        return {e for e in edges if abs(e[0][0] - level) < 1e-9 and abs(e[1][0] - level) < 1e-9}

    merged, left, right = (at_level(boundary_edges(f"{run}-S")) for run in ("B4", "B2", "B3"))
    neck = left & right
    assert len(neck) >= 1
    assert left ^ right == merged  # split runs' edges there, but for their common chord: the merged run's


def test_the_runs_cover_the_ring_within_tolerance_both_ways(torus) -> None:
    _, mesh_triangles, result = torus
    pattern = result.pattern
    pieces = [np.asarray(pattern.points_3d)[np.asarray(p.vertex_ids)[np.asarray(p.triangles)]] for p in pattern.pieces]
    stripes = np.concatenate(pieces)
    surface_to_stripes = points_to_triangles(mesh_triangles.mean(axis=1), stripes)
    stripes_to_surface = points_to_triangles(stripes.mean(axis=1), mesh_triangles)
    assert surface_to_stripes.max() <= TOLERANCE
    assert stripes_to_surface.max() <= TOLERANCE
    assert result.pattern.report["summary"]["within_tolerance"]


def test_no_run_ends_in_a_sliver(torus) -> None:
    """Each run's last stripe is at least SLIVER_FRACTION as wide as the one before it."""
    _, _, result = torus
    report = result.pattern.report
    for part in report["surface"]["division"]["parts"]:
        ranges = [s["v_range"] for s in report["stripes"] if s["id"] in part["pieces"] and "-S" in s["id"]]
        widths = sorted({(round(a, 9), round(b, 9)) for a, b in ranges})
        if len(widths) >= 2:
            (a, b), (_, c) = widths[-2], widths[-1]
            assert c - b >= SLIVER_FRACTION * (b - a) * 0.999, part["id"]


def test_the_ring_passes_the_acceptance_checker(torus) -> None:
    """Mating edges included: at the junctions the seams are exact, not two loops a hair apart."""
    path, _, _ = torus
    checked = assert_check_passes(path.parent / "out", path, tolerance=TOLERANCE, shared=True)
    (seams,) = checked.finding("seams")
    assert seams.status == "pass" and " 0 unequal" in seams.message
    assert checked.shared is None or "PASS mating edges agree in length" in checked.shared


def test_a_lopsided_ring_passes_the_acceptance_checker(tmp_path: Path) -> None:
    """A ring bent out of its symmetry: the lobes meet off its middle plane and the neck is a
    chord shorter than the seam check's reach (0.04 here, against 1.6 on the round ring)."""
    import pyvista as pv

    mesh = pv.ParametricTorus(ringradius=60, crosssectionradius=20, u_res=160, v_res=80).triangulate().clean()
    x, y, z = np.asarray(mesh.points).T
    mesh.points = np.column_stack([x + 0.004 * y**2 + 0.05 * z, y + 0.003 * y**2, z + 0.002 * x * y])
    path = tmp_path / "lopsided.ply"
    mesh.save(path, binary=True)
    result = flatten_file(path, tmp_path / "out", Options(tolerance=TOLERANCE, axis=Axis.x, division=Division.sections))
    necks = [j["neck"] for j in result.pattern.report["surface"]["division"]["junctions"]]
    assert len(necks) == 2 and max(necks) < TOLERANCE
    assert_check_passes(tmp_path / "out", path, tolerance=TOLERANCE)


def legged_body(legs: int, n: int = 90) -> Any:
    """A torso with `legs` legs (capsules, smoothly joined), as a scan would triangulate it
    (marching cubes on a 160 mm grid of n^3 points): the legs end in round feet at one level."""
    import pyvista as pv

    def capsule(p: np.ndarray, a: list[float], b: list[float], r: float) -> np.ndarray:
        a_, b_ = np.asarray(a), np.asarray(b)
        h = np.clip((p - a_) @ (b_ - a_) / ((b_ - a_) @ (b_ - a_)), 0, 1)
        return np.linalg.norm(p - a_ - h[:, None] * (b_ - a_), axis=1) - r

    def smooth_union(a: np.ndarray, b: np.ndarray, k: float = 8.0) -> np.ndarray:
        h = np.clip(0.5 + 0.5 * (b - a) / k, 0, 1)
        return b * (1 - h) + a * h - k * h * (1 - h)

    grid = pv.ImageData(dimensions=(n, n, n), spacing=(160 / (n - 1),) * 3, origin=(-80, -80, -80))
    p = np.asarray(grid.points)
    field = capsule(p, [0, 0, 10], [0, 0, 50], 22)
    spread, radius = (16.0, 10.0) if legs == 2 else (18.0, 8.0)
    for t in np.arange(legs) * 2 * np.pi / legs:
        hip = [0.85 * spread * np.cos(t), 0.85 * spread * np.sin(t), 10.0]
        field = smooth_union(field, capsule(p, hip, [spread * np.cos(t), spread * np.sin(t), -60.0], radius))
    grid["d"] = field
    return grid.contour([0.0], scalars="d").triangulate().clean()


def test_two_legs_each_foot_is_its_own_cap(tmp_path: Path) -> None:
    path = tmp_path / "pants.stl"
    legged_body(2).save(path)
    result = flatten_file(path, tmp_path / "out", Options(tolerance=TOLERANCE, division=Division.sections))
    report = result.pattern.report
    division = report["surface"]["division"]
    assert len(division["junctions"]) == 1 and not division["not_covered"]
    feet = [s for s in report["stripes"] if s["id"] in ("B1-C1", "B2-C1")]
    # each foot's cap is measured against its own foot, not the other one 32 mm away
    assert len(feet) == 2 and all(f["max_deviation"] <= TOLERANCE for f in feet)
    assert report["summary"]["within_tolerance"]
    assert_check_passes(tmp_path / "out", path, tolerance=TOLERANCE)


def test_three_legs_splitting_at_once_are_reported_not_covered(tmp_path: Path) -> None:
    path = tmp_path / "trident.stl"
    legged_body(3).save(path)
    sections = Options(tolerance=TOLERANCE, division=Division.sections)
    report = flatten_file(path, tmp_path / "out", sections).pattern.report
    runs = report["surface"]["division"]["runs"]
    # three legs with round feet (caps, not points), and the torso above
    assert len(runs) == 4 and sum(r["ends"] == ["cap", "junction"] for r in runs) == 3
    (note,) = report["summary"]["not_covered"]
    assert "3 section(s) become 1" in note
    assert report["summary"]["within_tolerance"] is False
    # by default such a body is divided into pieces of its facets instead: nothing left uncovered
    report = flatten_file(path, tmp_path / "auto", Options(tolerance=TOLERANCE)).pattern.report
    assert report["surface"]["division"]["method"] == "facets"
    assert "not_covered" not in report["summary"] and report["summary"]["within_tolerance"]
