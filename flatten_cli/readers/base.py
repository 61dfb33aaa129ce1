"""The grid input model and the one validation every grid reader goes through.

Readers only decode bytes into arrays; everything a surface must satisfy (shape, finite
coordinates, increasing parameters, some area) is checked once, here, in `validate_grid`,
so every format fails the same way with the same words.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError

__all__ = [
    "GridInput",
    "MeshInput",
    "SectionsInput",
    "StepFace",
    "StepInput",
    "validate_mesh",
    "UNITS",
    "validate_grid",
    "parse_units",
    "check_file",
    "read_bytes",
    "one_line",
]

UNITS: tuple[str, ...] = ("mm", "cm", "m", "in")
_UNIT_ALIASES = {"inch": "in", "inches": "in"}

# A grid whose area is below this fraction of its squared bounding-box diagonal spans no
# surface: collinear or coincident points give round-off of about 1e-16 here.
_MIN_RELATIVE_AREA = 1e-12


@dataclass(frozen=True)
class GridInput:
    """A sampled surface as read from a file: points[i, j], i along v (rows), j along u (columns).

    path   : the file it was read from
    kind   : "grid"
    points : (nv, nu, 3) float64, all finite, nv >= 2 and nu >= 2
    u      : (nu,) float64 strictly increasing parameter values, or None
    v      : (nv,) float64 strictly increasing parameter values, or None
    units  : "mm" | "cm" | "m" | "in" when the file says so, else None
    """

    path: str
    kind: str
    points: np.ndarray
    u: np.ndarray | None
    v: np.ndarray | None
    units: str | None

    @property
    def nv(self) -> int:
        return int(self.points.shape[0])

    @property
    def nu(self) -> int:
        return int(self.points.shape[1])


def one_line(exc: BaseException, limit: int = 200) -> str:
    """`Type: message` of an exception on one line, cut to `limit` characters."""
    text = " ".join(str(exc).split())
    if len(text) > limit:
        text = text[: limit - 3] + "..."
    name = type(exc).__name__
    return f"{name}: {text}" if text else name


def check_file(path: str | os.PathLike[str]) -> Path:
    """The path as a Path, or InputError when it is missing, a directory or empty."""
    p = Path(path)
    try:
        if not p.exists():
            raise InputError(p, "no such file")
        if p.is_dir():
            raise InputError(p, "is a directory, not a file")
        if p.stat().st_size == 0:
            raise InputError(p, "file is empty")
    except OSError as exc:
        raise InputError(p, f"cannot be read ({one_line(exc)})") from None
    return p


def read_bytes(path: str | os.PathLike[str]) -> bytes:
    """The whole file, or InputError (missing, a directory, empty, unreadable)."""
    p = check_file(path)
    try:
        return p.read_bytes()
    except OSError as exc:
        raise InputError(p, f"cannot be read ({one_line(exc)})") from None


def unicode_as_utf8(path: str | os.PathLike[str], data: bytes, expected: str) -> bytes:
    """A text file's bytes as UTF-8 without a byte-order mark: UTF-16 files (with the mark Windows
    editors write) are decoded, a UTF-8 mark is dropped, anything else is returned as it is."""
    if data[:2] in (b"\xff\xfe", b"\xfe\xff"):
        try:
            return data.decode("utf-16").encode("utf-8")
        except UnicodeDecodeError:
            raise InputError(path, f"starts as UTF-16 text but does not decode as it; expected {expected}") from None
    if data[:3] == b"\xef\xbb\xbf":
        return data[3:]
    return data


def parse_units(path: str | os.PathLike[str], value: object) -> str | None:
    """The unit name stored in a file ("mm", "cm", "m", "in"), None when absent or blank.

    value : None, str, bytes, or a NumPy array holding one string (as np.savez stores it)
    """
    if value is None:
        return None
    if isinstance(value, np.ndarray):
        if value.dtype.kind not in "US" or value.size != 1:
            raise InputError(
                path,
                f"units must be one string such as 'mm', got an array of dtype {value.dtype} "
                f"and shape {value.shape}",
            )
        value = value.reshape(-1)[0].item()
    if isinstance(value, bytes):
        try:
            value = value.decode("ascii")
        except UnicodeDecodeError:
            raise InputError(path, f"units must be one of {', '.join(UNITS)}, got {value!r}") from None
    if not isinstance(value, str):
        raise InputError(path, f"units must be a string such as 'mm', got {type(value).__name__}")
    name = value.strip().lower()
    if not name:
        return None
    name = _UNIT_ALIASES.get(name, name)
    if name not in UNITS:
        raise InputError(path, f"units must be one of {', '.join(UNITS)}, got {value[:40]!r}")
    return name


def _check_parameters(path: str, name: str, values: object, n: int, axis: str) -> np.ndarray | None:
    """Parameter values along one grid direction: (n,) float64, finite, strictly increasing."""
    if values is None:
        return None
    arr = np.asarray(values)
    if arr.dtype.kind not in "iuf":
        raise InputError(path, f"{name} must hold numbers, got dtype {arr.dtype}")
    if arr.shape != (n,):
        raise InputError(
            path, f"{name} must have shape ({n},), one value per {axis} of the grid, got shape {arr.shape}"
        )
    with np.errstate(all="ignore"):
        arr = np.array(arr, dtype=np.float64)
    bad = np.flatnonzero(~np.isfinite(arr))
    if bad.size:
        k = int(bad[0])
        raise InputError(path, f"{name}[{k}] is not finite ({arr[k]}); parameter values must be numbers")
    with np.errstate(all="ignore"):
        steps = np.diff(arr)
    bad = np.flatnonzero(~(steps > 0))
    if bad.size:
        k = int(bad[0]) + 1
        raise InputError(
            path,
            f"{name} must be strictly increasing, but {name}[{k}] = {arr[k]:.17g} "
            f"follows {name}[{k - 1}] = {arr[k - 1]:.17g}",
        )
    return arr


def validate_grid(
    path: str | os.PathLike[str],
    points: object,
    u: object = None,
    v: object = None,
    units: object = None,
) -> GridInput:
    """Check a decoded grid once at the boundary and return it as a GridInput.

    points : (nv, nu, 3) numbers, nv >= 2, nu >= 2; points[i, j] with i along v, j along u
    u      : (nu,) strictly increasing numbers, or None
    v      : (nv,) strictly increasing numbers, or None
    units  : see `parse_units`

    Raises InputError naming the file and what was expected.
    """
    name = str(path)
    arr = np.asarray(points)
    if arr.dtype.kind not in "iuf":
        raise InputError(name, f"points must hold numbers, got dtype {arr.dtype}")
    if arr.ndim != 3 or arr.shape[2] != 3 or arr.shape[0] < 2 or arr.shape[1] < 2:
        raise InputError(
            name, f"expected an array of shape (nv, nu, 3) with nv, nu >= 2, got shape {arr.shape}"
        )
    # Own float64 copy: the caller's buffer (a file view, an int array) must not leak out.
    with np.errstate(all="ignore"):
        pts = np.array(arr, dtype=np.float64, order="C")
    nv, nu = pts.shape[:2]

    bad = ~np.isfinite(pts).all(axis=2)
    if bad.any():
        i, j = (int(k) for k in np.argwhere(bad)[0])
        x, y, z = pts[i, j]
        raise InputError(
            name,
            f"points[{i}, {j}] is not finite ({x}, {y}, {z}); every coordinate must be a finite number "
            f"({int(bad.sum())} of {nv * nu} points are not)",
        )

    u_arr = _check_parameters(name, "u", u, nu, "column")
    v_arr = _check_parameters(name, "v", v, nv, "row")
    unit = parse_units(name, units)
    _check_spans_area(name, pts)
    return GridInput(path=name, kind="grid", points=pts, u=u_arr, v=v_arr, units=unit)


def _check_spans_area(path: str, pts: np.ndarray) -> None:
    """InputError unless the grid spans some area.

    pts : (nv, nu, 3) float64, finite
    """
    flat = pts.reshape(-1, 3)
    lo = flat.min(axis=0)
    hi = flat.max(axis=0)
    if np.all(lo == hi):
        x, y, z = flat[0]
        raise InputError(path, f"all {len(flat)} points are identical ({x}, {y}, {z}); not a surface")
    # Scale into the unit cube first: coordinates near 1e308 must not overflow in the products.
    scale = np.abs(flat).max()
    lo, hi = lo / scale, hi / scale
    q = (pts / scale - lo) / np.linalg.norm(hi - lo)
    a, b, c, d = q[:-1, :-1], q[:-1, 1:], q[1:, 1:], q[1:, :-1]
    area = 0.5 * (
        np.linalg.norm(np.cross(b - a, c - a), axis=-1).sum()
        + np.linalg.norm(np.cross(c - a, d - a), axis=-1).sum()
    )
    if not area > _MIN_RELATIVE_AREA:
        raise InputError(
            path,
            "the grid spans no area (every quad is degenerate: the points lie on a curve); not a surface",
        )


# ----------------------------------------------------------------------------- meshes

# A mesh whose area is below this fraction of its squared bounding-box diagonal spans no surface.
_MIN_MESH_AREA = 1e-10


@dataclass(frozen=True)
class MeshInput:
    """A triangle mesh as read from a file (polygons already fanned into triangles).

    vertices : (n, 3) float64, all finite
    faces    : (t, 3) int64, every index 0 <= k < n, no triangle with a repeated corner
    units    : "mm" | "cm" | "m" | "in" when the file says so, else None
    """

    path: str
    kind: str
    vertices: np.ndarray
    faces: np.ndarray
    units: str | None

    @property
    def points(self) -> np.ndarray:
        """(n, 1, 3) the vertices, so code that only wants coordinates can treat every input alike."""
        return self.vertices[:, None, :]


def validate_mesh(
    path: str | os.PathLike[str],
    vertices: object,
    faces: object,
    units: object = None,
    where: str = "face",
) -> MeshInput:
    """Check a decoded mesh once at the boundary and return it as a MeshInput.

    vertices : (n, 3) numbers, faces : (t, 3) whole numbers into vertices (0-based)
    where    : how to name a face in messages ("face" -> "face 7")

    Triangles with a repeated corner carry no area and are dropped; a mesh with no area left,
    no faces, or all vertices identical is refused.
    """
    name = str(path)
    v = np.asarray(vertices)
    if v.dtype.kind not in "iuf" or v.ndim != 2 or v.shape[1] != 3:
        raise InputError(name, f"vertices must be an (n, 3) array of numbers, got {v.dtype} {v.shape}")
    with np.errstate(all="ignore"):
        v = np.array(v, dtype=np.float64, order="C")
    if len(v) < 3:
        raise InputError(name, f"a mesh needs at least 3 vertices, found {len(v)}")
    bad = np.flatnonzero(~np.isfinite(v).all(axis=1))
    if bad.size:
        k = int(bad[0])
        raise InputError(name, f"vertex {k + 1} is not finite ({', '.join(str(x) for x in v[k])}); "
                               "every coordinate must be a finite number")
    f = np.asarray(faces)
    if f.size == 0:
        raise InputError(name, "the mesh has no faces; expected triangles or polygons")
    if f.dtype.kind not in "iu" or f.ndim != 2 or f.shape[1] != 3:
        raise InputError(name, f"faces must be a (t, 3) array of vertex indices, got {f.dtype} {f.shape}")
    f = f.astype(np.int64)
    out = np.flatnonzero(((f < 0) | (f >= len(v))).any(axis=1))
    if out.size:
        k = int(out[0])
        raise InputError(name, f"{where} {k + 1} refers to vertex {int(f[k][(f[k] < 0) | (f[k] >= len(v))][0]) + 1}"
                               f", but the mesh has vertices 1 to {len(v)}")
    unit = parse_units(name, units)
    lo, hi = v.min(axis=0), v.max(axis=0)
    if np.all(lo == hi):
        raise InputError(name, f"all {len(v)} vertices are identical ({', '.join(str(x) for x in v[0])}); "
                               "not a surface")
    f = f[(f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 2] != f[:, 0])]
    scale = max(float(np.abs(v).max()), 1e-300)
    q = (v / scale - lo / scale) / max(float(np.linalg.norm(hi / scale - lo / scale)), 1e-300)
    area = 0.5 * np.linalg.norm(np.cross(q[f[:, 1]] - q[f[:, 0]], q[f[:, 2]] - q[f[:, 0]]), axis=1).sum()
    if not area > _MIN_MESH_AREA:
        raise InputError(name, "the mesh has zero area (every triangle is degenerate); not a surface")
    return MeshInput(path=name, kind="mesh", vertices=v, faces=np.ascontiguousarray(f), units=unit)


# ----------------------------------------------------------------------------- cross-sections


@dataclass(frozen=True)
class SectionsInput:
    """Scanned cross-sections: sections[k] is (n_k, 3) float64, points in order along the section.

    labels : the `section` value of each, sorted increasing; closed[k]: first point ~ last point
    """

    path: str
    kind: str
    sections: tuple[np.ndarray, ...]
    labels: np.ndarray
    closed: tuple[bool, ...]
    units: str | None

    @property
    def points(self) -> np.ndarray:
        return np.vstack(self.sections)[:, None, :]


# ----------------------------------------------------------------------------- STEP


@dataclass(frozen=True)
class StepFace:
    """One CAD face sampled in its own (u, v): grid (nv, nu, 3) and inside (nv, nu) bool, True where
    the sample lies within the face's trim curves. mesh: the face's own triangulation
    (vertices (n, 3), triangles (t, 3)), the reference it is checked against."""

    tag: int
    kind: str
    grid: np.ndarray
    inside: np.ndarray
    mesh_vertices: np.ndarray
    mesh_triangles: np.ndarray


@dataclass(frozen=True)
class StepInput:
    path: str
    kind: str
    faces: tuple[StepFace, ...]
    units: str | None

    @property
    def points(self) -> np.ndarray:
        return np.vstack([f.mesh_vertices for f in self.faces])[:, None, :]
