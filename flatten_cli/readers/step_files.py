"""STEP CAD files (`.step`, `.stp`), read with OpenCASCADE through cadquery-ocp, imported only for
these files (`pip install flatten_cli[step]`).

The file is read by STEPControl_Reader in millimetres and triangulated once by OpenCASCADE's own
mesher (BRepMesh_IncrementalMesh, a deflection of DEFLECTION_SHARE of the part's diagonal): faces
that share an edge share its discretisation, so their meshes meet at the same seam points. Every
face keeps its triangulation (3D and (u, v) nodes), its surface type, its analytic parameters
where it has them, and a grid of its surface in its own (u, v) over the box its mesh covers;
`inside` marks the samples within its trim curves (the even-odd rule over its mesh's boundary
loops in (u, v)).
"""

from __future__ import annotations

import contextlib
import os
import re
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from .base import StepFace, StepInput, one_line, read_bytes

__all__ = ["read_step", "CadFace", "CadInput", "GRID_SAMPLES", "DEFLECTION_SHARE", "boundary_loops", "evaluate"]

GRID_SAMPLES = 17  # samples per face direction (the grid serves `flatten info`'s curvature and estimate)
FREEFORM_SAMPLES = 17  # per direction for faces evaluated point by point (B-spline, offset, ...)
FLAT_SAMPLES = 9  # planes, cylinders and cones: unrolled exactly, their grid is only a sketch
DEFLECTION_SHARE = 1e-4  # BRepMesh's linear deflection, a share of the bounding-box diagonal
MIN_DEFLECTION = 1e-3  # mm
ANGULAR_DEFLECTION = 0.6  # rad: the linear deflection governs from radii of about 3 mm
ANALYTIC = ("Plane", "Cylinder", "Cone", "Sphere", "Torus")  # evaluated in closed form (`evaluate`)
_UNIT = re.compile(rb"SI_UNIT\s*\(\s*\.(\w+)\.\s*,\s*\.METRE\.\s*\)")

# OpenCASCADE's GeomAbs_SurfaceType names, as the reports and `flatten info` spell them
KINDS = {"Plane": "Plane", "Cylinder": "Cylinder", "Cone": "Cone", "Sphere": "Sphere", "Torus": "Torus",
         "BezierSurface": "Bezier surface", "BSplineSurface": "BSpline surface",
         "SurfaceOfRevolution": "Surface of revolution", "SurfaceOfExtrusion": "Surface of extrusion",
         "OffsetSurface": "Offset surface", "OtherSurface": "Other surface"}


@dataclass(frozen=True)
class CadFace(StepFace):
    """A StepFace as OpenCASCADE gives it: mesh_uv (n, 2) its mesh's vertices in the face's (u, v);
    params an elementary surface's frame and radii (`evaluate`), else None; reversed: the face's
    normal is the opposite of its surface's."""

    mesh_uv: np.ndarray | None = None
    params: dict[str, Any] | None = None
    reversed: bool = False


@dataclass(frozen=True)
class CadInput(StepInput):
    deflection: float | None = None  # the triangulation's linear deflection, mm


def file_units(data: bytes) -> str | None:
    """The length unit the STEP file declares (informational: coordinates are read in mm)."""
    m = _UNIT.search(data)
    if m:
        return {b"MILLI": "mm", b"CENTI": "cm"}.get(m.group(1), "m")
    if re.search(rb"CONVERSION_BASED_UNIT\s*\(\s*'INCH'", data, re.IGNORECASE):
        return "in"
    return None


@contextlib.contextmanager
def _quiet() -> Iterator[None]:
    """OpenCASCADE's messages go to the process's stdout: sent to /dev/null while it works."""
    try:
        fd = sys.stdout.fileno()
    except (AttributeError, OSError, ValueError):  # captured (tests): nothing to redirect
        yield
        return
    sys.stdout.flush()
    saved = os.dup(fd)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), fd)
        yield
    finally:
        os.dup2(saved, fd)
        os.close(saved)


def read_step(path: str | os.PathLike[str]) -> StepInput:
    p = Path(path)
    data = read_bytes(p)
    if b"ISO-10303-21" not in data[:2048]:
        raise InputError(p, "not a STEP file (no ISO-10303-21 header); expected a STEP AP203/AP214/AP242 file")
    if b"END-ISO-10303-21" not in data[-4096:]:
        raise InputError(p, "STEP file is truncated (no END-ISO-10303-21 at its end)")
    try:
        from OCP.IFSelect import IFSelect_RetDone
        from OCP.Interface import Interface_Static
        from OCP.STEPControl import STEPControl_Reader
    except ImportError:
        raise InputError(p, "reading STEP needs OpenCASCADE: pip install 'flatten_cli[step]' (cadquery-ocp)") from None
    try:
        with _quiet():
            reader = STEPControl_Reader()
            Interface_Static.SetCVal_s("xstep.cascade.unit", "MM")
            if reader.ReadFile(str(p)) != IFSelect_RetDone:
                raise InputError(p, "cannot be read as STEP (OpenCASCADE's reader rejected it)")
            reader.TransferRoots()
            shape = reader.OneShape()
        if shape is None or shape.IsNull():
            raise InputError(p, "the STEP file holds no surfaces (no shape); expected surface or solid geometry")
        faces = _faces(shape)
        if not faces:
            raise InputError(p, "the STEP file holds no surfaces (no faces); expected surface or solid geometry")
        size = _diagonal(shape)
        if not size > 0:
            raise InputError(p, "the STEP file's shape has no extent")
        deflection = max(DEFLECTION_SHARE * size, MIN_DEFLECTION)
        with _quiet():
            from OCP.BRepMesh import BRepMesh_IncrementalMesh

            BRepMesh_IncrementalMesh(shape, deflection, False, ANGULAR_DEFLECTION, True)
        sampled = [_face(face, tag) for tag, face in enumerate(faces, start=1)]
    except InputError:
        raise
    except Exception as exc:  # noqa: BLE001 - OpenCASCADE's own exceptions: one line naming the file
        raise InputError(p, f"cannot be read as STEP ({type(exc).__name__}: {one_line(exc)})") from None
    out = [f for f in sampled if f is not None]
    if not out:
        raise InputError(p, "no face of the STEP file could be triangulated")
    return CadInput(path=str(p), kind="step", faces=tuple(out), units="mm", deflection=deflection)


def _faces(shape: Any) -> list[Any]:
    """The shape's distinct faces, in the file's order."""
    from OCP.collections import IndexedMap_TopoDS_Shape_TopTools_ShapeMapHasher as ShapeMap
    from OCP.TopAbs import TopAbs_FACE
    from OCP.TopExp import TopExp
    from OCP.TopoDS import TopoDS

    found = ShapeMap()
    TopExp.MapShapes_s(shape, TopAbs_FACE, found)
    return [TopoDS.Face(found.FindKey(k)) for k in range(1, found.Extent() + 1)]


def _diagonal(shape: Any) -> float:
    from OCP.Bnd import Bnd_Box
    from OCP.BRepBndLib import BRepBndLib

    box = Bnd_Box()
    BRepBndLib.Add_s(shape, box)
    if box.IsVoid():
        return 0.0
    lo, hi = box.CornerMin(), box.CornerMax()
    return float(np.linalg.norm([hi.X() - lo.X(), hi.Y() - lo.Y(), hi.Z() - lo.Z()]))


def _xyz(p: Any) -> np.ndarray:
    return np.array([p.X(), p.Y(), p.Z()], dtype=float)


def _triangulation(face: Any, with_uv: bool = True) -> tuple[np.ndarray, np.ndarray | None, np.ndarray] | None:
    """(vertices (n, 3), (u, v) (n, 2) or None, triangles (t, 3)) of a face's mesh, in place (its
    location applied) and counter-clockwise seen from outside the material (its orientation applied)."""
    from OCP.BRep import BRep_Tool
    from OCP.TopAbs import TopAbs_REVERSED
    from OCP.TopLoc import TopLoc_Location

    loc = TopLoc_Location()
    tri = BRep_Tool.Triangulation_s(face, loc)
    if tri is None or tri.NbTriangles() == 0 or not tri.HasUVNodes():
        return None
    n, t = tri.NbNodes(), tri.NbTriangles()
    node, uvnode, triangle = tri.Node, tri.UVNode, tri.Triangle
    xyz = np.array([node(i).Coord() for i in range(1, n + 1)], dtype=float).reshape(n, 3)
    uv = np.array([uvnode(i).Coord() for i in range(1, n + 1)], dtype=float).reshape(n, 2) if with_uv else None
    triangles = np.array([triangle(i).Get() for i in range(1, t + 1)], dtype=np.int64).reshape(t, 3) - 1
    if not loc.IsIdentity():
        trsf = loc.Transformation()
        m = np.array([[trsf.Value(r, c) for c in range(1, 5)] for r in range(1, 4)])
        xyz = xyz @ m[:, :3].T + m[:, 3]
    if face.Orientation() == TopAbs_REVERSED:
        triangles = triangles[:, ::-1].copy()
    return xyz, uv, triangles


def _kind(adaptor: Any) -> str:
    name = str(adaptor.GetType()).rsplit(".", 1)[-1].removeprefix("GeomAbs_")
    return KINDS.get(name, name)


def _frame(ax3: Any) -> dict[str, Any]:
    return {"origin": _xyz(ax3.Location()), "x": _xyz(ax3.XDirection()), "y": _xyz(ax3.YDirection()),
            "z": _xyz(ax3.Direction())}


def _analytic(kind: str, adaptor: Any) -> dict[str, Any] | None:
    """The parameters of an elementary surface, in the frame of its own (u, v) (OpenCASCADE's
    ElSLib conventions), or None for other surfaces."""
    if kind == "Plane":
        return _frame(adaptor.Plane().Position())
    if kind == "Cylinder":
        c = adaptor.Cylinder()
        return {**_frame(c.Position()), "radius": c.Radius()}
    if kind == "Cone":
        c = adaptor.Cone()
        return {**_frame(c.Position()), "radius": c.RefRadius(), "semi_angle": c.SemiAngle()}
    if kind == "Sphere":
        s = adaptor.Sphere()
        return {**_frame(s.Position()), "radius": s.Radius()}
    if kind == "Torus":
        s = adaptor.Torus()
        return {**_frame(s.Position()), "major": s.MajorRadius(), "minor": s.MinorRadius()}
    if kind == "Surface of extrusion":  # P(u, v) = C(u) + v D: the curve is evaluated where it is needed
        curve = adaptor.BasisCurve()
        value = curve.Value

        def points(u: np.ndarray) -> np.ndarray:
            return np.array([value(float(x)).Coord() for x in np.ravel(u)], dtype=float).reshape(-1, 3)

        return {"direction": _xyz(adaptor.Direction()), "curve": points}
    return None


def evaluate(kind: str, params: dict[str, Any], u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Points (..., 3) of an elementary surface at (u, v) (arrays of one shape), as ElSLib does."""
    o, x, y, z = params["origin"], params["x"], params["y"], params["z"]
    u, v = np.asarray(u, float)[..., None], np.asarray(v, float)[..., None]
    if kind == "Plane":
        return o + u * x + v * y
    if kind == "Cylinder":
        return o + params["radius"] * (np.cos(u) * x + np.sin(u) * y) + v * z
    if kind == "Cone":
        a = params["semi_angle"]
        return o + (params["radius"] + v * np.sin(a)) * (np.cos(u) * x + np.sin(u) * y) + v * np.cos(a) * z
    if kind == "Sphere":
        return o + params["radius"] * (np.cos(v) * (np.cos(u) * x + np.sin(u) * y) + np.sin(v) * z)
    if kind == "Torus":
        r = params["major"] + params["minor"] * np.cos(v)
        return o + r * (np.cos(u) * x + np.sin(u) * y) + params["minor"] * np.sin(v) * z
    raise ValueError(kind)


def _grid(kind: str, params: dict[str, Any] | None, adaptor: Any, box: np.ndarray) -> np.ndarray:
    (u0, v0), (u1, v1) = box
    if params is not None and kind in ANALYTIC:
        n = FLAT_SAMPLES if kind in ("Plane", "Cylinder", "Cone") else GRID_SAMPLES
        uu, vv = np.meshgrid(np.linspace(u0, u1, n), np.linspace(v0, v1, n))
        return evaluate(kind, params, uu, vv)
    value = adaptor.Value
    n = FREEFORM_SAMPLES
    us, vs = np.linspace(u0, u1, n), np.linspace(v0, v1, n)
    return np.array([[value(a, b).Coord() for a in us] for b in vs], dtype=float).reshape(n, n, 3)


def boundary_loops(triangles: np.ndarray) -> list[np.ndarray]:
    """The closed boundary loops of a triangle mesh, each (k,) vertex indices in the triangles'
    own direction (an edge used once); a vertex where loops touch starts a new loop."""
    e = np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]])
    key = np.minimum(e[:, 0], e[:, 1]) * (int(triangles.max()) + 1) + np.maximum(e[:, 0], e[:, 1])
    _, inverse, counts = np.unique(key, return_inverse=True, return_counts=True)
    once = e[counts[inverse] == 1]
    nxt: dict[int, list[int]] = {}
    for a, b in once.tolist():
        nxt.setdefault(a, []).append(b)
    loops = []
    while nxt:
        start = next(iter(nxt))
        loop = [start]
        cur = start
        while True:
            outs = nxt.get(cur)
            if not outs:
                break
            b = outs.pop()
            if not outs:
                del nxt[cur]
            if b == start:
                break
            loop.append(b)
            cur = b
        if len(loop) >= 3:
            loops.append(np.array(loop, dtype=np.int64))
    return loops


def _inside(uv: np.ndarray, loops: list[np.ndarray], uu: np.ndarray, vv: np.ndarray) -> np.ndarray:
    """(nv, nu) bool: the samples inside the face's boundary loops in (u, v) (the even-odd rule).
    A face whose loops enclose its whole parameter box is inside everywhere, its border included."""
    import shapely

    x, y = uv[:, 0], uv[:, 1]
    area = sum(0.5 * float(np.dot(x[lp], np.roll(y[lp], -1)) - np.dot(np.roll(x[lp], -1), y[lp])) for lp in loops)
    box = float(np.ptp(x) * np.ptp(y))
    if abs(abs(area) - box) <= 1e-6 * box:
        return np.ones(uu.shape, dtype=bool)
    inside = np.zeros(uu.shape, dtype=bool)
    for loop in loops:
        inside ^= np.asarray(shapely.contains_xy(shapely.polygons(uv[loop]), uu, vv))
    return inside


def _face(face: Any, tag: int) -> StepFace | None:
    from OCP.BRepAdaptor import BRepAdaptor_Surface

    adaptor = BRepAdaptor_Surface(face)
    kind = _kind(adaptor)
    params = _analytic(kind, adaptor)
    mesh = _triangulation(face, with_uv=kind != "Plane")
    if mesh is None:
        return None
    vertices, uv, triangles = mesh
    if uv is None:  # a plane's (u, v) are its points' coordinates in its frame
        assert params is not None
        rel = vertices - params["origin"]
        uv = np.column_stack([rel @ params["x"], rel @ params["y"]])
    (u0, v0), (u1, v1) = uv.min(axis=0), uv.max(axis=0)
    if not (u1 > u0 and v1 > v0):
        return None
    grid = _grid(kind, params, adaptor, np.array([[u0, v0], [u1, v1]]))
    nv, nu = grid.shape[:2]
    uu, vv = np.meshgrid(np.linspace(u0, u1, nu), np.linspace(v0, v1, nv))
    inside = _inside(uv, boundary_loops(triangles), uu, vv)
    reversed_ = str(face.Orientation()).endswith("REVERSED")
    return CadFace(tag=int(tag), kind=kind, grid=grid, inside=inside, mesh_vertices=vertices,
                   mesh_triangles=triangles, mesh_uv=uv, params=params, reversed=reversed_)
