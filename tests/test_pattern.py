"""Pieces for cutting: shared edges, notches, seam allowance, labels, grain, DXF/SVG layers."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import ezdxf
import numpy as np
import pytest
import shapely
from typer.testing import CliRunner

from flatten_cli.cli import app
from flatten_cli.options import DxfFlavor, Options
from flatten_cli.pattern import cut_area, notch_points, shared_edges, split_long_pieces
from flatten_cli.pipeline import flatten_file

SAMPLES = Path(__file__).resolve().parents[1] / "sample_surfaces"
ALLOWANCE, SPACING = 5.0, 50.0


@pytest.fixture(scope="module")
def sphere_run(tmp_path_factory):
    """The sphere sample R=100 at 1 mm with a 5 mm allowance: 12 latitude bands (caps and rings)."""
    out = tmp_path_factory.mktemp("sphere")
    result = flatten_file(SAMPLES / "sphere.npz", out, Options(tolerance=1.0, seam_allowance=ALLOWANCE))
    return result, out


def _loop(piece) -> np.ndarray:
    return piece.flat[piece.outline]


def _arc_position(loop: np.ndarray, positions: np.ndarray, point: np.ndarray) -> float:
    """Arc length from the edge's first vertex to the point nearest ``point`` on the edge polyline."""
    line = shapely.LineString(loop[positions])
    return float(line.project(shapely.Point(point)))


def test_every_seam_of_the_sphere_is_found(sphere_run):
    result, _ = sphere_run
    pattern = result.pattern
    edges = shared_edges(pattern.pieces, pattern.points_3d)
    pieces = pattern.pieces
    stripe = [int(p.id[1:3]) for p in pieces]  # S07, S11a, S11b: the stripe number
    across = {tuple(sorted((stripe[a], stripe[b]))) for a, b in (e.pieces for e in edges) if stripe[a] != stripe[b]}
    within = [e for e in edges if stripe[e.pieces[0]] == stripe[e.pieces[1]]]
    # the 11 directrices between 12 bands; every band (caps included) cut open once along a
    # ruling, and once more for each piece it was cut into (a ring whose allowance would close)
    assert across == {(k, k + 1) for k in range(1, 12)}
    assert len(within) == 12 + len(pieces) - 12
    assert "S11a" in [p.id for p in pieces]
    for edge in edges:
        assert edge.lengths[0] == pytest.approx(edge.lengths[1], rel=1e-12)
        assert edge.lengths[0] == pytest.approx(edge.length_3d, rel=1e-9)  # unrolling keeps lengths
        for side in (0, 1):
            piece = pieces[edge.pieces[side]]
            np.testing.assert_array_equal(piece.vertex_ids[piece.outline][edge.positions[side]], edge.vertex_ids)
    assert [p.id for p in pieces if p.edges["neighbours"]] == [p.id for p in pieces]
    assert pieces[3].edges["neighbours"] == ["S03", "S04", "S05"]
    assert pieces[10].edges["neighbours"] == ["S10", "S11b", "S12"]  # S11a: the first half ring


def test_notch_counts_and_places_agree_on_both_sides(sphere_run):
    result, _ = sphere_run
    pattern = result.pattern
    pieces = pattern.pieces
    edges = shared_edges(pieces, pattern.points_3d)  # the same list, in the same order, as the run's
    total = 0
    for number, edge in enumerate(edges):
        j, frac = notch_points(edge, pattern.points_3d, SPACING)
        count = math.ceil(edge.length_3d / SPACING - 1e-9) + 1
        assert len(j) == count  # evenly spaced, at most the spacing apart, ends included
        # the 3D arc length of every notch: the same parameter for both pieces
        p3 = pattern.points_3d[edge.vertex_ids]
        seg = np.linalg.norm(np.diff(p3, axis=0), axis=1)
        along3 = np.concatenate([[0.0], np.cumsum(seg)])[j] + frac * seg[j]
        expected = np.linspace(0.0, edge.length_3d, count)
        np.testing.assert_allclose(along3, expected, atol=1e-9 * edge.length_3d)
        places = []
        for side in (0, 1):
            piece = pieces[edge.pieces[side]]
            mine = piece.edges["notches"][piece.edges["notch_edge"] == number]
            loop = _loop(piece)
            line = shapely.LineString(loop[edge.positions[side]])
            if edge.pieces[0] == edge.pieces[1]:  # both sides of a band's cut: this side's only
                mine = mine[shapely.distance(shapely.points(mine[:, 0]), line) < 1e-9]
            assert (shapely.distance(shapely.points(mine[:, 0]), line) < 1e-9).all()
            places.append(np.array([line.project(shapely.Point(q)) for q in mine[:, 0]]))
            # perpendicular to the edge
            d = mine[:, 1] - mine[:, 0]
            tangent = np.array([np.asarray(line.interpolate(t + 1e-3).coords[0]) - np.asarray(
                line.interpolate(max(t - 1e-3, 0.0)).coords[0]) for t in places[-1]])
            cos = np.abs(np.einsum("ij,ij->i", d, tangent)) / (
                np.linalg.norm(d, axis=1) * np.linalg.norm(tangent, axis=1))
            assert cos.max() < 1e-6 or len(seg) > 1  # a straight edge: exactly perpendicular
        # equal counts on both sides, at the same arc lengths (the flat edge keeps its length)
        assert len(places[0]) == len(places[1]) >= count - 2
        np.testing.assert_allclose(np.sort(places[0]), np.sort(places[1]), atol=1e-6)
        for t in places[0]:
            assert np.min(np.abs(expected - t)) < 1e-6
        total += 2 * len(places[0])
    assert total == sum(len(p.edges["notches"]) for p in pieces)


def test_notches_point_outward_into_the_allowance(sphere_run):
    result, _ = sphere_run
    for piece in result.pattern.pieces:
        outline = shapely.Polygon(_loop(piece))
        cut = shapely.Polygon(piece.edges["cut"])
        notches = piece.edges["notches"]
        length = np.linalg.norm(notches[:, 1] - notches[:, 0], axis=1)
        np.testing.assert_allclose(length, min(3.0, 0.6 * ALLOWANCE))
        tips = shapely.points(notches[:, 1])
        assert not outline.contains(tips).any()  # outward ...
        assert cut.buffer(1e-9).contains(tips).all()  # ... into the allowance, not past the cut line
        assert (shapely.distance(shapely.points(notches[:, 0]), outline.exterior) < 1e-9).all()


def test_cut_line_contains_the_outline_at_the_allowance(sphere_run):
    result, _ = sphere_run
    for piece in result.pattern.pieces:
        outline = shapely.Polygon(_loop(piece))
        cut = shapely.Polygon(piece.edges["cut"])
        assert cut.is_valid and cut.contains(outline)
        ring = shapely.points(np.asarray(piece.edges["cut"]))
        gaps = shapely.distance(ring, outline.exterior)
        assert gaps.min() >= ALLOWANCE * (1 - 1e-9)
        # the outline's own points are the allowance away from the cut line too (mitred corners)
        inner = shapely.distance(shapely.points(_loop(piece)), cut.exterior)
        assert inner.min() >= ALLOWANCE * (1 - 1e-6)
        # ... or more where the cut line is mitred, or bridges the narrow cut of a cap near its pole
        assert np.median(inner) == pytest.approx(ALLOWANCE, rel=1e-6)
        assert cut.area == pytest.approx(outline.buffer(ALLOWANCE, join_style="mitre", mitre_limit=4.0).area,
                                         rel=1e-9)


def test_labels_and_grain_lie_inside_their_piece(sphere_run):
    result, _ = sphere_run
    name = result.pattern.name
    for piece in result.pattern.pieces:
        outline = shapely.Polygon(_loop(piece))
        labels = piece.edges["labels"]
        kinds = [label.kind for label in labels]
        assert kinds[:2] == ["id", "name"] and labels[0].text == piece.id and labels[1].text == name
        neighbours = sorted({label.text for label in labels if label.kind == "neighbour"})
        assert neighbours == piece.edges["neighbours"]
        for label in labels:
            assert outline.contains(shapely.Point(label.at)), (piece.id, label)
            assert 0 < label.height <= 10.0
        grain = piece.edges["grain"]
        assert grain.shape == (5, 2, 2)  # the line and two barbs at each end
        assert outline.buffer(1e-9).contains(shapely.LineString(grain[0]))


def test_report_has_seams_neighbours_and_utilisation(sphere_run):
    result, out = sphere_run
    report = json.loads((out / "sphere.report.json").read_text())
    summary = report["summary"]
    assert summary["seams_match"] is True and summary["worst_seam_mismatch"] < 1e-6
    # 11 directrices, 12 band cuts, the ring S11 cut in half: one more seam, and its directrices
    # with S10 and S12 now in two parts each
    assert summary["shared_edges"] == 26
    assert summary["notches"] == sum(len(p.edges["notches"]) for p in result.pattern.pieces)
    sheet = np.prod(summary["sheet"])
    assert summary["utilisation"] == pytest.approx(cut_area(result.pattern.pieces) / sheet)
    assert summary["utilisation_outline"] == pytest.approx(summary["area_flat"] / sheet)
    assert [s["neighbours"] for s in report["stripes"]] == [p.edges["neighbours"] for p in result.pattern.pieces]


def test_dxf_layers_hold_what_the_pieces_carry(sphere_run):
    result, out = sphere_run
    pieces = result.pattern.pieces
    doc = ezdxf.readfile(out / "sphere.dxf")
    msp = doc.modelspace()
    assert len(msp.query('LINE[layer=="NOTCHES"]')) == sum(len(p.edges["notches"]) for p in pieces)
    assert len(msp.query('LINE[layer=="GRAIN"]')) == 5 * len(pieces)
    assert len(msp.query('LINE[layer=="RULINGS"]')) == sum(len(p.rulings) for p in pieces)
    texts = [t.dxf.text for t in msp.query('TEXT[layer=="LABELS"]')]
    assert texts.count("sphere") == len(pieces)
    for piece in pieces:
        # its own id once, and once more along each edge a piece shares with it
        along = sum(1 for p in pieces for label in p.edges["labels"]
                    if label.kind == "neighbour" and label.text == piece.id)
        assert texts.count(piece.id) == 1 + along
    cuts = [shapely.Polygon(e.get_points("xy")) for e in msp.query('LWPOLYLINE[layer=="CUT"]')]
    outlines = [shapely.Polygon(e.get_points("xy")) for e in msp.query('LWPOLYLINE[layer=="OUTLINE"]')]
    assert len(cuts) == len(outlines) == len(pieces)
    for cut, outline in zip(cuts, outlines, strict=True):
        assert cut.contains(outline)
        gaps = shapely.distance(shapely.points(np.asarray(cut.exterior.coords)), outline.exterior)
        assert ALLOWANCE * (1 - 1e-9) <= gaps.min() <= ALLOWANCE * 1.01


def test_svg_colours_and_groups(sphere_run):
    result, out = sphere_run
    svg = "{http://www.w3.org/2000/svg}"
    root = ET.parse(out / "sphere.svg").getroot()
    assert root.get("width").endswith("mm") and root.get("height").endswith("mm")
    groups = root.findall(f"{svg}g")
    assert [g.get("id") for g in groups] == [p.id for p in result.pattern.pieces]
    for group in groups:
        strokes = {p.get("class"): p.get("stroke") for p in group.findall(f"{svg}path")}
        assert strokes == {"cut": "#ff0000", "outline": "#0000ff", "rulings": "#0000ff",
                           "notches": "#0000ff", "grain": "#0000ff"}
        widths = {float(p.get("stroke-width")) for p in group.findall(f"{svg}path")}
        assert max(widths) <= 0.01
        assert {t.get("fill") for t in group.findall(f"{svg}text")} == {"#000000"}


def test_long_pieces_are_cut_along_rulings_into_seams(sphere_run):
    result, _ = sphere_run
    pattern = result.pattern
    parts = split_long_pieces(pattern.pieces, pattern.points_3d, 110.0)
    assert len(parts) > 3 * len(pattern.pieces)
    assert len({p.id for p in parts}) == len(parts)
    assert [p.id for p in parts][:4] == ["S01", "S02a", "S02b", "S02c"]
    assert sum(p.stats.area_flat for p in parts) == pytest.approx(sum(p.stats.area_flat for p in pattern.pieces))
    for part in parts:
        mid = part.flat[part.rulings].mean(axis=1)
        assert np.linalg.norm(np.diff(mid, axis=0), axis=1).sum() <= 110.0 * 1.05
        assert shapely.Polygon(_loop(part)).is_valid
    before = shared_edges(pattern.pieces, pattern.points_3d)
    edges = shared_edges(parts, pattern.points_3d)
    assert max(e.mismatch for e in edges) < 1e-9

    def stripe(k: int, pieces) -> str:
        return pieces[k].id.rstrip("abcdefghijklmnopqrstuvwxyz")

    # the directrices between stripes are still sewn, now in shorter pieces, all of them
    across = [e for e in edges if stripe(e.pieces[0], parts) != stripe(e.pieces[1], parts)]
    assert sum(e.length_3d for e in across) == pytest.approx(
        sum(e.length_3d for e in before if stripe(e.pieces[0], pattern.pieces) != stripe(e.pieces[1], pattern.pieces)),
        rel=1e-12)
    # every cut along a ruling adds one seam within its stripe; the earlier ones stay
    within = [e for e in edges if stripe(e.pieces[0], parts) == stripe(e.pieces[1], parts)]
    within_before = [e for e in before if stripe(e.pieces[0], pattern.pieces) == stripe(e.pieces[1], pattern.pieces)]
    assert len(within) == len(within_before) + len(parts) - len(pattern.pieces)


def test_user_grain_follows_the_meridians_of_the_sphere(tmp_path):
    result = flatten_file(SAMPLES / "sphere.npz", tmp_path, Options(tolerance=1.0, grain=(0.0, 0.0, 1.0)))
    for piece in result.pattern.pieces[1:-1]:  # the caps have no single meridian direction
        grain = piece.edges["grain"][0]
        g = (grain[1] - grain[0]) / np.linalg.norm(grain[1] - grain[0])
        rulings = piece.flat[piece.rulings]
        r = rulings[:, 1] - rulings[:, 0]
        r /= np.linalg.norm(r, axis=1, keepdims=True)
        assert np.max(np.abs(r @ g)) > math.cos(math.radians(5))  # along some ruling (a meridian)
        assert piece.edges["grain_angle"] == pytest.approx(math.atan2(g[1], g[0]), abs=1e-9) or (
            piece.edges["grain_angle"] == pytest.approx(math.atan2(-g[1], -g[0]), abs=1e-9))


@pytest.mark.parametrize("flavor", ["r12", "astm"])
def test_dxf_flavours(tmp_path, flavor):
    result = flatten_file(SAMPLES / "sphere.npz", tmp_path,
                          Options(tolerance=1.0, seam_allowance=2.0, dxf_flavor=DxfFlavor(flavor), formats=("dxf",)))
    pieces = result.pattern.pieces
    data = (tmp_path / "sphere.dxf").read_bytes()
    doc = ezdxf.readfile(tmp_path / "sphere.dxf")
    assert doc.dxfversion == "AC1009" and len(doc.audit().errors) == 0
    assert not doc.query("SPLINE LWPOLYLINE")
    if flavor == "r12":
        closed = [e for e in doc.modelspace().query('POLYLINE[layer=="OUTLINE"]') if e.is_closed]
        assert len(closed) == len(pieces)
        return
    assert max(data) < 128  # 7-bit ASCII
    assert {"1", "4", "7", "8", "14", "15"} <= {layer.dxf.name for layer in doc.layers}
    inserts = doc.modelspace().query("INSERT")
    assert [i.dxf.name for i in inserts] == [f"P_{p.id}" for p in pieces]
    for insert, piece in zip(inserts, pieces, strict=True):
        block = doc.blocks.get(insert.dxf.name)
        boundary = [e for e in block.query('POLYLINE[layer=="1"]') if e.is_closed]
        sew = [e for e in block.query('POLYLINE[layer=="14"]') if e.is_closed]
        assert len(boundary) == len(sew) == 1
        texts = [t.dxf.text for t in block.query("TEXT")]
        assert f"Piece Name: {piece.id}" in texts
        assert len(block.query('LINE[layer=="4"]')) == len(piece.edges["notches"])
        cut = shapely.Polygon([(v.dxf.location.x, v.dxf.location.y) for v in boundary[0].vertices])
        sewn = shapely.Polygon([(v.dxf.location.x, v.dxf.location.y) for v in sew[0].vertices])
        assert cut.contains(sewn)


def test_same_input_gives_byte_identical_files(tmp_path):
    # two processes with different hash seeds: nothing may depend on the order of a set
    for sub, seed in (("a", "1"), ("b", "4")):  # these two seeds order a set differently
        run = subprocess.run(
            [sys.executable, "-m", "flatten_cli", "run", str(SAMPLES / "sphere.npz"), "-o", str(tmp_path / sub),
             "-t", "1", "--seam-allowance", "5", "--layout", "nest", "--nest-budget", "20000",
             "--max-piece-length", "300", "--quiet"],
            capture_output=True, text=True, env={**os.environ, "PYTHONHASHSEED": seed})
        assert run.returncode == 0, run.stderr
    for suffix in ("dxf", "svg", "stripes.obj"):
        a, b = (tmp_path / sub / "sphere" / f"sphere.{suffix}" for sub in ("a", "b"))
        assert a.read_bytes() == b.read_bytes(), suffix


def test_cli_rejects_a_bad_grain(tmp_path):
    result = CliRunner().invoke(app, ["run", str(SAMPLES / "sphere.npz"), "-o", str(tmp_path), "--grain", "up"])
    assert result.exit_code == 2
    assert "--grain" in result.output and "expected x, y, z" in result.output
