"""A mesh divided into parts: one band of section stripes per run, a planar piece per flat cap."""

from __future__ import annotations

from typing import Any

import numpy as np

from .bodies import axis_vector, mesh_runs, seam_vector
from .distance import points_to_triangles
from .errors import InputError
from .options import Direction, Options
from .parts import CapPiece, Part, planar_cap
from .readers.base import MeshInput
from .stripes import Stripe

__all__ = ["mesh_parts"]


def _cap_builder(mesh: MeshInput, axis: np.ndarray, component_faces: np.ndarray, level: float, side: str):
    """A function (stripes, end) -> the planar cap closing the run's last section, measured
    against the mesh beyond that section."""

    def build(stripes: list[Stripe], end: str) -> CapPiece | None:
        if not stripes:
            return None
        d = stripes[0].lower if end == "lo" else stripes[-1].upper
        if d.is_point or not d.closed:
            return None
        sign = -1.0 if end == "lo" else 1.0
        cap = planar_cap(d.points[:-1], sign * axis)
        cap.level = float(level)
        # the mesh beyond the cap's level, within this part: its faces and vertices
        v, f = mesh.vertices, mesh.faces[component_faces]
        h = v @ axis
        beyond_v = sign * (h[f] - level) >= 0
        region = f[beyond_v.any(axis=1)]
        if len(region) and len(cap.triangles):
            tri = cap.points[cap.triangles]
            mesh_tri = v[region]
            inside = f[beyond_v.all(axis=1)]
            corners = np.unique(region)
            corners = corners[sign * (h[corners] - level) >= 0]
            samples = np.vstack([v[corners], v[inside].mean(axis=1)]) if len(inside) else v[corners]
            d1 = points_to_triangles(samples, tri) if len(samples) else np.zeros(1)
            on_cap = np.vstack([cap.points, tri.mean(axis=1)])
            d2 = points_to_triangles(on_cap, mesh_tri)
            cap.max_deviation = float(max(d1.max(), d2.max()))
            cap.mean_deviation = float(d1.mean())
        return cap

    return build


def mesh_parts(mesh: MeshInput, options: Options) -> tuple[list[Part], dict[str, Any]]:
    axis = axis_vector(mesh.vertices, options.axis.value, mesh.faces)
    seam = seam_vector(options.seam.value)
    runs, division = mesh_runs(mesh, axis, seam, options.tolerance)
    if not runs:
        raise InputError(mesh.path, "no cross-sections along the axis: the mesh is flat across it "
                                    "(choose another --axis)")
    parts = []
    from .slicing import mesh_components

    _, _, face_comp = mesh_components(len(mesh.vertices), mesh.faces)
    for run in runs:
        part = Part(run.name, "band", run.surface, Direction.v, margin=run.surface.interpolation_gap(),
                    info={"ends": list(run.ends), "levels": list(run.surface.v_range),
                          "closed": run.surface.closed_u, "mesh_part": run.component + 1})
        for end, kind, level in (("lo", run.ends[0], run.surface.v_range[0]),
                                 ("hi", run.ends[1], run.surface.v_range[1])):
            if kind == "cap":
                faces = np.flatnonzero(face_comp == run.component)
                part.caps.append((end, "C1" if end == "lo" else "C2",
                                  _cap_builder(mesh, run.surface.axis, faces, level, end)))
        parts.append(part)
    return parts, division
