"""A mesh divided into parts: one band of section stripes per run; at a run's end in a face
across the axis, a planar piece where the face is flat, stripes along another axis where it is
curved (caps.py)."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..distance import TriangleSearch, farthest_on_triangles, points_to_triangles
from ..errors import InputError
from ..options import Direction, Options
from ..readers.base import MeshInput
from ..stripes import Stripe
from .bodies import axis_vector, mesh_runs, seam_vector
from .caps import CURVED_CAP_FRACTION, cap_axis, cap_region, faces_beyond_loop, standout
from .directrices import plane_basis
from .regions import CapPiece, Part, planar_cap
from .simplify import SAMPLE_SPACING

__all__ = ["mesh_parts"]


def _to_planar_piece(points: np.ndarray, cap: CapPiece) -> np.ndarray:
    """Exact distance from points (p, 3) to a planar piece: its plane's offset and, beside its
    outline, the distance in the plane (shapely, vectorised)."""
    import shapely

    centre = cap.points.mean(axis=0)
    _, _, vt = np.linalg.svd(cap.points - centre, full_matrices=False)
    e1, e2, normal = vt
    ring = cap.points[cap.outline] - centre
    polygon = shapely.Polygon(np.column_stack([ring @ e1, ring @ e2]))
    rel = points - centre
    beside = shapely.distance(shapely.points(rel @ e1, rel @ e2), polygon)
    return np.hypot(rel @ normal, beside)


def _cap_builder(mesh: MeshInput, axis: np.ndarray, faces: np.ndarray, level: float, spacing: float):
    """A function (stripes, end) -> the planar cap closing the run's last section, measured
    against the mesh beyond that section (faces (f, 3): those reaching beyond it, of this cap), inside
    its long fan triangles at points ``spacing`` apart."""

    def build(stripes: list[Stripe], end: str) -> CapPiece | None:
        if not stripes:
            return None
        d = stripes[0].lower if end == "lo" else stripes[-1].upper
        if d.is_point or not d.closed:
            return None
        sign = -1.0 if end == "lo" else 1.0
        cap = planar_cap(d.points[:-1], sign * axis)
        cap.level = float(level)
        # the mesh beyond the cap's level, of this cap: its faces and vertices
        v, f = mesh.vertices, faces
        h = v @ axis
        beyond_v = sign * (h[f] - level) >= 0
        region = f[beyond_v.any(axis=1)]
        if len(region) and len(cap.triangles):
            mesh_tri = v[region]
            inside = f[beyond_v.all(axis=1)]
            corners = np.unique(region)
            corners = corners[sign * (h[corners] - level) >= 0]
            samples = np.vstack([v[corners], v[inside].mean(axis=1)]) if len(inside) else v[corners]
            # the distance to a plane polygon is convex: its largest over a mesh triangle is at a corner;
            # what pokes beyond the level outside the loop (a scan's noise) is the band's last stripe's
            d1 = _to_planar_piece(samples, cap) if len(samples) else np.zeros(1)
            edge = stripes[0] if end == "lo" else stripes[-1]
            if len(samples) and d1.max() > 0:
                d1 = np.minimum(d1, points_to_triangles(samples, edge.triangles_3d()))
            d2 = farthest_on_triangles(TriangleSearch(mesh_tri), cap.points, cap.triangles, spacing)
            cap.max_deviation = float(max(d1.max(), d2.max()))
            cap.mean_deviation = float(d1.mean())
        return cap

    return build


def _curved_cap_parts(mesh: MeshInput, band: Part, name: str, end: str, faces: np.ndarray, level: float,
                      options: Options) -> tuple[list[Part], dict[str, Any]] | None:
    """The parts of a curved cap: the mesh beyond the band's last section, in runs of sections
    along an axis in the cap's plane; None when that region is not a disk (it stays planar)."""
    axis = band.surface.axis
    region = cap_region(mesh, faces, axis, level, upper=end == "hi")
    if region is None:
        return None
    across = cap_axis(region, axis, plane_basis(axis, band.surface.e1))
    outward = axis if end == "hi" else -axis
    runs, division = mesh_runs(region, across, outward, options.tolerance)
    if not runs:
        return None
    parts = []
    for k, run in enumerate(runs):
        part_name = f"{band.name}-{name}" + (chr(ord("a") + k) if len(runs) > 1 else "")
        parts.append(Part(part_name, "band", run.surface, Direction.v, margin=run.surface.interpolation_gap(),
                          info={"cap_of": band.name, "end": end, "axis": [float(x) for x in across],
                                "ends": list(run.ends), "levels": list(run.surface.v_range),
                                "closed": run.surface.closed_u, "mesh_part": band.info["mesh_part"]},
                          rim_of=(band, end)))
    return parts, {"axis": [float(x) for x in across], "runs": [p.name for p in parts],
                   "not_covered": division["not_covered"]}


def mesh_parts(mesh: MeshInput, options: Options) -> tuple[list[Part], dict[str, Any]]:
    axis = axis_vector(mesh.vertices, options.axis.value, mesh.faces)
    seam = seam_vector(options.seam.value)
    runs, division = mesh_runs(mesh, axis, seam, options.tolerance)
    if not runs:
        raise InputError(mesh.path, "no cross-sections along the axis: the mesh is flat across it "
                                    "(choose another --axis)")
    parts = []
    caps = []
    from .slicing import mesh_components

    _, _, face_comp = mesh_components(len(mesh.vertices), mesh.faces)
    for run in runs:
        part = Part(run.name, "band", run.surface, Direction.v, margin=run.surface.interpolation_gap(),
                    info={"ends": list(run.ends), "levels": list(run.surface.v_range),
                          "closed": run.surface.closed_u, "mesh_part": run.component + 1})
        cap_parts: list[Part] = []
        for end, kind, level in (("lo", run.ends[0], run.surface.v_range[0]),
                                 ("hi", run.ends[1], run.surface.v_range[1])):
            if kind != "cap":
                continue
            name = "C1" if end == "lo" else "C2"
            faces = faces_beyond_loop(mesh.vertices, mesh.faces[face_comp == run.component], run.surface.axis,
                                      level, end == "hi", run.surface.curve(level))
            height = standout(mesh.vertices, faces, run.surface.axis, level, upper=end == "hi")
            entry: dict[str, Any] = {"id": f"{run.name}-{name}", "run": run.name, "end": end, "level": level,
                                     "standout": height}
            curved = _curved_cap_parts(mesh, part, name, end, faces, level, options) \
                if height > CURVED_CAP_FRACTION * options.tolerance else None
            if curved is None:
                part.caps.append((end, name, _cap_builder(mesh, run.surface.axis, faces, level,
                                                          SAMPLE_SPACING * options.tolerance)))
                entry["as"] = "planar"
            else:
                cap_parts += curved[0]
                entry.update({"as": "stripes", **curved[1]})
            caps.append(entry)
        parts.append(part)
        parts += cap_parts  # after their band: they end on its last directrix
    division["caps"] = caps
    return parts, division
