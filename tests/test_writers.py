"""Writers: files re-read equal what was written, true scale and units, nothing half-written."""

from __future__ import annotations

import json
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import ezdxf
import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

import flatten_cli.writers as writers
from flatten_cli.check import boundary_of, outline_loops, read_stripes
from flatten_cli.errors import OptionsError
from flatten_cli.layout import layout_rows, rotate
from flatten_cli.model import FlatPiece, Pattern, PieceStats
from flatten_cli.options import UNIT_MM, DxfFlavor, Options, Units
from flatten_cli.writers import write_pattern
from flatten_cli.writers.atomic import atomic_output, atomic_write_text, replace_together
from flatten_cli.writers.dxf import LAYERS, write_dxf
from flatten_cli.writers.obj import format_rows, write_obj
from flatten_cli.writers.report import report_markdown, to_json_value, write_report_json
from flatten_cli.writers.svg import write_svg

from .checking import SHARED_CHECKER, assert_check_passes

RADIUS, HEIGHT, SPAN, COLUMNS = 50.0, 30.0, 1.2, 8


def stats(k: int, **extra) -> PieceStats:
    values = dict(
        v_range=(k * HEIGHT, (k + 1) * HEIGHT), max_deviation=0.0, mean_deviation=0.0,
        area_3d=1.0, area_flat=1.0, max_edge_strain=1e-12, developability=0.0,
        diagonal_strain=0.0, within_tolerance=True, rulings=COLUMNS + 1,
    )
    return PieceStats(**{**values, **extra})


def cylinder_pattern(pieces: int = 2, name: str = "cyl", angles=(0.3, -2.0, 1.0), gap: float = 5.0) -> Pattern:
    """Stripes of a cylinder r=50, each a band 30 high; shared rows of 3D points along the seams.

    Each quad of the band is a planar rectangle, chord x 30, so the flat strip is its exact
    unfolding; pieces start in different turned frames to exercise the layout.
    """
    n = COLUMNS
    theta = np.linspace(0.0, SPAN, n + 1)
    rows = np.arange(pieces + 1) * HEIGHT
    grid = np.stack(
        np.broadcast_arrays(RADIUS * np.cos(theta)[None], RADIUS * np.sin(theta)[None], rows[:, None]), -1
    )  # (pieces + 1, n + 1, 3)
    chord = 2 * RADIUS * np.sin(SPAN / n / 2)
    x = np.arange(n + 1) * chord
    flat = np.vstack([np.stack([x, np.zeros(n + 1)], 1), np.stack([x, np.full(n + 1, HEIGHT)], 1)])
    i = np.arange(n)
    a, b, c, d = i, i + 1, n + 2 + i, n + 1 + i
    triangles = np.vstack([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    outline = np.concatenate([np.arange(n + 1), np.arange(2 * n + 1, n, -1)])
    rulings = np.stack([np.arange(n + 1), np.arange(n + 1) + n + 1], 1)
    made = []
    for k in range(pieces):
        made.append(FlatPiece(
            id=f"S{k + 1:02d}", vertex_ids=np.arange(2 * (n + 1)) + k * (n + 1),
            flat=rotate(flat, angles[k % len(angles)]) + [100.0 * k, -50.0], triangles=triangles,
            outline=outline, rulings=rulings, stats=stats(k),
        ))
    placed, sheet = layout_rows(made, gap=gap, sheet_width=None, sheet_length=None)
    area = float(n * chord * HEIGHT)
    report = {
        "input": f"{name}.npz", "units": "mm", "method": "dc", "split": "adaptive", "direction": "v",
        "tolerance": 0.5, "metric": "max",
        "surface": {"kind": "grid", "area": np.float64(area * pieces),
                    "bbox": grid.reshape(-1, 3)[[0, -1]], "closed_u": np.False_},
        "stripes": [
            {"id": p.id, "v_range": list(p.stats.v_range), "max_deviation": np.float32(0.01),
             "mean_deviation": 0.004, "area_3d": area, "area_flat": area, "max_edge_strain": 1e-12,
             "developability": 0.0, "within_tolerance": True, "rulings": np.int64(n + 1),
             "diagonal_strain": 0.0, "ruled_fallback": False}
            for p in placed
        ],
        "summary": {"stripe_count": pieces, "max_deviation": 0.01, "mean_deviation": 0.004,
                    "area_3d": area * pieces, "area_flat": area * pieces, "within_tolerance": True,
                    "seconds": 0.25},
    }
    return Pattern(name=name, input_path=f"/data/{name}.npz", points_3d=grid.reshape(-1, 3),
                   pieces=placed, sheet=sheet, report=report)


def read_obj(path: Path):
    """v (n, 3), vt (m, 2) and per group the faces as (t, 3, 2) [corner][v index, vt index], 0-based."""
    v, vt, groups, current = [], [], {}, None
    for line in path.read_text().splitlines():
        parts = line.split()
        if not parts or parts[0].startswith("#"):
            continue
        if parts[0] == "v":
            v.append([float(p) for p in parts[1:]])
        elif parts[0] == "vt":
            vt.append([float(p) for p in parts[1:]])
        elif parts[0] == "g":
            current = parts[1]
            groups[current] = []
        elif parts[0] == "f":
            groups[current].append([[int(i) - 1 for i in c.split("/")] for c in parts[1:]])
    return np.array(v), np.array(vt), {g: np.array(f) for g, f in groups.items()}


# ---- OBJ ------------------------------------------------------------------------------------


def test_obj_reads_back_vertices_flat_coordinates_and_groups(tmp_path):
    pattern = cylinder_pattern(3)
    path = tmp_path / "cyl.stripes.obj"
    write_obj(pattern, path, Options())
    v, vt, groups = read_obj(path)
    np.testing.assert_allclose(v, pattern.points_3d, rtol=1e-14, atol=1e-12)
    np.testing.assert_allclose(vt, np.vstack([p.flat for p in pattern.pieces]), rtol=1e-14, atol=1e-12)
    assert list(groups) == [p.id for p in pattern.pieces]
    base = 0
    for piece in pattern.pieces:
        faces = groups[piece.id]
        np.testing.assert_array_equal(faces[:, :, 0], piece.vertex_ids[piece.triangles])
        np.testing.assert_array_equal(faces[:, :, 1], piece.triangles + base)
        base += len(piece.flat)


def test_obj_triangles_are_isometric(tmp_path):
    pattern = cylinder_pattern(2)
    path = tmp_path / "cyl.stripes.obj"
    write_obj(pattern, path)
    v, vt, groups = read_obj(path)
    faces = np.vstack(list(groups.values()))
    for i, j in ((0, 1), (1, 2), (2, 0)):
        l3 = np.linalg.norm(v[faces[:, i, 0]] - v[faces[:, j, 0]], axis=1)
        l2 = np.linalg.norm(vt[faces[:, i, 1]] - vt[faces[:, j, 1]], axis=1)
        np.testing.assert_allclose(l2, l3, rtol=1e-12)


def test_obj_agrees_with_the_check_reader(tmp_path):
    """flatten check's reader, and the shared checker's where it is present."""
    pattern = cylinder_pattern(2)
    path = tmp_path / "cyl.stripes.obj"
    write_obj(pattern, path)
    stripes = read_stripes(path)
    np.testing.assert_allclose(stripes.v, pattern.points_3d, atol=1e-12)
    np.testing.assert_allclose(stripes.vt, np.vstack([p.flat for p in pattern.pieces]), atol=1e-12)
    assert stripes.names == tuple(p.id for p in pattern.pieces)
    _, loop_of, piece_of_loop, simple = outline_loops(stripes, boundary_of(stripes))
    assert simple.all() and np.bincount(piece_of_loop).tolist() == [1] * len(pattern.pieces)
    assert np.bincount(loop_of)[np.argsort(piece_of_loop)].tolist() == [len(p.outline) for p in pattern.pieces]
    if not SHARED_CHECKER.exists():
        return
    sys.path.insert(0, str(SHARED_CHECKER.parent))
    try:
        import check_pattern
    finally:
        sys.path.remove(str(SHARED_CHECKER.parent))
    v, vt, groups = check_pattern.read_stripes_obj(path)
    np.testing.assert_allclose(v, pattern.points_3d, atol=1e-12)
    np.testing.assert_allclose(vt, np.vstack([p.flat for p in pattern.pieces]), atol=1e-12)
    for piece in pattern.pieces:
        loops = check_pattern.boundary_loops(groups[piece.id][:, :, 1])
        assert len(loops) == 1 and len(loops[0]) == len(piece.outline)


@settings(max_examples=30, deadline=None)
@given(st.lists(st.tuples(st.floats(-1e6, 1e6), st.floats(-1e6, 1e6), st.floats(-1e-6, 1e-6)),
                min_size=1, max_size=20))
def test_format_rows_round_trips(rows):
    values = np.array(rows)
    text = format_rows("v %.15g %.15g %.15g\n", values)
    back = np.array([[float(x) for x in line.split()[1:]] for line in text.splitlines()])
    np.testing.assert_allclose(back, values, rtol=1e-14, atol=0)


# ---- DXF ------------------------------------------------------------------------------------


def outlines(doc, layer: str) -> list[shapely.Polygon]:
    found = []
    for e in doc.modelspace().query(f'LWPOLYLINE POLYLINE[layer=="{layer}"]'):
        if e.dxftype() == "LWPOLYLINE":
            pts = [p[:2] for p in e.get_points("xy")]
            assert e.closed
        else:
            pts = [tuple(v.dxf.location)[:2] for v in e.vertices]
            assert e.is_closed
        found.append(shapely.Polygon(pts))
    return found


@pytest.mark.parametrize("units, code", [(Units.mm, 4), (Units.cm, 5), (Units.m, 6), (Units.inch, 1)])
def test_dxf_units_layers_and_outlines(tmp_path, units, code):
    pattern = cylinder_pattern(3)
    path = tmp_path / "cyl.dxf"
    write_dxf(pattern, path, Options(units=units))
    doc = ezdxf.readfile(path)
    assert doc.dxfversion == "AC1024"  # R2010
    assert doc.header["$INSUNITS"] == code
    assert doc.header["$MEASUREMENT"] == (0 if units is Units.inch else 1)
    assert len(doc.audit().errors) == 0
    assert tuple(doc.header["$EXTMAX"])[:2] == pytest.approx(tuple(pattern.sheet))
    colours = {name: doc.layers.get(name).color for name in LAYERS}
    assert len(set(colours.values())) == len(LAYERS)
    polys = outlines(doc, "OUTLINE")
    assert len(polys) == len(pattern.pieces)
    for poly, piece in zip(polys, pattern.pieces, strict=True):
        expected = shapely.Polygon(piece.flat[piece.outline])
        assert poly.area == pytest.approx(expected.area, rel=1e-12)
        assert poly.symmetric_difference(expected).area < 1e-9 * expected.area
    msp = doc.modelspace()
    assert len(msp.query('LINE[layer=="RULINGS"]')) == sum(len(p.rulings) for p in pattern.pieces)
    labels = msp.query('TEXT[layer=="LABELS"]')
    assert sorted(t.dxf.text for t in labels) == [p.id for p in pattern.pieces]
    for text, poly in zip(labels, polys, strict=True):
        assert poly.contains(shapely.Point(text.dxf.align_point.x, text.dxf.align_point.y))
        assert 0 < text.dxf.height <= 10.0 / UNIT_MM[units]


def test_dxf_cut_line_without_allowance_is_the_outline(tmp_path):
    pattern = cylinder_pattern(2)
    write_dxf(pattern, tmp_path / "a.dxf", Options(seam_allowance=0.0))
    doc = ezdxf.readfile(tmp_path / "a.dxf")
    for cut, outline in zip(outlines(doc, "CUT"), outlines(doc, "OUTLINE"), strict=True):
        assert cut.equals_exact(outline, 1e-12)


@pytest.mark.parametrize("allowance", [0.5, 2.0, 5.0])
def test_dxf_cut_line_grows_by_the_seam_allowance(tmp_path, allowance):
    pattern = cylinder_pattern(2)
    write_dxf(pattern, tmp_path / "a.dxf", Options(seam_allowance=allowance))
    doc = ezdxf.readfile(tmp_path / "a.dxf")
    assert len(doc.audit().errors) == 0
    for cut, outline in zip(outlines(doc, "CUT"), outlines(doc, "OUTLINE"), strict=True):
        assert cut.contains(outline)
        # a rectangle grows by its perimeter times the allowance plus four mitred corners
        expected = outline.area + outline.length * allowance + 4 * allowance**2
        assert cut.area == pytest.approx(expected, rel=1e-9)
        # every cut vertex is at least the allowance away from the outline
        ring = np.asarray(cut.exterior.coords)
        gaps = shapely.distance(shapely.points(ring), outline.exterior)
        assert gaps.min() >= allowance * (1 - 1e-9)


def test_dxf_cut_of_an_annular_sector(tmp_path):
    t = np.linspace(0.0, 1.5, 40)
    ring = np.stack([np.cos(t), np.sin(t)], 1)
    pattern = cylinder_pattern(1)
    flat = np.vstack([ring * 120.0, ring * 80.0]) + 200.0
    m = len(t)
    piece = pattern.pieces[0]
    pattern.pieces = [FlatPiece(
        id="C01", vertex_ids=np.zeros(2 * m, int), flat=flat, triangles=np.zeros((0, 3), int),
        outline=np.concatenate([np.arange(m), np.arange(2 * m - 1, m - 1, -1)]),
        rulings=np.stack([np.arange(m), np.arange(m) + m], 1), stats=piece.stats,
    )]
    write_dxf(pattern, tmp_path / "s.dxf", Options(seam_allowance=3.0))
    doc = ezdxf.readfile(tmp_path / "s.dxf")
    (cut,), (outline,) = outlines(doc, "CUT"), outlines(doc, "OUTLINE")
    assert cut.area == pytest.approx(outline.area + outline.length * 3.0, rel=0.03)


def test_dxf_is_deterministic(tmp_path):
    pattern = cylinder_pattern(2)
    write_dxf(pattern, tmp_path / "a.dxf", Options())
    write_dxf(pattern, tmp_path / "b.dxf", Options())
    assert (tmp_path / "a.dxf").read_bytes() == (tmp_path / "b.dxf").read_bytes()
    assert ezdxf.options.write_fixed_meta_data_for_testing is False  # switched back


def test_dxf_notches_are_drawn_when_given(tmp_path):
    pattern = cylinder_pattern(1)
    piece = pattern.pieces[0]
    piece.edges = {"notches": piece.flat[[0, 1]][None]}
    write_dxf(pattern, tmp_path / "n.dxf", Options())
    doc = ezdxf.readfile(tmp_path / "n.dxf")
    assert len(doc.modelspace().query('LINE[layer=="NOTCHES"]')) == 1


def test_dxf_r12_uses_closed_polylines(tmp_path):
    pattern = cylinder_pattern(2)
    write_dxf(pattern, tmp_path / "r12.dxf", Options(seam_allowance=1.0, dxf_flavor=DxfFlavor.r12))
    doc = ezdxf.readfile(tmp_path / "r12.dxf")
    assert doc.dxfversion == "AC1009"
    assert len(doc.audit().errors) == 0
    polys = outlines(doc, "OUTLINE")
    assert len(polys) == 2 and len(outlines(doc, "CUT")) == 2
    first = pattern.pieces[0]
    assert polys[0].area == pytest.approx(shapely.Polygon(first.flat[first.outline]).area)


def test_dxf_unknown_flavor_is_an_options_error(tmp_path):
    with pytest.raises(OptionsError, match="r2014"):
        write_dxf(cylinder_pattern(1), tmp_path / "x.dxf", Options(dxf_flavor="r2014"))  # type: ignore[arg-type]
    assert list(tmp_path.iterdir()) == []


# ---- SVG ------------------------------------------------------------------------------------

SVG = "{http://www.w3.org/2000/svg}"


@pytest.mark.parametrize("units, mm", [(Units.mm, 1.0), (Units.cm, 10.0), (Units.m, 1e3), (Units.inch, 25.4)])
def test_svg_size_in_mm_and_view_box_in_input_units(tmp_path, units, mm):
    pattern = cylinder_pattern(2)
    path = tmp_path / "cyl.svg"
    write_svg(pattern, path, Options(units=units))
    root = ET.parse(path).getroot()
    width, height = root.get("width"), root.get("height")
    assert width.endswith("mm") and height.endswith("mm")
    box = [float(x) for x in root.get("viewBox").split()]
    np.testing.assert_allclose(box, [0.0, 0.0, *pattern.sheet], rtol=1e-9)
    # 1 user unit = 1 input unit = mm millimetres
    assert float(width[:-2]) == pytest.approx(pattern.sheet[0] * mm, rel=1e-9)
    assert float(height[:-2]) == pytest.approx(pattern.sheet[1] * mm, rel=1e-9)


def svg_path_points(d: str) -> np.ndarray:
    nums = d.replace("M", " ").replace("L", " ").replace("Z", " ").replace(",", " ").split()
    return np.array([float(x) for x in nums]).reshape(-1, 2)


def test_svg_one_group_per_piece_flipped_not_mirrored(tmp_path):
    pattern = cylinder_pattern(3)
    path = tmp_path / "cyl.svg"
    write_svg(pattern, path, Options(seam_allowance=2.0))
    root = ET.parse(path).getroot()
    groups = root.findall(f"{SVG}g")
    assert [g.get("id") for g in groups] == [p.id for p in pattern.pieces]
    height = pattern.sheet[1]
    for group, piece in zip(groups, pattern.pieces, strict=True):
        paths = {p.get("class"): p for p in group.findall(f"{SVG}path")}
        assert set(paths) == {"outline", "cut", "rulings"}
        # with an allowance the laser cuts the cut line (red) and marks the stitch outline (blue)
        assert paths["cut"].get("stroke") == "#ff0000" and paths["cut"].get("fill") == "none"
        assert paths["outline"].get("stroke") == "#0000ff" and paths["outline"].get("fill") == "none"
        assert paths["rulings"].get("stroke") == "#0000ff"
        drawn = svg_path_points(paths["outline"].get("d"))
        back = drawn * [1.0, -1.0] + [0.0, height]  # undo the y flip
        np.testing.assert_allclose(back, piece.flat[piece.outline], atol=1e-6)
        text = group.find(f"{SVG}text")
        assert text.text == piece.id and text.get("fill") == "#000000"
        assert float(paths["outline"].get("stroke-width")) <= 0.1


def test_svg_without_allowance_has_no_cut_path(tmp_path):
    write_svg(cylinder_pattern(1), tmp_path / "a.svg", Options())
    root = ET.parse(tmp_path / "a.svg").getroot()
    assert [p.get("class") for p in root.iter(f"{SVG}path")] == ["outline", "rulings"]


# ---- reports --------------------------------------------------------------------------------


def test_report_json_is_plain_json_in_order(tmp_path):
    pattern = cylinder_pattern(2)
    pattern.report["summary"]["nan_value"] = np.float64("nan")
    path = tmp_path / "r.json"
    write_report_json(pattern, path)
    data = json.loads(path.read_text())
    assert list(data) == list(pattern.report)
    assert data["surface"]["closed_u"] is False
    assert data["surface"]["bbox"] == pattern.report["surface"]["bbox"].tolist()
    assert data["stripes"][0]["rulings"] == COLUMNS + 1
    assert data["summary"]["nan_value"] is None
    assert path.read_text().startswith('{\n  "input"')


def test_to_json_value_rejects_unknown_objects():
    with pytest.raises(TypeError, match="object"):
        to_json_value({"x": object()})


def test_report_markdown_has_verdict_summary_and_a_row_per_stripe():
    pattern = cylinder_pattern(3)
    text = report_markdown(pattern)
    assert text.startswith("# Flattening report: cyl.npz")
    assert "**PASS**" in text
    for field in ("max deviation", "mean deviation", "area 3D", "area flat", "method", "direction",
                  "split", "metric", "units", "seconds"):
        assert f"| {field} |" in text
    header = next(line for line in text.splitlines() if line.startswith("| id |"))
    assert "diagonal strain" in header and "ruled fallback" in header
    rows = [line for line in text.splitlines() if line.startswith("| S0")]
    assert len(rows) == 3
    assert len(rows[0].split("|")) == len(header.split("|"))


def test_report_markdown_fail_names_the_stripes_and_survives_missing_fields():
    pattern = cylinder_pattern(2)
    pattern.report["stripes"][1]["within_tolerance"] = False
    pattern.report["summary"]["within_tolerance"] = False
    del pattern.report["stripes"][0]["mean_deviation"]
    del pattern.report["method"]
    text = report_markdown(pattern)
    assert "**FAIL**: 1 of 2" in text and "S02" in text
    pattern.report = {}
    assert "No stripes." in report_markdown(pattern)


# ---- write_pattern and atomic writes --------------------------------------------------------


def test_write_pattern_writes_the_contract_files(tmp_path):
    out = tmp_path / "out" / "cyl"
    paths = write_pattern(cylinder_pattern(2), out, Options())
    names = sorted(p.name for p in paths)
    assert names == ["cyl.dxf", "cyl.report.json", "cyl.report.md", "cyl.stripes.obj", "cyl.svg"]
    assert sorted(p.name for p in out.iterdir()) == names  # no temporary files left


def test_write_pattern_honours_formats(tmp_path):
    paths = write_pattern(cylinder_pattern(1), tmp_path, Options(formats=("svg",)))
    assert sorted(p.name for p in paths) == ["cyl.report.json", "cyl.report.md", "cyl.stripes.obj", "cyl.svg"]


def test_failing_writer_leaves_no_files(tmp_path, monkeypatch):
    def broken(pattern, path, options):
        Path(path).write_text("half a drawing")
        raise RuntimeError("disk on fire")

    monkeypatch.setattr(writers, "write_svg", broken)
    out = tmp_path / "out" / "cyl"
    with pytest.raises(RuntimeError, match="disk on fire"):
        write_pattern(cylinder_pattern(2), out, Options())
    assert not out.exists()
    assert list((tmp_path / "out").iterdir()) == []


def test_failing_writer_keeps_earlier_results(tmp_path, monkeypatch):
    write_pattern(cylinder_pattern(2), tmp_path, Options())
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    monkeypatch.setattr(writers, "write_dxf", lambda *a: (_ for _ in ()).throw(OSError("full")))
    with pytest.raises(OSError):
        write_pattern(cylinder_pattern(3), tmp_path, Options())
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before


def test_atomic_output_replaces_only_on_success(tmp_path):
    target = tmp_path / "a.txt"
    atomic_write_text(target, "old")
    with pytest.raises(ValueError):
        with atomic_output(target) as tmp:
            tmp.write_text("new")
            raise ValueError
    assert target.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["a.txt"]
    with replace_together([tmp_path / "b", tmp_path / "c"]) as (b, c):
        b.write_text("b")
        c.write_text("c")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.txt", "b", "c"]


@pytest.mark.parametrize("allowance", [0.0, 3.0])
def test_acceptance_checker_passes_on_written_files(tmp_path, allowance):
    out = tmp_path / "cyl"
    # laid out for the allowance, as a run does: 5 between the cut lines
    write_pattern(cylinder_pattern(3, gap=5.0 + 2 * allowance), out, Options(seam_allowance=allowance))
    checked = assert_check_passes(out, shared=True)
    assert checked.shared is None or "FAIL" not in checked.shared
    # the two seams between the three bands, one length on both sides
    (seams,) = checked.finding("seams")
    assert seams.status == "pass" and "2 shared boundaries, 0 unequal" in seams.message
