"""`flatten check`: good runs of every input kind pass; a run broken in one way fails (exit 1) on
the line that says so; a folder or input it cannot read is exit 3 with one line, no traceback."""

from __future__ import annotations

import json
import re
import shutil
import time
from pathlib import Path

import ezdxf
import numpy as np
import pytest
from typer.testing import CliRunner

from flatten_cli.check import Boundary, check_run, outline_loops, read_dxf_loops, read_stripes, seam_lengths
from flatten_cli.cli import app

ROOT = Path(__file__).resolve().parents[1]
SAMPLES = ROOT / "sample_surfaces"
runner = CliRunner()


def flatten(sample: Path, out: Path, tolerance: float, *extra: str) -> Path:
    """Run the sample into out/ and return the run's folder."""
    result = runner.invoke(app, ["run", str(sample), "-o", str(out), "-t", str(tolerance), "--quiet", *extra])
    assert result.exit_code == 0, result.output
    return out / sample.stem


def check(folder: Path, *args: str):
    return runner.invoke(app, ["check", str(folder), "--samples", "20000", *args])


def lines(result, status: str) -> list[str]:
    return [line for line in result.stdout.splitlines() if line.startswith(status + " ")]


def assert_passes(result) -> None:
    assert result.exit_code == 0, result.output
    assert not lines(result, "FAIL")
    assert re.fullmatch(r"\d+ passed, 0 failed", result.stdout.splitlines()[-1])


def assert_fails_on(result, words: str) -> None:
    """Exit 1, and a FAIL line holding these words."""
    assert result.exit_code == 1, result.output
    assert any(words in line for line in lines(result, "FAIL")), result.stdout
    assert re.fullmatch(r"\d+ passed, [1-9]\d* failed", result.stdout.splitlines()[-1])


@pytest.fixture(scope="module")
def sphere_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return flatten(SAMPLES / "sphere.npz", tmp_path_factory.mktemp("sphere"), 1.0)


@pytest.fixture()
def broken(sphere_run: Path, tmp_path: Path) -> Path:
    """A copy of the sphere's run, to break."""
    return Path(shutil.copytree(sphere_run, tmp_path / "sphere"))


# ----------------------------------------------------------------------------- good runs


def test_a_grid_run_passes_every_check(sphere_run: Path) -> None:
    result = check(sphere_run, "--surface", str(SAMPLES / "sphere.npz"))
    assert_passes(result)
    passed = "\n".join(lines(result, "PASS"))
    for words in ("isometric", "no folded triangles", "one simple polygon", "no two pieces overlap",
                  "seams of equal length", "DXF OUTLINE polylines are the flat pieces", "inside a CUT",
                  "SVG sized in real units", "stripe_count 12", "surface -> stripes", "stripes -> surface",
                  "report's max_deviation"):
        assert words in passed, words
    # 11 latitude seams between 12 bands, each the same length on both sides
    assert "11 shared boundaries, 0 unequal" in passed


def test_a_mesh_run_passes(tmp_path: Path) -> None:
    run = flatten(SAMPLES / "pebble.ply", tmp_path, 0.5)
    assert_passes(check(run, "--surface", str(SAMPLES / "pebble.ply")))


def test_stray_points_of_a_mesh_file_are_no_part_of_its_surface(tmp_path: Path) -> None:
    """A file's vertices that no face uses (CAD and scan exports carry them) are not measured."""
    import pyvista as pv

    ball = pv.Sphere(radius=50.0, theta_resolution=24, phi_resolution=16).triangulate()
    faces = ball.faces.reshape(-1, 4)[:, 1:]
    stray = np.array([[0.0, 0.0, 500.0]])
    path = tmp_path / "ball.obj"
    path.write_text("".join(f"v {x:.9g} {y:.9g} {z:.9g}\n" for x, y, z in np.vstack([ball.points, stray]))
                    + "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in faces))
    run = flatten(path, tmp_path / "out", 1.0)
    assert_passes(check(run, "--surface", str(path)))


def test_a_sections_run_passes(tmp_path: Path) -> None:
    """Cross-sections have no triangulation to measure against: said in one line, and measured
    against a mesh of the same last when one is given. (One run: the sections' smoothing splines
    take most of its time, whatever the tolerance.)"""
    run = flatten(SAMPLES / "shoe_last.csv", tmp_path, 0.5)
    result = check(run, "--surface", str(SAMPLES / "shoe_last.csv"))
    assert_passes(result)
    (info,) = [line for line in lines(result, "INFO") if "deviation not measured" in line]
    assert "cross-sections" in info and "--surface" in info
    result = check(run, "--surface", str(SAMPLES / "truth" / "shoe_last.ply"))
    assert_passes(result)
    assert len([line for line in lines(result, "PASS") if "deviation from shoe_last.ply" in line]) == 2


@pytest.mark.parametrize("sample", ["saddle.vts", "cone.csv", "hull_panel.step"])
def test_other_input_kinds_pass(sample: str, tmp_path: Path) -> None:
    if sample.endswith(".step"):
        pytest.importorskip("OCP")
    run = flatten(SAMPLES / sample, tmp_path, 0.5)
    result = check(run, "--surface", str(SAMPLES / sample))
    assert_passes(result)
    assert len([line for line in lines(result, "PASS") if "deviation from" in line]) == 2


def test_the_surface_and_tolerance_default_to_the_reports(sphere_run: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    report = json.loads((sphere_run / "sphere.report.json").read_text())
    monkeypatch.chdir(ROOT)  # where the report's relative input path leads
    assert report["input"] == "sample_surfaces/sphere.npz" or Path(report["input"]).is_file()
    result = check(sphere_run)
    assert_passes(result)
    assert any("the report's input" in line for line in lines(result, "INFO"))
    assert any("within tolerance 1 " in line for line in lines(result, "PASS"))
    # a tighter tolerance than the run's fails the deviation, both ways
    tight = check(sphere_run, "-t", "0.5")
    assert_fails_on(tight, "surface -> stripes max")
    assert_fails_on(tight, "stripes -> surface max")


def test_flavours_and_an_allowance_pass(tmp_path: Path) -> None:
    """ASTM (numbered layers, a block per piece, R12: no $INSUNITS) with a seam allowance: every
    CUT line contains its OUTLINE, and no two cut lines overlap."""
    run = flatten(SAMPLES / "sphere.npz", tmp_path, 1.0, "--dxf-flavor", "astm", "--seam-allowance", "5")
    result = check(run, "--surface", str(SAMPLES / "sphere.npz"))
    assert_passes(result)
    assert any("R12 has no $INSUNITS" in line for line in lines(result, "INFO"))
    assert any("no two CUT lines overlap" in line for line in lines(result, "PASS"))


@pytest.mark.parametrize("flavor", ["r2010", "r12", "astm"])
def test_the_dxf_reader_reads_what_ezdxf_reads(flavor: str, tmp_path: Path) -> None:
    """flatten check reads the DXF's group codes itself (ezdxf builds every entity, slowly): the
    same OUTLINE and CUT polylines as ezdxf's, ASTM blocks through their inserts included."""
    run = flatten(SAMPLES / "cylinder.npz", tmp_path, 0.5, "--dxf-flavor", flavor, "--seam-allowance", "4")
    path = run / "cylinder.dxf"
    mine = read_dxf_loops(path)
    doc = ezdxf.readfile(path)
    names = {"OUTLINE": "14", "CUT": "1"} if flavor == "astm" else {"OUTLINE": "OUTLINE", "CUT": "CUT"}
    theirs: dict[str, list[np.ndarray]] = {"OUTLINE": [], "CUT": []}
    for entity in doc.modelspace():
        for e in entity.virtual_entities() if entity.dxftype() == "INSERT" else [entity]:
            kind = {v: k for k, v in names.items()}.get(e.dxf.layer)
            if kind and e.dxftype() == "LWPOLYLINE":
                theirs[kind].append(np.asarray(e.get_points("xy")))
            elif kind and e.dxftype() == "POLYLINE":
                theirs[kind].append(np.asarray([tuple(p)[:2] for p in e.points()]))
    for kind in ("OUTLINE", "CUT"):
        assert len(mine.loops[kind]) == len(theirs[kind]) >= 1
        for a, b in zip(mine.loops[kind], theirs[kind], strict=True):
            np.testing.assert_array_equal(a, b)
    assert all(mine.closed["OUTLINE"]) and all(mine.closed["CUT"])
    assert (mine.version, mine.insunits) == (doc.dxfversion, 4 if flavor == "r2010" else None)


def test_a_run_without_an_svg_checks_the_rest(broken: Path) -> None:
    (broken / "sphere.svg").unlink()
    result = check(broken, "--surface", str(SAMPLES / "sphere.npz"))
    assert_passes(result)
    assert any("sphere.svg not written" in line for line in lines(result, "INFO"))


# ----------------------------------------------------------------------------- broken runs


def _edit_obj(folder: Path, edit) -> None:
    path = folder / "sphere.stripes.obj"
    text = path.read_text().splitlines()
    path.write_text("\n".join(edit(text)) + "\n")


def test_one_flat_vertex_moved_fails_the_isometry(broken: Path) -> None:
    def move(text: list[str]) -> list[str]:
        k = [i for i, line in enumerate(text) if line.startswith("vt ")][200]
        _, u, v = text[k].split()
        text[k] = f"vt {float(u) + 0.5!r} {v}"
        return text

    _edit_obj(broken, move)
    result = check(broken, "--surface", str(SAMPLES / "sphere.npz"))
    assert_fails_on(result, "isometric")
    # the 3D surface is untouched: the deviation still passes
    assert len([line for line in lines(result, "PASS") if "deviation from" in line]) == 2


def test_a_dxf_outline_scaled_by_one_percent_fails(broken: Path) -> None:
    path = broken / "sphere.dxf"
    doc = ezdxf.readfile(path)
    outline = list(doc.modelspace().query('LWPOLYLINE[layer=="OUTLINE"]'))[3]
    xy = np.asarray(outline.get_points("xy"))
    centre = xy.mean(axis=0)
    outline.set_points((centre + 1.01 * (xy - centre)).tolist(), format="xy")
    doc.saveas(path)
    result = check(broken)
    assert_fails_on(result, "DXF OUTLINE polylines are the flat pieces")
    assert not any("isometric" in line for line in lines(result, "FAIL"))


def test_a_report_understating_the_deviation_fails(broken: Path) -> None:
    path = broken / "sphere.report.json"
    report = json.loads(path.read_text())
    report["summary"]["max_deviation"] /= 10
    path.write_text(json.dumps(report))
    assert_fails_on(check(broken, "--surface", str(SAMPLES / "sphere.npz")), "report's max_deviation")


def test_a_report_missing_a_piece_fails(broken: Path) -> None:
    path = broken / "sphere.report.json"
    report = json.loads(path.read_text())
    del report["stripes"][4]
    path.write_text(json.dumps(report))
    assert_fails_on(check(broken), "report lists each piece once")


def test_two_pieces_overlapping_fail(broken: Path) -> None:
    """One piece's flat vertices moved onto another's (the same shift for all: still isometric)."""
    def overlap(text: list[str]) -> list[str]:
        group = np.cumsum([line.startswith("g ") for line in text])
        vt = np.array([line.startswith("vt ") for line in text])
        uv = np.array([[float(x) for x in line.split()[1:]] if line.startswith("vt ") else [0.0, 0.0]
                       for line in text])
        first, second = (vt & (group == k) for k in (3, 4))
        shift = uv[first].mean(axis=0) - uv[second].mean(axis=0)
        for k in np.flatnonzero(second):
            text[k] = f"vt {uv[k, 0] + shift[0]:.15g} {uv[k, 1] + shift[1]:.15g}"
        return text

    _edit_obj(broken, overlap)
    result = check(broken)
    assert_fails_on(result, "no two pieces overlap")
    assert lines(result, "PASS")[0].startswith("PASS isometric")


SHEETS_CORNERS = [(0, 0, 0), (10, 0, 0), (10, 10, 0), (0, 10, 0), (5, -3, 0.01), (17, -3, 0.01), (17, 7, 0.01),
                  (5, 7, 0.01)]


def two_sheets(folder: Path) -> Path:
    """Two squares 0.01 apart (a thin lip's two sheets): the bottom side of one runs through the middle
    of the other's left side, whose middle is 2 from the first's outline."""
    path = folder / "sheets.obj"
    path.write_text("".join(f"v {x} {y} {z}\n" for x, y, z in SHEETS_CORNERS) + "f 1 2 3\nf 1 3 4\nf 5 6 7\nf 5 7 8\n")
    return path


def test_outlines_of_two_sheets_a_hair_apart_fail_as_a_seam_of_two_lengths(tmp_path: Path,
                                                                           monkeypatch: pytest.MonkeyPatch) -> None:
    """Two sheets as the run would leave them without cutting the outline edges that pass each other
    short: a check by samples takes what lies within a twentieth of the tolerance for a seam, 10 on
    one side, 0 on the other."""
    from flatten_cli.meshes import flatten as mesh_flatten

    monkeypatch.setattr(mesh_flatten, "_even_seams", lambda points, pieces, tolerance: (
        points, pieces, mesh_flatten._seam_table(points, pieces, tolerance)))
    run = flatten(two_sheets(tmp_path), tmp_path / "out", 1.0, "--division", "facets")
    result = check(run)
    assert_fails_on(result, "outlines within a twentieth of the tolerance")
    assert not any("seams of equal length" in line for line in lines(result, "FAIL"))  # (they share no point)


def test_max_strain_measures_principal_stretches(broken: Path) -> None:
    """The sheet drawn 2 % small: not isometric, but within a strain of 3 % (and not of 1 %)."""
    def shrink(text: list[str]) -> list[str]:
        return [f"vt {0.98 * float(line.split()[1])!r} {0.98 * float(line.split()[2])!r}"
                if line.startswith("vt ") else line for line in text]

    _edit_obj(broken, shrink)
    assert_fails_on(check(broken), "isometric")
    loose = check(broken, "--max-strain", "0.03")
    assert any("principal stretches within 1 +- 0.03 (max strain 0.02" in line for line in lines(loose, "PASS"))
    assert_fails_on(check(broken, "--max-strain", "0.01"), "principal stretches within 1 +- 0.01")


# ----------------------------------------------------------------------------- unreadable


def test_a_missing_folder_is_exit_3_in_one_line(tmp_path: Path) -> None:
    result = check(tmp_path / "nope")
    assert result.exit_code == 3
    (line,) = [line for line in result.stderr.splitlines() if line.strip()]
    assert "nope" in line and "no such folder" in line
    assert "Traceback" not in result.output


def test_a_folder_without_a_run_is_exit_3(tmp_path: Path) -> None:
    result = check(tmp_path)
    assert result.exit_code == 3 and "NAME.stripes.obj" in result.stderr


def test_a_broken_obj_line_is_exit_3_naming_the_line(broken: Path) -> None:
    def garble(text: list[str]) -> list[str]:
        k = [i for i, line in enumerate(text) if line.startswith("f ")][10]
        text[k] = "f 1/1 2/2 three/3"
        return text

    _edit_obj(broken, garble)
    result = check(broken)
    assert result.exit_code == 3
    assert re.search(r"sphere\.stripes\.obj: line \d+: 'f 1/1 2/2 three/3' is not", result.stderr)
    assert "Traceback" not in result.output


@pytest.mark.parametrize("what", ["report", "surface"])
def test_an_unreadable_report_or_surface_is_exit_3(broken: Path, tmp_path: Path, what: str) -> None:
    if what == "report":
        (broken / "sphere.report.json").write_text("{not json")
        result = check(broken)
        assert "sphere.report.json: line 1" in result.stderr
    else:
        bad = tmp_path / "surface.npz"
        bad.write_bytes(b"not a zip file")
        result = check(broken, "--surface", str(bad))
        assert "surface.npz" in result.stderr
    assert result.exit_code == 3 and "Traceback" not in result.output
    assert len([line for line in result.stderr.splitlines() if line.strip()]) == 1


# ----------------------------------------------------------------------------- the parts


def test_a_pinched_outline_is_not_simple(tmp_path: Path) -> None:
    """Two triangles of one piece meeting at one corner: the boundary passes that corner twice."""
    obj = tmp_path / "bow.stripes.obj"
    obj.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv -1 0 0\nv 0 -1 0\ng P1\n"
                   "vt 0 0\nvt 1 0\nvt 0 1\nvt -1 0\nvt 0 -1\nf 1/1 2/2 3/3\nf 1/1 4/4 5/5\n")
    stripes = read_stripes(obj)
    from flatten_cli.check import boundary_of

    _, _, _, simple = outline_loops(stripes, boundary_of(stripes))
    assert simple.tolist() == [False]
    report = {"tolerance": 0.5, "units": "mm", "stripes": [{"id": "P1", "area_3d": 1.0, "area_flat": 1.0}],
              "summary": {"stripe_count": 1, "max_deviation": 0.0}}
    (tmp_path / "bow.report.json").write_text(json.dumps(report))
    findings = {f.check: f for f in check_run(tmp_path)}
    assert findings["outlines"].failed and "P1" in findings["outlines"].message
    assert not findings["isometry"].failed and not findings["folds"].failed


def _squares(n: int, split_every: int = 0, short: float = 0.0) -> tuple[np.ndarray, Boundary]:
    """A row of n unit squares, each its own piece (two triangles, counter-clockwise); with
    split_every, every such piece's left side is cut into 4 edges through the same points; with
    short, the last piece's left side stops that much below the top (a seam that does not match)."""
    points, edges, piece = [], [], []
    for k in range(n):
        corners = np.array([[k, 0, 0], [k + 1, 0, 0], [k + 1, 1, 0], [k, 1 - (short if k == n - 1 else 0), 0]])
        base = len(points)
        points += corners.tolist()
        loop = [base, base + 1, base + 2, base + 3]
        if split_every and k % split_every == 0:
            inner = [[k, y, 0.0] for y in (0.75, 0.5, 0.25)]
            loop += list(range(len(points), len(points) + 3))
            points += inner
        edges += list(zip(loop, loop[1:] + loop[:1], strict=True))
        piece += [k] * len(loop)
    e = np.array(edges)
    return np.array(points, float), Boundary(vt=e, v=e, piece=np.array(piece))


def test_seam_lengths_agree_through_the_same_points() -> None:
    points, boundary = _squares(5, split_every=2)
    pairs, length = seam_lengths(points, boundary, reach=1e-9)
    shared = {tuple(p): x for p, x in zip(pairs.tolist(), length, strict=True)}
    assert shared == {(k, k + 1): pytest.approx(1.0) for k in range(4)} | \
        {(k + 1, k): pytest.approx(1.0) for k in range(4)}
    points, boundary = _squares(3, short=0.3)
    pairs, length = seam_lengths(points, boundary, reach=1e-9)
    shared = {tuple(p): x for p, x in zip(pairs.tolist(), length, strict=True)}
    assert shared[(0, 1)] == shared[(1, 0)] == pytest.approx(1.0)
    # the last piece's left side runs along 0.7 of its neighbour's right side, whose one edge's
    # midpoint lies on it: the two sides of that seam measure 1 and 0.7
    assert shared[(1, 2)] == pytest.approx(1.0) and shared[(2, 1)] == pytest.approx(0.7)


def test_seam_lengths_of_thousands_of_pieces_are_fast() -> None:
    points, boundary = _squares(4000, split_every=3)
    start = time.perf_counter()
    pairs, length = seam_lengths(points, boundary, reach=1e-9)
    assert time.perf_counter() - start < 2.0
    assert len(pairs) == 2 * 3999 and np.allclose(length, 1.0)


def test_a_seam_check_that_looks_at_six_edges_misses_a_long_one_beside_short_ones() -> None:
    from flatten_cli.check import seam_lengths_among_nearest

    # piece 0: a square 10 wide below y = 0, its left side cut into 0.05 steps; piece 1: a strip above
    # y = 0 whose lower side is cut into 0.1 steps. Both lie along the same 10 of y = 0.
    left = [(0.0, -y) for y in np.arange(0.0, 10.0, 0.05)]
    ring0 = left + [(0.0, -10.0), (10.0, -10.0), (10.0, 0.0)]
    lower = [(x, 0.0) for x in np.arange(0.0, 10.0 + 1e-9, 0.1)]
    ring1 = [lower[-1]] + lower[-2::-1] + [(0.0, 1.0), (10.0, 1.0)]
    points, edges, piece = [], [], []
    for k, ring in enumerate((ring0, ring1)):
        start = len(points)
        points += [(x, y, 0.0) for x, y in ring]
        edges += [(start + i, start + (i + 1) % len(ring)) for i in range(len(ring))]
        piece += [k] * len(ring)
    points, edges = np.array(points), np.array(edges)
    boundary = Boundary(edges, edges, np.array(piece))
    pairs, exact = seam_lengths(points, boundary, 0.01)
    got = dict(zip(map(tuple, pairs.tolist()), exact.tolist(), strict=True))
    assert got[(0, 1)] == pytest.approx(10.0) and got[(1, 0)] == pytest.approx(10.0)
    pairs, seen = seam_lengths_among_nearest(points, boundary, 0.01)
    got = dict(zip(map(tuple, pairs.tolist()), seen.tolist(), strict=True))
    assert got[(0, 1)] == pytest.approx(10.0)
    # piece 1's edges near x = 0 find six short edges of piece 0's side nearer than its long top edge's middle
    assert 0.2 < 10.0 - got[(1, 0)] < 9.0
