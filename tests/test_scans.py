"""Meshes, cross-sections and STEP: readers, slicing against closed forms, division of a body,
every bad input as exit 3 with one line, and fuzzing (only InputError escapes)."""

from __future__ import annotations

import struct
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from flatten_cli.cli import app
from flatten_cli.errors import InputError
from flatten_cli.meshes.slicing import MeshSlicer, chain_segments
from flatten_cli.readers import MeshInput, SectionsInput, read_input

from .checking import assert_check_passes
from .fuzzing import assert_reads_or_input_error, edited

ROOT = Path(__file__).resolve().parents[1]
runner = CliRunner()

CUBE_OBJ = """# a unit cube, quads, with texture and normal indices
mtllib cube.mtl
o cube
v 0 0 0
v 1 0 0
v 1 1 0
v 0 1 0
v 0 0 1
v 1 0 1
v 1 1 1
v 0 1 1
vt 0 0
vn 0 0 1
g bottom
usemtl skin
f 1/1/1 4/1/1 3/1/1 2/1/1
g sides
f 1//1 2//1 6//1 5//1
f 2/1 3/1 7/1 6/1
f -5 -6 -2 -1   # 4 3 7 8, relative indices
f 4 1 5 8
g top
s off
f 5 6 7 8
"""


def sphere_mesh(radius: float = 50.0, n: int = 80) -> tuple[np.ndarray, np.ndarray]:
    import pyvista as pv

    m = pv.Sphere(radius=radius, theta_resolution=2 * n, phi_resolution=n).triangulate()
    return np.array(m.points, float), np.array(m.faces).reshape(-1, 4)[:, 1:]


def flattened(mesh: Any, folder: Path, name: str, tolerance: float = 0.5, *args: str) -> tuple[Path, Path, dict]:
    """The mesh (a pyvista PolyData) saved as NAME.stl and run at the tolerance, with more options
    args: (its path, the run's output folder, its report)."""
    import json

    path = folder / f"{name}.stl"
    mesh.save(path)
    out = folder / "out"
    result = runner.invoke(app, ["run", str(path), "-o", str(out), "-t", str(tolerance), "--quiet", *args])
    assert result.exit_code == 0, result.output
    return path, out / name, json.loads((out / name / f"{name}.report.json").read_text())


def test_obj_quads_negative_indices_groups_comments(tmp_path: Path) -> None:
    path = tmp_path / "cube.obj"
    path.write_text(CUBE_OBJ)
    mesh = read_input(path)
    assert isinstance(mesh, MeshInput) and mesh.kind == "mesh"
    assert mesh.vertices.shape == (8, 3) and mesh.faces.shape == (12, 3)
    area = 0.5 * np.linalg.norm(np.cross(mesh.vertices[mesh.faces[:, 1]] - mesh.vertices[mesh.faces[:, 0]],
                                         mesh.vertices[mesh.faces[:, 2]] - mesh.vertices[mesh.faces[:, 0]]),
                                axis=1).sum()
    assert area == pytest.approx(6.0)
    # f -5 -6 -2 -1 after 8 vertices is the quad 4 3 7 8, fanned from its first corner
    assert sorted(map(tuple, np.sort(mesh.faces[6:8], axis=1).tolist())) == [(2, 3, 6), (3, 6, 7)]


@pytest.mark.parametrize("encoding", ["utf-16", "utf-16-be", "utf-8-sig", "latin-1"])
def test_obj_and_off_in_the_encodings_exporters_write(tmp_path: Path, encoding: str) -> None:
    # Windows editors save UTF-16 with a byte-order mark; old exporters name materials in Latin-1
    for name, text in (("cube.obj", CUBE_OBJ.replace("# a unit", "usemtl Terraindæk\n# a unit")),
                       ("cube.off", CUBE_OFF.replace("# a unit", "# Würfel, a unit"))):
        data = text.encode(encoding)
        if encoding == "utf-16-be":
            data = b"\xfe\xff" + data
        path = tmp_path / name
        path.write_bytes(data)
        mesh = read_input(path)
        assert isinstance(mesh, MeshInput) and mesh.faces.shape == (12, 3), (name, encoding)


CUBE_OFF = """# a unit cube, quads, with colours and comments as CGAL and Geomview write them
COFF
8 6 12  # vertices faces edges
0 0 0 255 0 0 255
1 0 0 255 0 0 255
1 1 0 255 0 0 255
0 1 0 255 0 0 255
0 0 1 255 0 0 255
1 0 1 255 0 0 255
1 1 1 255 0 0 255
0 1 1 255 0 0 255

4 0 3 2 1
4 4 5 6 7  0.5 0.5 0.5
4 0 1 5 4
4 1 2 6 5
4 2 3 7 6
4 3 0 4 7
"""


def test_off_quads_colours_comments(tmp_path: Path) -> None:
    path = tmp_path / "cube.off"
    path.write_text(CUBE_OFF)
    mesh = read_input(path)
    assert isinstance(mesh, MeshInput)
    assert mesh.vertices.shape == (8, 3) and mesh.faces.shape == (12, 3)
    e1 = mesh.vertices[mesh.faces[:, 1]] - mesh.vertices[mesh.faces[:, 0]]
    e2 = mesh.vertices[mesh.faces[:, 2]] - mesh.vertices[mesh.faces[:, 0]]
    normals = np.cross(e1, e2)
    assert 0.5 * np.linalg.norm(normals, axis=1).sum() == pytest.approx(6.0)
    centres = mesh.vertices[mesh.faces].mean(axis=1) - 0.5
    assert (np.einsum("ij,ij->i", normals, centres) > 0).all()  # the file's outward orientation kept
    # the top quad 4 5 6 7 fanned from its first corner; the colour after it is not a corner
    assert sorted(map(tuple, mesh.faces[2:4].tolist())) == [(4, 5, 6), (4, 6, 7)]


def test_stl_binary_and_ascii_agree(tmp_path: Path) -> None:
    v, f = sphere_mesh(10.0, 12)
    tri = v[f].astype("<f4")
    rec = np.zeros(len(f), dtype=[("n", "<f4", 3), ("c", "<f4", (3, 3)), ("a", "<u2")])
    rec["c"] = tri
    (tmp_path / "b.stl").write_bytes(b"\0" * 80 + struct.pack("<I", len(f)) + rec.tobytes())
    lines = ["solid s"] + ["facet normal 0 0 0\nouter loop\n" + "".join(f"vertex {x!r} {y!r} {z!r}\n"
                                                                      for x, y, z in t.tolist())
                           + "endloop\nendfacet" for t in tri.astype(float)] + ["endsolid s"]
    (tmp_path / "a.stl").write_text("\n".join(lines))
    a, b = read_input(tmp_path / "a.stl"), read_input(tmp_path / "b.stl")
    assert isinstance(a, MeshInput) and isinstance(b, MeshInput)
    assert len(a.faces) == len(b.faces) == len(f)
    np.testing.assert_allclose(np.sort(a.vertices, axis=0), np.sort(b.vertices, axis=0))


def test_sphere_sections_have_the_length_of_their_circles() -> None:
    v, f = sphere_mesh(50.0, 80)
    slicer = MeshSlicer(v, f, np.array([0.0, 0.0, 1.0]))
    for z in (-45.0, -10.0, 0.3, 33.3):
        (sec,) = slicer.sections(z)
        assert sec.closed
        r = np.sqrt(50.0**2 - z**2)
        # the inscribed polygon of the facets is shorter than the circle by at most its chord error
        assert 2 * np.pi * r * (1 - 2e-3) < sec.length <= 2 * np.pi * r
        np.testing.assert_allclose(sec.points[:, 2], z, atol=1e-9)


def test_chain_segments_orders_loops_and_open_chains() -> None:
    rng = np.random.default_rng(0)
    loop = rng.permutation(50)
    src = np.concatenate([loop, 100 + np.arange(9)])
    dst = np.concatenate([np.roll(loop, -1), 101 + np.arange(9)])
    order = rng.permutation(len(src))
    chains = chain_segments(src[order], dst[order], 200)
    assert sorted((len(c), closed) for c, closed in chains) == [(10, False), (50, True)]
    for nodes, closed in chains:
        if closed:
            k = int(np.flatnonzero(loop == nodes[0])[0])
            np.testing.assert_array_equal(nodes, np.roll(loop, -k))
        else:
            np.testing.assert_array_equal(nodes, 100 + np.arange(10))


def test_closed_cylinder_is_one_band_and_two_exact_caps(tmp_path: Path) -> None:
    import pyvista as pv

    can = pv.Cylinder(radius=30, height=100, resolution=90, capping=True).triangulate().subdivide(1, "linear")
    _, _, report = flattened(can, tmp_path, "can")
    ids = [s["id"] for s in report["stripes"]]
    assert ids == ["S01", "C1", "C2"]
    caps = [s for s in report["stripes"] if s["id"].startswith("C")]
    polygon = 0.5 * 90 * 30.0**2 * np.sin(2 * np.pi / 90)  # the 90-gon of the mesh
    for cap in caps:
        assert cap["area_flat"] == pytest.approx(polygon, rel=5e-3)  # the band's resampled last section
        assert cap["max_edge_strain"] < 1e-9
    assert report["surface"]["division"]["runs"][0]["ends"] == ["cap", "cap"]


def test_an_open_tube_has_no_caps(tmp_path: Path) -> None:
    import pyvista as pv

    tube = pv.Cylinder(radius=30, height=100, resolution=90, capping=False).triangulate().subdivide(1, "linear")
    _, _, report = flattened(tube, tmp_path, "tube")
    # its sections are loops, but they end on the mesh's own rims: nothing there to close
    assert report["surface"]["division"]["runs"][0]["ends"] == ["open", "open"]
    (band,) = report["stripes"]
    polygon = 90 * 2 * 30.0 * np.sin(np.pi / 90)  # the 90-gon's perimeter
    assert band["area_flat"] == pytest.approx(polygon * 100.0, rel=2e-3)
    assert band["max_deviation"] < 0.1 and band["max_edge_strain"] < 1e-9


def test_a_noisy_scan_keeps_its_tips_within_tolerance(tmp_path: Path) -> None:
    import pyvista as pv

    mesh = pv.ParametricEllipsoid(60, 40, 30, u_res=160, v_res=100).triangulate().clean()
    mesh.points = mesh.points + np.random.default_rng(1).normal(0.0, 0.05, mesh.points.shape)  # scanner noise
    _, _, report = flattened(mesh, tmp_path, "scan", 0.5, "--division", "sections")
    # the noise pokes beyond a tip's cut in islands outside the last loop: those are measured to
    # the band's last stripe beside them, not to the tip's disk 2 mm away (2.02 reported before)
    tips = [s for s in report["stripes"] if s["id"].startswith("C")]
    assert len(tips) == 2 and all(t["max_deviation"] <= 0.5 for t in tips)
    assert report["summary"]["within_tolerance"]


def test_a_cone_ends_in_a_fan_to_its_apex(tmp_path: Path) -> None:
    import pyvista as pv

    cone = pv.Cone(radius=40, height=100, resolution=360, capping=True).triangulate().subdivide(1, "linear")
    path, folder, report = flattened(cone, tmp_path, "cone")
    # a pointed tip is no dome: no tiny disk 0.2 tolerance below the apex, the band's stripe is a
    # cone itself, up to the sections' resampling (0.054 where the input's triangles are sampled finely
    # both ways, as the shared checker finds too: a tenth of the tolerance)
    assert report["surface"]["division"]["runs"][0]["ends"] == ["cap", "pole"]
    band = next(s for s in report["stripes"] if s["id"].startswith("S"))
    assert band["max_deviation"] < 0.06 and band["max_edge_strain"] < 1e-9
    assert [s["id"] for s in report["stripes"]] == ["S01", "C1"]
    assert_check_passes(folder, path, tolerance=0.5)


def test_sections_csv_reads_unequal_sections(tmp_path: Path) -> None:
    t1, t2 = np.linspace(0, 2 * np.pi, 40, endpoint=False), np.linspace(1, 1 + 2 * np.pi, 57, endpoint=False)
    rows = ["section,x,y,z"]
    rows += [f"0,{10 * np.cos(t):.6f},{10 * np.sin(t):.6f},0" for t in t1]
    rows += [f"1,{12 * np.cos(t):.6f},{12 * np.sin(t):.6f},5" for t in t2[::-1]]
    (tmp_path / "s.csv").write_text("\n".join(rows) + "\n")
    data = read_input(tmp_path / "s.csv")
    assert isinstance(data, SectionsInput) and data.closed == (True, True)
    assert [len(s) for s in data.sections] == [40, 57]


# ----------------------------------------------------------------------------- bad input

GOOD_OBJ = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"
SECTION = "section,x,y,z\n" + "".join(f"0,{np.cos(t):.4f},{np.sin(t):.4f},0\n" for t in np.linspace(0, 6, 8))


def _step_without_faces(path: Path) -> bytes:
    """A STEP file of two vertices and no face, written by OpenCASCADE."""
    from OCP.BRep import BRep_Builder
    from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeVertex
    from OCP.gp import gp_Pnt
    from OCP.TopoDS import TopoDS_Compound

    from .step_models import write_step

    comp = TopoDS_Compound()
    builder = BRep_Builder()
    builder.MakeCompound(comp)
    for x in (0.0, 1.0):
        builder.Add(comp, BRepBuilderAPI_MakeVertex(gp_Pnt(x, 0, 0)).Vertex())
    write_step(comp, path)
    return path.read_bytes()


BAD = [
    ("empty.obj", b"", "file is empty"),
    ("blank.obj", b"\n \n", "only blank lines"),
    ("novert.obj", b"f 1 2 3\n", "no vertices"),
    ("noface.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\n", "no faces"),
    ("range.obj", (GOOD_OBJ + "f 1 2 9\n").encode(), "line 5: face index '9' is out of range"),
    ("zero.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 0\n", "line 4: face index '0' is out of range"),
    ("nan.obj", b"v 0 0 0\nv 1 nan 0\nv 0 1 0\nf 1 2 3\n", "line 2: vertex 2 is not finite"),
    ("word.obj", b"v 0 0 0\nv 1 zero 0\nv 0 1 0\nf 1 2 3\n", "line 2: 'zero' is not a number"),
    ("short.obj", b"v 0 0\n", "line 1: a vertex needs 3 coordinates"),
    ("garbage.obj", b"\x00\x01\x02binary", "not a text file"),
    ("unknown.obj", b"v 0 0 0\nbanana 1 2\n", "line 2: unknown OBJ statement 'banana'"),
    ("same.obj", b"v 1 1 1\nv 1 1 1\nv 1 1 1\nf 1 2 3\n", "all 3 vertices are identical"),
    ("flat.obj", b"v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n", "zero area"),
    ("truncated.stl", b"\0" * 80 + struct.pack("<I", 10) + b"\0" * 100, "binary STL declares 10 triangles"),
    ("text.stl", b"hello", "not an STL file"),
    ("nan.stl", b"solid a\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 nan 0\nvertex 0 1 0\n"
                b"endloop\nendfacet\nendsolid a\n", "not finite"),
    ("bad.ply", b"ply\nformat ascii 1.0\nelement vertex 99999999\nproperty float x\nend_header\n1\n",
     "PLY element 'vertex' declares 99999999 records"),
    ("cut.ply", b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                b"property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n" + b"\0" * 36,
     "PLY element 'face' declares 1 records of at least 1 bytes (1 bytes) but only 0 bytes follow"),
    ("range.ply", b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
                  b"element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n",
     "PLY face 0 refers to vertex 7.0, but the file has vertices 0 to 2"),
    ("nan.ply", b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
                b"element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 nan 0\n0 1 0\n3 0 1 2\n",
     "PLY vertex 1 is not finite"),
    ("type.ply", b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float128 x\nend_header\n",
     "PLY header line 4 'property float128 x'"),
    ("text.ply", b"hello", "not a PLY file"),
    ("bad.vtp", b"<VTKFile type='PolyData'><oops", "not a VTK XML file"),
    ("grid.vtp", b'<VTKFile type="StructuredGrid"></VTKFile>', "not a VTK PolyData file"),
    ("offsets.vtp", b'<VTKFile type="PolyData"><PolyData><Piece NumberOfPoints="3" NumberOfPolys="1"><Points>'
                    b'<DataArray type="Float32" NumberOfComponents="3" format="ascii">0 0 0 1 0 0 0 1 0</DataArray>'
                    b'</Points><Polys><DataArray type="Int64" Name="connectivity" format="ascii">0 1 2</DataArray>'
                    b'<DataArray type="Int64" Name="offsets" format="ascii">99999999999</DataArray></Polys></Piece>'
                    b'</PolyData></VTKFile>', "Polys offsets do not rise from 0 to the connectivity's length 3"),
    ("index.vtp", b'<VTKFile type="PolyData"><PolyData><Piece NumberOfPoints="3" NumberOfPolys="1"><Points>'
                  b'<DataArray type="Float32" NumberOfComponents="3" format="ascii">0 0 0 1 0 0 0 1 0</DataArray>'
                  b'</Points><Polys><DataArray type="Int64" Name="connectivity" format="ascii">0 1 7</DataArray>'
                  b'<DataArray type="Int64" Name="offsets" format="ascii">3</DataArray></Polys></Piece>'
                  b'</PolyData></VTKFile>', "Polys refers to a point outside 0 to 2"),
    ("one.csv", SECTION.encode(), "only one section"),
    ("cols.csv", b"section,x,y\n0,1,2\n", "expected the header i,j,x,y,z"),
    ("word.csv", (SECTION + "1,1,abc,2\n").encode(), "line 10, column y: 'abc' is not a number"),
    ("nan.csv", (SECTION + "1,1,inf,2\n").encode(), "line 10, column y: inf is not a finite number"),
    ("few.csv", (SECTION + "1,1,1,1\n1,2,2,2\n").encode(), "has 2 distinct points"),
    ("nostep.step", b"hello, I am not STEP", "not a STEP file"),
    ("cut.stp", b"ISO-10303-21;\nHEADER;\nFILE_NAME(", "truncated"),
    ("holes.csv", b"i,j,x,y,z\n0,0,0,0,0\n0,1,1,0,0\n1,0,0,1,0\n", "grid has holes"),
    ("head.off", b"PLY\n3 1 0\n", "starts with 'PLY', not an OFF header"),
    ("short.off", b"OFF\n4 2 0\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 1 2\n", "declares 4 vertices and 2 faces but"),
    ("word.off", b"OFF\n3 1 0\n0 0 0\n1 x 0\n0 1 0\n3 0 1 2\n", "line 4: 'x' is not a number"),
    ("range.off", b"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n", "line 6: vertex index 3 is out of range"),
    ("corners.off", b"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n4 0 1 2\n", "face 1 has 4 corners and 3 numbers"),
    ("binary.off", b"OFF BINARY\n\0\0\0\3", "binary OFF is not supported"),
    ("shape.xyz", b"1 2 3", "unknown file type '.xyz'"),
]


@pytest.mark.parametrize(("name", "data", "expected"), BAD, ids=[b[0] for b in BAD])
def test_bad_input_exit_3_one_line_no_outputs(tmp_path: Path, name: str, data: bytes, expected: str) -> None:
    path = tmp_path / name
    path.write_bytes(data)
    out = tmp_path / "out"
    result = runner.invoke(app, ["run", str(path), "-o", str(out), "--quiet"])
    assert result.exit_code == 3, result.output
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and str(path) in lines[0], result.stderr
    assert expected in lines[0], lines[0]
    assert "Traceback" not in result.output
    assert not out.exists() or not any(p.is_file() and p.suffix != ".json" for p in out.rglob("*"))


def test_step_without_surfaces(tmp_path: Path) -> None:
    path = tmp_path / "points.step"
    _step_without_faces(path)
    with pytest.raises(InputError, match="holds no surfaces"):
        read_input(path)


def test_info_for_every_kind() -> None:
    for name, kind in (("pebble.ply", "kind: mesh"), ("shoe_last.csv", "kind: sections"),
                       ("hull_panel.step", "kind: step")):
        result = runner.invoke(app, ["info", str(ROOT / "sample_surfaces" / name)])
        assert result.exit_code == 0, result.output
        assert kind in result.output and "Gaussian curvature" in result.output
        assert "estimated stripes" in result.output and "bounding box" in result.output


def test_info_estimates_the_stripe_count_of_a_scan(tmp_path: Path) -> None:
    """The estimate integrates the curvature across the sections of every run: within 30 % of
    what a run at the same (default) tolerance gives."""
    import json
    import re

    pebble = str(ROOT / "sample_surfaces" / "pebble.ply")
    info = runner.invoke(app, ["info", pebble])
    found = re.search(r"estimated stripes at tolerance [\d.]+: about (\d+)", info.output)
    assert found, info.output
    result = runner.invoke(app, ["run", pebble, "-o", str(tmp_path), "--quiet"])
    assert result.exit_code == 0, result.output
    actual = json.loads((tmp_path / "pebble" / "pebble.report.json").read_text())["summary"]["stripe_count"]
    assert 0.7 * actual <= int(found.group(1)) <= 1.3 * actual


# ----------------------------------------------------------------------------- fuzzing

FUZZ = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@FUZZ
@given(data=st.binary(max_size=800), suffix=st.sampled_from([".obj", ".off", ".stl", ".ply", ".vtp", ".csv", ".step"]))
def test_random_bytes_only_input_error(data: bytes, suffix: str) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"x{suffix}"
        path.write_bytes(data)
        assert_reads_or_input_error(path)


def ply_bytes(fmt: str, vertices: np.ndarray, polygons: list[list[int]], extra: bool = True) -> bytes:
    """A PLY file written by hand: vertices with a colour, polygons, and (with extra) an element
    before and after them that a reader must skip, one of them with list properties."""
    order = {"binary_little_endian": "<", "binary_big_endian": ">"}.get(fmt, "")
    # a Latin-1 comment, and a comment line without its keyword as Blender 2.47 wrote them
    head = [f"ply\nformat {fmt} 1.0\ncomment made by the tests in Würzburg\nCreated by Blender3D 247 - source file:"]
    if extra:
        head.append("element material 2\nproperty list uchar float32 rgb\nproperty int16 id")
    head.append(f"element vertex {len(vertices)}\nproperty double x\nproperty float32 y\nproperty uchar red\n"
                "property float z")
    head.append(f"element face {len(polygons)}\nproperty ushort flags\nproperty list uint8 int32 vertex_indices")
    if extra:
        head.append("element edge 1\nproperty int vertex1\nproperty list char uint path\nproperty int vertex2")
    header = ("\n".join(head) + "\nend_header\n").encode("latin-1")
    material = [([0.5, 0.25, 1.0], 7), ([], 8)]
    if not order:
        rows = [" ".join([str(len(c))] + [repr(x) for x in c] + [str(i)]) for c, i in material] if extra else []
        rows += [f"{x!r} {y!r} 200 {z!r}" for x, y, z in vertices.tolist()]
        rows += [" ".join(["1", str(len(p))] + [str(k) for k in p]) for p in polygons]
        rows += ["0 2 5 6 1"] if extra else []
        return header + ("\n".join(rows) + "\n").encode()
    parts = []
    if extra:
        for c, i in material:
            parts += [struct.pack(order + "B", len(c)), np.asarray(c, order + "f4").tobytes(),
                      struct.pack(order + "h", i)]
    rec = np.zeros(len(vertices), dtype=[("x", order + "f8"), ("y", order + "f4"), ("r", "u1"), ("z", order + "f4")])
    rec["x"], rec["y"], rec["z"], rec["r"] = vertices[:, 0], vertices[:, 1], vertices[:, 2], 200
    parts.append(rec.tobytes())
    for p in polygons:
        parts += [struct.pack(order + "HB", 1, len(p)), np.asarray(p, order + "i4").tobytes()]
    if extra:
        parts.append(struct.pack(order + "ib2Ii", 0, 2, 5, 6, 1))
    return header + b"".join(parts)


CUBE_V = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]], float)
# five quads and the top split into two triangles: list lengths change from record to record
CUBE_POLYS = [[0, 3, 2, 1], [0, 1, 5, 4], [1, 2, 6, 5], [2, 3, 7, 6], [3, 0, 4, 7], [4, 5, 6], [4, 6, 7]]
CUBE_TRIS = [[0, 3, 2], [0, 2, 1], [0, 1, 5], [0, 5, 4], [1, 2, 6], [1, 6, 5], [2, 3, 7], [2, 7, 6], [3, 0, 4],
             [3, 4, 7], [4, 5, 6], [4, 6, 7]]
PLY_FORMATS = ("ascii", "binary_little_endian", "binary_big_endian")


@pytest.mark.parametrize("fmt", PLY_FORMATS)
@pytest.mark.parametrize("extra", [False, True])
def test_ply_every_encoding_mixed_polygons_and_skipped_elements(tmp_path: Path, fmt: str, extra: bool) -> None:
    path = tmp_path / "cube.ply"
    path.write_bytes(ply_bytes(fmt, CUBE_V, CUBE_POLYS, extra))
    mesh = read_input(path)
    assert isinstance(mesh, MeshInput)
    np.testing.assert_array_equal(mesh.vertices, CUBE_V)
    np.testing.assert_array_equal(mesh.faces, CUBE_TRIS)


def _alternating_polygons(count: int, vertices: int) -> list[list[int]]:
    """Triangles, quads and pentagons in turn, so no two neighbouring faces have one layout."""
    rng = np.random.default_rng(count)
    return [rng.choice(vertices, size=3 + k % 3, replace=False).tolist() for k in range(count)]


def _fans(polygons: list[list[int]]) -> np.ndarray:
    return np.array([[p[0], p[i], p[i + 1]] for p in polygons for i in range(1, len(p) - 1)])


def test_the_ply_record_walk_was_built() -> None:
    from flatten_cli.readers import ply

    assert ply._walk_records is not None, "flatten_cli/readers/_ply_records.c was not compiled at install"


@pytest.mark.parametrize("fmt", PLY_FORMATS)
def test_ply_faces_that_change_layout_every_record_are_all_read(tmp_path: Path, fmt: str) -> None:
    """Past a few runs of equal lengths the faces are walked record by record (in C): the same
    triangles as the fan of every polygon, and a bad index still names its own face."""
    vertices = np.random.default_rng(1).random((40, 3))
    polygons = _alternating_polygons(300, len(vertices))
    path = tmp_path / "mixed.ply"
    path.write_bytes(ply_bytes(fmt, vertices, polygons))
    mesh = read_input(path)
    assert isinstance(mesh, MeshInput)
    expected = _fans(polygons)
    assert len(mesh.faces) == len(expected)
    np.testing.assert_array_equal(np.unique(mesh.faces, axis=0), np.unique(expected, axis=0))
    polygons[250][1] = 99
    path.write_bytes(ply_bytes(fmt, vertices, polygons))
    with pytest.raises(InputError, match="PLY face 250 refers to vertex 99"):
        read_input(path)
    data = ply_bytes(fmt, vertices, polygons, extra=False)
    path.write_bytes(data[: len(data) - 40])
    with pytest.raises(InputError, match="truncated|cut short"):
        read_input(path)


@pytest.mark.parametrize("binary", [True, False])
@pytest.mark.parametrize("shape", ["sphere", "cube"])
def test_ply_written_by_pyvista_reads_back(tmp_path: Path, binary: bool, shape: str) -> None:
    import pyvista as pv

    mesh = pv.Sphere(theta_resolution=16, phi_resolution=9) if shape == "sphere" else pv.Cube().clean()
    path = tmp_path / "m.ply"
    mesh.save(path, binary=binary)
    got = read_input(path)
    assert isinstance(got, MeshInput)
    np.testing.assert_array_equal(got.vertices, np.asarray(mesh.points, np.float64))
    polys = np.asarray(mesh.faces).reshape(-1, 5 if shape == "cube" else 4)[:, 1:]
    if shape == "cube":  # quads fanned from their first corner
        polys = np.stack([polys[:, [0, 1, 2]], polys[:, [0, 2, 3]]], axis=1).reshape(-1, 3)
    np.testing.assert_array_equal(got.faces, polys)


@pytest.mark.parametrize("name", ["pebble.ply", "truth/hull_panel.ply", "truth/shoe_last.ply"])
def test_ply_samples_read_as_vtk_reads_them(name: str) -> None:
    import pyvista as pv

    path = ROOT / "sample_surfaces" / name
    ref = pv.read(path)
    got = read_input(path)
    assert isinstance(got, MeshInput)
    np.testing.assert_array_equal(got.vertices, np.asarray(ref.points, np.float64))
    np.testing.assert_array_equal(got.faces, np.asarray(ref.faces).reshape(-1, 4)[:, 1:])


def _valid_bytes(kind: str, tmp: Path) -> bytes:
    if kind == "ply_vtk":
        import pyvista as pv

        pv.Sphere(theta_resolution=8, phi_resolution=5).save(tmp / "s.ply", binary=True)
        return (tmp / "s.ply").read_bytes()
    if kind.startswith("ply_"):
        fmt = {"ply_ascii": "ascii", "ply_le": "binary_little_endian", "ply_be": "binary_big_endian"}[kind]
        return ply_bytes(fmt, CUBE_V, CUBE_POLYS)
    if kind == "obj":
        return CUBE_OBJ.encode()
    if kind == "sections":
        return (SECTION + SECTION.split("\n", 1)[1].replace("0,", "1,", 1).replace("\n0,", "\n1,")).encode()
    v, f = sphere_mesh(5.0, 6)
    if kind == "stl":
        rec = np.zeros(len(f), dtype=[("n", "<f4", 3), ("c", "<f4", (3, 3)), ("a", "<u2")])
        rec["c"] = v[f]
        return b"\0" * 80 + struct.pack("<I", len(f)) + rec.tobytes()
    import pyvista as pv
    import vtk

    faces = np.hstack([np.full((len(f), 1), 3), f]).ravel()
    path = tmp / "m.vtp"
    writer = vtk.vtkXMLPolyDataWriter()
    writer.SetInputData(pv.PolyData(v, faces))
    writer.SetFileName(str(path))
    if kind == "vtp_ascii":
        writer.SetDataModeToAscii()
    elif kind == "vtp_raw":  # appended raw bytes, uncompressed
        writer.SetDataModeToAppended()
        writer.EncodeAppendedDataOff()
        writer.SetCompressorTypeToNone()
    elif kind == "vtp_lz4":  # appended raw bytes, LZ4 blocks
        writer.SetDataModeToAppended()
        writer.EncodeAppendedDataOff()
        writer.SetCompressorTypeToLZ4()
    else:  # inline base64, zlib blocks
        writer.SetDataModeToBinary()
        writer.SetCompressorTypeToZLib()
    writer.Write()
    return path.read_bytes()


NEAR_VALID_KINDS = ["obj", "sections", "stl", "ply_ascii", "ply_le", "ply_be", "ply_vtk", "vtp_ascii", "vtp_raw",
                    "vtp_zlib", "vtp_lz4"]


@pytest.mark.parametrize("kind", NEAR_VALID_KINDS)
def test_near_valid_bases_read(kind: str, tmp_path: Path) -> None:
    path = tmp_path / f"m.{'csv' if kind == 'sections' else kind.split('_')[0]}"
    path.write_bytes(_valid_bytes(kind, tmp_path))
    read_input(path)


@settings(FUZZ, max_examples=200)
@given(
    # ply is read without VTK; vtp reaches VTK only after its sizes, offsets and indices are checked
    st.sampled_from(NEAR_VALID_KINDS),
    st.lists(st.tuples(st.sampled_from(["flip", "cut", "insert"]), st.floats(0.0, 1.0),
                       st.binary(min_size=1, max_size=6)
                       | st.sampled_from([b"9", b"-1", b"nan", b" ", b"/", b"\n", b"f 1 2 99\n"])),
             min_size=1, max_size=4),
)
def test_near_valid_files_only_input_error(kind: str, edits: list[tuple[str, float, bytes]]) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        data = edited(_valid_bytes(kind, Path(tmp)), edits)
        suffix = ".csv" if kind == "sections" else f".{kind.split('_')[0]}"
        path = Path(tmp) / f"near{suffix}"
        path.write_bytes(data)
        assert_reads_or_input_error(path)
