"""Grid readers: every format round-trips, the samples load, and every bad file is one InputError
that names the file (hypothesis: whatever the bytes, nothing else escapes)."""

from __future__ import annotations

import pickle
import tempfile
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from flatten_cli import readers
from flatten_cli.errors import InputError
from flatten_cli.readers import GridInput, read_input, register_reader, supported_suffixes, validate_grid

from .fuzzing import assert_reads_or_input_error, edited

SAMPLES = Path(__file__).resolve().parent.parent / "sample_surfaces"
MESH_SUFFIXES = (".obj", ".stl", ".ply", ".vtp", ".step", ".stp")


def small_grid(nv: int = 4, nu: int = 5) -> np.ndarray:
    """(nv, nu, 3) a doubly curved patch with non-round coordinates."""
    v, u = np.meshgrid(np.linspace(-1.0, 2.0, nv), np.linspace(0.0, 3.0, nu), indexing="ij")
    return np.stack([10.0 * u + 0.1 * v, 7.0 * v, u * u / 3.0 - v * v / 7.0 + 1e-3], axis=-1)


def csv_text(points: np.ndarray, order: np.ndarray | None = None) -> str:
    """`i,j,x,y,z` rows of (nv, nu, 3) points, in the given row order."""
    nv, nu = points.shape[:2]
    i, j = np.divmod(np.arange(nv * nu), nu)
    table = np.column_stack([i, j, points.reshape(-1, 3)])
    if order is not None:
        table = table[order]
    lines = [f"{int(a)},{int(b)},{x!r},{y!r},{z!r}" for a, b, x, y, z in table.tolist()]
    return "i,j,x,y,z\n" + "\n".join(lines) + "\n"


def write_npz(path: Path, points: np.ndarray, **extra: object) -> Path:
    np.savez_compressed(path, points=points, **extra)  # type: ignore[arg-type]
    return path


def write_npy(path: Path, points: np.ndarray) -> Path:
    np.save(path, points)
    return path


def write_csv(path: Path, points: np.ndarray) -> Path:
    order = np.random.default_rng(1).permutation(points.shape[0] * points.shape[1])
    path.write_text(csv_text(points, order))
    return path


def write_vts(path: Path, points: np.ndarray, units: str | None = "cm", mode: str = "Binary") -> Path:
    import pyvista as pv
    import vtk

    nv, nu = points.shape[:2]
    grid = pv.StructuredGrid()
    grid.points = points.reshape(-1, 3)
    grid.dimensions = (nu, nv, 1)
    if units:
        grid.field_data["units"] = np.array([units])
    writer = vtk.vtkXMLStructuredGridWriter()
    writer.SetFileName(str(path))
    writer.SetInputData(grid)
    getattr(writer, f"SetDataModeTo{mode}")()
    writer.Write()
    return path


WRITERS: dict[str, Callable[[Path, np.ndarray], Path]] = {
    ".npz": write_npz,
    ".npy": write_npy,
    ".csv": write_csv,
    ".vts": write_vts,
}


def error_of(path: Path) -> InputError:
    with pytest.raises(InputError) as info:
        read_input(path)
    message = str(info.value)
    assert message.startswith(str(path) + ": "), message
    assert "\n" not in message
    return info.value


# ----------------------------------------------------------------------------- round trips


@pytest.mark.parametrize("suffix", sorted(WRITERS))
def test_round_trip(tmp_path: Path, suffix: str) -> None:
    points = small_grid()
    path = WRITERS[suffix](tmp_path / f"grid{suffix}", points)
    grid = read_input(path)
    assert isinstance(grid, GridInput)
    assert grid.kind == "grid"
    assert grid.path == str(path)
    assert grid.points.dtype == np.float64 and grid.points.shape == (4, 5, 3)
    assert (grid.nv, grid.nu) == (4, 5)
    np.testing.assert_array_equal(grid.points, points)


def test_npz_keeps_parameters_and_units(tmp_path: Path) -> None:
    points = small_grid()
    u, v = np.linspace(0.0, 1.0, 5), np.array([0.0, 0.5, 2.0, 2.5])
    grid = read_input(write_npz(tmp_path / "g.npz", points, u=u, v=v, units="MM"))
    np.testing.assert_array_equal(grid.u, u)
    np.testing.assert_array_equal(grid.v, v)
    assert grid.units == "mm"
    assert read_input(write_npz(tmp_path / "h.npz", points)).units is None


@pytest.mark.parametrize("mode", ["Binary", "Ascii", "Appended"])
def test_vts_units_and_layouts(tmp_path: Path, mode: str) -> None:
    points = small_grid(3, 6)
    grid = read_input(write_vts(tmp_path / "g.vts", points, units="in", mode=mode))
    np.testing.assert_array_equal(grid.points, points)
    assert grid.units == "in"
    assert read_input(write_vts(tmp_path / "h.vts", points, units=None, mode=mode)).units is None


def test_npy_and_npz_suffixes_accept_each_other(tmp_path: Path) -> None:
    points = small_grid()
    np.save(tmp_path / "a.npy", points)
    (tmp_path / "a.npz").write_bytes((tmp_path / "a.npy").read_bytes())
    np.testing.assert_array_equal(read_input(tmp_path / "a.npz").points, points)
    write_npz(tmp_path / "b.npz", points)
    (tmp_path / "b.npy").write_bytes((tmp_path / "b.npz").read_bytes())
    np.testing.assert_array_equal(read_input(tmp_path / "b.npy").points, points)


def test_csv_any_order_blank_lines_crlf_bom(tmp_path: Path) -> None:
    points = small_grid(3, 4)
    order = np.arange(12)[::-1]
    text = csv_text(points, order).replace("\n", "  \r\n", 3).replace("\r\n", "\r\n\r\n", 1)
    path = tmp_path / "g.csv"
    path.write_bytes(b"\xef\xbb\xbf" + text.encode())
    np.testing.assert_array_equal(read_input(path).points, points)


@pytest.mark.parametrize("encoding", ["utf-16", "utf-16-be"])
def test_csv_saved_as_unicode_text_by_a_spreadsheet(tmp_path: Path, encoding: str) -> None:
    # "Unicode text" in a Windows spreadsheet is UTF-16 with a byte-order mark
    points = small_grid(3, 4)
    data = csv_text(points).replace("\n", "\r\n").encode(encoding)
    path = tmp_path / "g.csv"
    path.write_bytes((b"\xfe\xff" if encoding == "utf-16-be" else b"") + data)
    np.testing.assert_array_equal(read_input(path).points, points)


def test_csv_large_grid(tmp_path: Path) -> None:
    # 40 000 rows: parsed by numpy, not a Python loop per row.
    points = small_grid(200, 200)
    path = tmp_path / "big.csv"
    path.write_text(csv_text(points))
    np.testing.assert_array_equal(read_input(path).points, points)


def test_integer_points_become_float64(tmp_path: Path) -> None:
    ints = np.array([[[0, 0, 0], [1, 0, 0]], [[0, 1, 0], [1, 1, 1]]], dtype=np.int32)
    grid = read_input(write_npy(tmp_path / "i.npy", ints))
    assert grid.points.dtype == np.float64
    np.testing.assert_array_equal(grid.points, ints)


# ----------------------------------------------------------------------------- samples

# name: (shape, closed in u, closed in v)
SAMPLE_SHAPES = {
    "sphere.npz": ((181, 361, 3), True, False),
    "torus.npz": ((181, 361, 3), True, True),
    "cylinder.npz": ((41, 181, 3), True, False),
    "cone.csv": ((21, 361, 3), True, False),
    "saddle.vts": ((101, 101, 3), False, False),
    "fender.npz": ((81, 121, 3), False, False),
    "vase.npz": ((121, 241, 3), True, False),
}


@pytest.mark.parametrize("name", sorted(SAMPLE_SHAPES))
def test_samples_load(name: str) -> None:
    shape, closed_u, closed_v = SAMPLE_SHAPES[name]
    path = SAMPLES / name
    assert path.stat().st_size < 1.6e6
    grid = read_input(path)
    assert grid.points.shape == shape
    assert np.array_equal(grid.points[:, 0], grid.points[:, -1]) == closed_u
    assert np.array_equal(grid.points[0], grid.points[-1]) == closed_v
    if name.endswith(".npz"):
        assert grid.units == "mm"
        assert grid.u is not None and grid.u.shape == (shape[1],)
        assert grid.v is not None and grid.v.shape == (shape[0],)
    if name == "saddle.vts":
        assert grid.units == "mm"


def test_sample_geometry() -> None:
    sphere = read_input(SAMPLES / "sphere.npz")
    np.testing.assert_allclose(np.linalg.norm(sphere.points, axis=-1), 100.0, rtol=1e-14)
    assert np.all(sphere.points[0] == (0.0, 0.0, -100.0)) and np.all(sphere.points[-1] == (0.0, 0.0, 100.0))
    np.testing.assert_allclose(np.degrees(sphere.u[[0, -1]]), [0.0, 360.0])
    np.testing.assert_allclose(np.degrees(sphere.v[[0, -1]]), [-90.0, 90.0])

    torus = read_input(SAMPLES / "torus.npz").points
    ring = np.hypot(torus[..., 0], torus[..., 1])
    np.testing.assert_allclose(np.hypot(ring - 100.0, torus[..., 2]), 30.0, rtol=1e-12)
    assert np.ptp(ring, axis=1).max() < 1e-12  # each row is a circle about z
    assert np.ptp(torus[..., 2], axis=1).max() == 0.0

    cone = read_input(SAMPLES / "cone.csv").points
    radius = np.hypot(cone[..., 0], cone[..., 1])
    np.testing.assert_allclose(radius[[0, -1], 0], [80.0, 30.0])
    slant = np.hypot(np.diff(radius[:, 0]), np.diff(cone[:, 0, 2]))
    np.testing.assert_allclose(slant.sum(), 100.0)  # from s = 160 down to s = 60
    np.testing.assert_allclose(np.degrees(np.arctan2(-np.diff(radius[:, 0]), np.diff(cone[:, 0, 2]))), 30.0)

    saddle = read_input(SAMPLES / "saddle.vts").points
    np.testing.assert_allclose(saddle[..., 2], (saddle[..., 0] ** 2 - saddle[..., 1] ** 2) / 200.0)

    fender = read_input(SAMPLES / "fender.npz").points
    size = np.ptp(fender.reshape(-1, 3), axis=0)
    assert 380 < size[0] < 420 and 230 < size[1] < 270

    vase = read_input(SAMPLES / "vase.npz").points
    radius = np.hypot(vase[..., 0], vase[..., 1])
    assert radius.min() > 20.0 and np.ptp(vase[..., 2]) == pytest.approx(220.0)


# ----------------------------------------------------------------------------- bad input


def _npy_bytes(array: np.ndarray) -> bytes:
    import io

    buf = io.BytesIO()
    np.save(buf, array)
    return buf.getvalue()


def _npz_bytes(**arrays: object) -> bytes:
    import io

    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)  # type: ignore[arg-type]
    return buf.getvalue()


GOOD_CSV = csv_text(small_grid(2, 3))
BAD_POINTS = small_grid()
BAD_POINTS[2, 3, 1] = np.nan
LINE_GRID = np.stack([np.stack([np.linspace(0.0, 1.0, 5)] * 3, axis=-1)] * 4)  # every row the same line

# file name, bytes, what the message must say
BAD_FILES: list[tuple[str, bytes, str]] = [
    *[(f"empty{s}", b"", "file is empty") for s in (".npz", ".npy", ".csv", ".vts")],
    ("garbage.npz", b"\x00\x01garbage bytes", "not a NumPy .npy or .npz file"),
    ("garbage.npy", b"\x93NUMPY\x07\x00garbage", "cannot be read as an .npy array"),
    ("garbage.csv", b"\x80\x01\x02garbage", "not UTF-8 text"),
    ("odd.csv", b"\xff\xfe\x00\x01\x02", "starts as UTF-16 text but does not decode as it"),
    ("garbage.vts", b"\x00\x01 not xml", "not a VTK XML file"),
    ("pickle.npy", pickle.dumps({"points": [1, 2, 3]}), "pickled Python objects"),
    ("objects.npy", _npy_bytes(np.array([None, 1], dtype=object)), "allow_pickle=False"),
    ("truncated.npz", _npz_bytes(points=small_grid())[:200], "cannot be read as an .npz archive"),
    ("truncated.npy", _npy_bytes(small_grid())[:-8], "cannot be read as an .npy array"),
    (
        "nopoints.npz",
        _npz_bytes(xyz=small_grid()),
        "no array named 'points' in the .npz archive (found: xyz)",
    ),
    (
        "shape.npy",
        _npy_bytes(np.zeros((4, 5, 2))),
        "expected an array of shape (nv, nu, 3) with nv, nu >= 2, got",
    ),
    ("row.npy", _npy_bytes(small_grid(1, 5)), "got shape (1, 5, 3)"),
    ("flat.npy", _npy_bytes(small_grid().reshape(-1, 3)), "got shape (20, 3)"),
    ("strings.npy", _npy_bytes(np.full((2, 2, 3), "a")), "points must hold numbers"),
    ("nan.npz", _npz_bytes(points=BAD_POINTS), "points[2, 3] is not finite"),
    (
        "inf.npy",
        _npy_bytes(np.where(BAD_POINTS == BAD_POINTS, BAD_POINTS, np.inf)),
        "points[2, 3] is not finite",
    ),
    ("same.npy", _npy_bytes(np.ones((3, 4, 3))), "all 12 points are identical"),
    ("curve.npy", _npy_bytes(LINE_GRID), "spans no area"),
    ("u.npz", _npz_bytes(points=small_grid(), u=[0, 1, 1, 2, 3]), "u must be strictly increasing"),
    ("v.npz", _npz_bytes(points=small_grid(), v=[0, 1, 2]), "v must have shape (4,)"),
    ("unan.npz", _npz_bytes(points=small_grid(), u=[0, 1, np.nan, 2, 3]), "u[2] is not finite"),
    (
        "units.npz",
        _npz_bytes(points=small_grid(), units="ft"),
        "units must be one of mm, cm, m, in, got 'ft'",
    ),
    ("units2.npz", _npz_bytes(points=small_grid(), units=[1.0, 2.0]), "units must be one string"),
    (
        "columns.csv",
        b"a,b,x,y,z\n0,0,1,2,3\n",
        "line 1: expected the header i,j,x,y,z, found the columns a,b,x,y,z",
    ),
    ("noheader.csv", b"0,0,1,2,3\n0,1,1,2,3\n", "(no header line?)"),
    ("section.csv", b"section,x,y,z\n0,1,2,3\n", "only one section"),
    ("word.csv", (GOOD_CSV + "1,0,1.5,abc,3\n").encode(), "line 8, column y: 'abc' is not a number"),
    ("blankline.csv", (GOOD_CSV.replace("\n", "\n\n", 2) + "1,0,1,2,x\n").encode(), "line 10, column z"),
    ("empty_field.csv", b"i,j,x,y,z\n0,0,,1,1\n", "line 2, column x: empty field"),
    (
        "fields.csv",
        (GOOD_CSV + "1,0,1,2\n").encode(),
        "line 8: expected 5 comma-separated fields i,j,x,y,z, got 4",
    ),
    ("first.csv", b"i,j,x,y,z\n0,0,1,2,3,4\n", "line 2: expected 5 comma-separated fields i,j,x,y,z, got 6"),
    ("inf.csv", b"i,j,x,y,z\n0,0,1,2,3\n0,1,1,inf,3\n", "line 3, column y: inf is not a finite number"),
    ("fraction.csv", b"i,j,x,y,z\n0,0.5,1,2,3\n", "line 2: i and j must be whole numbers"),
    ("negative.csv", b"i,j,x,y,z\n-1,0,1,2,3\n", "line 2: i and j must be whole numbers"),
    ("start.csv", b"i,j,x,y,z\n1,1,1,2,3\n1,2,1,2,3\n", "grid indices must start at 0"),
    (
        "holes.csv",
        csv_text(small_grid(3, 4), np.r_[0:5, 6:12]).encode(),
        "grid has holes: (i, j) missing (1, 1)",
    ),
    ("duplicate.csv", (GOOD_CSV + "0,1,5,5,5\n").encode(), "duplicate cell (i, j) = (0, 1) on lines 3 and 8"),
    ("onlyheader.csv", b"i,j,x,y,z\n\n", "no data rows after the header"),
    ("blank.csv", b"\n  \n\n", "only blank lines"),
    ("same.csv", b"i,j,x,y,z\n0,0,1,1,1\n0,1,1,1,1\n1,0,1,1,1\n1,1,1,1,1\n", "all 4 points are identical"),
    ("row.csv", b"i,j,x,y,z\n0,0,1,1,1\n0,1,1,2,1\n", "got shape (1, 2, 3)"),
    ("surface.txt", b"1 2 3", "unknown file type '.txt'; supported: .csv, .npy, .npz, .obj, .off, .ply, .step, .stl, "
     ".stp, .vtp, .vts"),
    ("noext", b"1 2 3", "no file suffix; supported:"),
]


@pytest.mark.parametrize(("name", "data", "expected"), BAD_FILES, ids=[b[0] for b in BAD_FILES])
def test_bad_file(tmp_path: Path, name: str, data: bytes, expected: str) -> None:
    path = tmp_path / name
    path.write_bytes(data)
    message = str(error_of(path))
    assert expected in message, message


def test_nan_csv_names_line_and_column(tmp_path: Path) -> None:
    path = tmp_path / "nan.csv"
    path.write_text("i,j,x,y,z\n0,0,1,2,3\n0,1,1,2,3\n\n1,0,1,2,NaN\n1,1,1,2,3\n")
    assert "line 5, column z: nan is not a finite number" in str(error_of(path))


def test_holes_lists_missing_cells(tmp_path: Path) -> None:
    path = tmp_path / "holes.csv"
    path.write_text(csv_text(small_grid(4, 5), np.r_[0:3, 9:20]))
    message = str(error_of(path))
    assert "missing (0, 3), (0, 4), (1, 0), (1, 1), (1, 2), ... (6 of the 4 x 5 = 20 cells)" in message


def test_missing_file_and_directory(tmp_path: Path) -> None:
    assert "no such file" in str(error_of(tmp_path / "absent.npz"))
    (tmp_path / "dir.csv").mkdir()
    assert "is a directory" in str(error_of(tmp_path / "dir.csv"))


def test_vts_volume_and_damaged_sizes(tmp_path: Path) -> None:
    import pyvista as pv

    volume = pv.ImageData(dimensions=(3, 4, 5)).cast_to_structured_grid()
    volume.save(str(tmp_path / "volume.vts"))
    assert "a volume grid with dimensions (3, 4, 5)" in str(error_of(tmp_path / "volume.vts"))

    path = write_vts(tmp_path / "grid.vts", small_grid(), mode="Ascii")
    text = path.read_text()
    for old, new, says in [
        ('WholeExtent="0 4 0 3 0 0"', 'WholeExtent="0 4 0 3999999 0 0"', "whole extent"),
        ('<Piece Extent="0 4 0 3 0 0"', '<Piece Extent="0 4 0 3 0 7"', "lies outside the whole extent"),
        ('NumberOfComponents="3"', 'NumberOfComponents="99999999999"', "NumberOfComponents"),
        ('type="StructuredGrid"', 'type="PolyData"', "not a VTK structured grid"),
    ]:
        assert old in text
        path.write_text(text.replace(old, new, 1))
        assert says in str(error_of(path))


def test_vts_string_array_count(tmp_path: Path) -> None:
    # VTK writes past its array when a string array holds more strings than it says.
    path = write_vts(tmp_path / "s.vts", small_grid(), units="mm", mode="Ascii")
    text = path.read_text()
    assert "109 109 0" in text
    path.write_text(text.replace("109 109 0", "0 109 109 0", 1))
    assert "string array" in str(error_of(path))


def test_validate_grid_directly() -> None:
    grid = validate_grid("mem", small_grid(), u=np.arange(5), v=None, units=b"m")
    assert grid.units == "m" and grid.u is not None and grid.u.dtype == np.float64
    with pytest.raises(InputError, match=r"^mem: expected an array of shape \(nv, nu, 3\)"):
        validate_grid("mem", np.zeros((2, 2, 3, 1)))
    huge = small_grid() * 1e300  # far from overflow-safe products: still a surface
    assert validate_grid("mem", huge).points.shape == (4, 5, 3)


def test_registry(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    assert {".csv", ".npy", ".npz", ".vts"} <= set(supported_suffixes())
    monkeypatch.setattr(readers, "_READERS", dict(readers._READERS))
    monkeypatch.setattr(readers, "_PLANNED", {".abc": "test shapes"})
    path = tmp_path / "m.ABC"
    path.write_text("v 0 0 0\n")
    assert "test shapes (.abc) are not supported yet; supported now: .csv" in str(error_of(path))

    def read_abc(p: Path) -> GridInput:
        return validate_grid(p, small_grid())

    register_reader(["abc"], read_abc)
    assert ".abc" in supported_suffixes() and ".abc" not in readers._PLANNED
    assert read_input(path).points.shape == (4, 5, 3)


# ----------------------------------------------------------------------------- only InputError escapes

ALL_SUFFIXES = (".npz", ".npy", ".csv", ".vts", *MESH_SUFFIXES, ".txt")
FUZZ = settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@FUZZ
@given(data=st.binary(max_size=600), suffix=st.sampled_from(ALL_SUFFIXES))
def test_random_bytes_give_input_error(data: bytes, suffix: str) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"x{suffix}"
        path.write_bytes(data)
        assert_reads_or_input_error(path)


@FUZZ
@given(
    st.sampled_from(["npz", "npy", "csv", "vts-binary", "vts-ascii", "vts-appended"]),
    st.lists(
        st.tuples(
            st.sampled_from(["flip", "cut", "insert"]),
            st.floats(0.0, 1.0),
            st.binary(min_size=1, max_size=6)
            | st.sampled_from([b"9", b"99999", b"-", b"0", b" ", b",", b"\n"]),
        ),
        min_size=1,
        max_size=4,
    ),
)
def test_corrupted_files_give_input_error(kind: str, edits: list[tuple[str, float, bytes]]) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        suffix = "." + kind.split("-")[0]
        path = Path(tmp) / f"valid{suffix}"
        points = small_grid(3, 4)
        if kind.startswith("vts"):
            write_vts(path, points, units="mm", mode=kind.split("-")[1].capitalize())
        else:
            WRITERS[suffix](path, points)
        path.write_bytes(edited(path.read_bytes(), edits))
        assert_reads_or_input_error(path)
