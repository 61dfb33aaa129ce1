"""STEP CAD files (`.step`, `.stp`), read with gmsh (OpenCASCADE), imported only for these files
(`pip install flatten_cli[step]`).

Every face is sampled on a grid in its own (u, v) and meshed by gmsh; the grid is limited to the
box of (u, v) its mesh covers, and `inside` marks the samples within the face's trim curves
(gmsh's own point-in-face test). OpenCASCADE converts the file's length unit to millimetres.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np

from ..errors import InputError
from .base import StepFace, StepInput, one_line, read_bytes

__all__ = ["read_step", "GRID_SAMPLES"]

GRID_SAMPLES = 97  # samples per face direction
_UNIT = re.compile(rb"SI_UNIT\s*\(\s*\.(\w+)\.\s*,\s*\.METRE\.\s*\)")


def file_units(data: bytes) -> str | None:
    """The length unit the STEP file declares (informational: coordinates are read in mm)."""
    m = _UNIT.search(data)
    if m:
        return {b"MILLI": "mm", b"CENTI": "cm"}.get(m.group(1), "m")
    if re.search(rb"CONVERSION_BASED_UNIT\s*\(\s*'INCH'", data, re.IGNORECASE):
        return "in"
    return None


def read_step(path: str | os.PathLike[str]) -> StepInput:
    p = Path(path)
    data = read_bytes(p)
    if b"ISO-10303-21" not in data[:2048]:
        raise InputError(p, "not a STEP file (no ISO-10303-21 header); expected a STEP AP203/AP214/AP242 file")
    if b"END-ISO-10303-21" not in data[-4096:]:
        raise InputError(p, "STEP file is truncated (no END-ISO-10303-21 at its end)")
    try:
        import gmsh
    except ImportError:
        raise InputError(p, "reading STEP needs gmsh: pip install 'flatten_cli[step]'") from None
    gmsh.initialize(readConfigFiles=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.option.setString("Geometry.OCCTargetUnit", "MM")
        gmsh.model.add("step")
        try:
            gmsh.model.occ.importShapes(str(p))
            gmsh.model.occ.synchronize()
        except Exception as exc:
            raise InputError(p, f"cannot be read as STEP ({one_line(exc)})") from None
        faces = gmsh.model.getEntities(2)
        if not faces:
            raise InputError(p, "the STEP file holds no surfaces (no faces); expected surface or solid geometry")
        lo, hi = gmsh.model.getBoundingBox(-1, -1)[:3], gmsh.model.getBoundingBox(-1, -1)[3:]
        size = float(np.linalg.norm(np.subtract(hi, lo)))
        gmsh.option.setNumber("Mesh.MeshSizeMax", max(size / 60.0, 1e-6))
        gmsh.option.setNumber("Mesh.MeshSizeFromCurvature", 24)
        try:
            gmsh.model.mesh.generate(2)
        except Exception as exc:
            raise InputError(p, f"STEP faces could not be meshed ({one_line(exc)})") from None
        sampled = [_face(gmsh, tag) for _, tag in faces]
        out = [f for f in sampled if f is not None]
        if not out:
            raise InputError(p, "no face of the STEP file could be sampled")
        return StepInput(path=str(p), kind="step", faces=tuple(out), units="mm")
    finally:
        gmsh.finalize()


def _face(gmsh, tag: int) -> StepFace | None:
    kind = gmsh.model.getType(2, tag)
    node_tags, coords, params = gmsh.model.mesh.getNodes(2, tag, includeBoundary=True, returnParametricCoord=True)
    types, _, elem_nodes = gmsh.model.mesh.getElements(2, tag)
    tri = None
    for t, nodes in zip(types, elem_nodes, strict=True):
        if t == 2:  # 3-node triangles
            tri = np.asarray(nodes, dtype=np.int64).reshape(-1, 3)
    if tri is None or len(node_tags) < 3:
        return None
    lookup = {int(n): k for k, n in enumerate(node_tags)}
    triangles = np.vectorize(lookup.__getitem__)(tri)
    vertices = np.asarray(coords, float).reshape(-1, 3)
    uv = np.asarray(params, float).reshape(-1, 2)
    if len(uv) != len(vertices):
        uv = np.asarray(gmsh.model.getParametrization(2, tag, vertices.ravel()), float).reshape(-1, 2)
    (u0, v0), (u1, v1) = uv.min(axis=0), uv.max(axis=0)
    if not (u1 > u0 and v1 > v0):
        return None
    u = np.linspace(u0, u1, GRID_SAMPLES)
    v = np.linspace(v0, v1, GRID_SAMPLES)
    uu, vv = np.meshgrid(u, v)  # (nv, nu)
    flat = np.column_stack([uu.ravel(), vv.ravel()]).ravel()
    grid = np.asarray(gmsh.model.getValue(2, tag, flat), float).reshape(GRID_SAMPLES, GRID_SAMPLES, 3)
    inside = _inside_mesh(uv, triangles, uu, vv)
    return StepFace(tag=int(tag), kind=str(kind), grid=grid, inside=inside,
                    mesh_vertices=vertices, mesh_triangles=triangles)


def _inside_mesh(uv: np.ndarray, triangles: np.ndarray, uu: np.ndarray, vv: np.ndarray) -> np.ndarray:
    """(nv, nu) bool: which (u, v) samples the face's own mesh covers (the inside of its trim curves),
    with a margin of a thousandth of the parameter box for samples on the trim curves themselves."""
    import shapely

    polys = shapely.polygons(uv[triangles])
    region = shapely.union_all(polys[shapely.area(polys) > 0])
    span = float(np.linalg.norm(np.ptp(uv, axis=0)))
    region = shapely.buffer(region, 1e-3 * span)
    return np.asarray(shapely.contains_xy(region, uu, vv))
