"""Bodies whose sections split and merge: a torus sliced across its ring is one loop at both
ends and two loops in between, so it is divided into four runs that meet at two junctions."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from flatten_cli.distance import points_to_triangles
from flatten_cli.options import Axis, Options
from flatten_cli.pipeline import flatten_file
from flatten_cli.stripes import SLIVER_FRACTION

TOLERANCE = 0.5


@pytest.fixture(scope="module")
def torus(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, np.ndarray, object]:
    import pyvista as pv

    mesh = pv.ParametricTorus(ringradius=60, crosssectionradius=20, u_res=160, v_res=80).triangulate().clean()
    path = tmp_path_factory.mktemp("torus") / "ring.ply"
    mesh.save(path, binary=True)
    result = flatten_file(path, None, Options(tolerance=TOLERANCE, axis=Axis.x))
    triangles = np.asarray(mesh.points)[np.asarray(mesh.faces).reshape(-1, 4)[:, 1:]]
    return path, triangles, result


def test_a_ring_sliced_across_is_four_runs_meeting_at_junctions(torus) -> None:
    _, _, result = torus
    runs = result.pattern.report["surface"]["division"]["runs"]
    assert [r["sections_at_level"] for r in runs] == [1, 2, 2, 1]
    assert [r["ends"] for r in runs][1:3] == [["junction", "junction"]] * 2
    lo_two, hi_two = runs[1]["levels"]
    # the two-loop runs start and stop a hair inside the split: at the ring's inner radius, 40
    # (to the facets of the mesh)
    assert abs(lo_two + 40.0) < 0.05 and abs(hi_two - 40.0) < 0.05
    assert runs[0]["levels"][1] < lo_two and runs[3]["levels"][0] > hi_two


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
