"""A STEP file divided into its faces: each face is flattened on its own. Planes, cylinders and
cones are unrolled exactly, each one piece (cad_faces.py; a face with holes is cut across them
into pieces without holes); other faces are covered with stripes, in their own (u, v) when their
trim curves leave the whole parameter box, else as the sections of their own mesh (only the part
inside the trim curves). Pieces are named by face: F4-S01 is stripe 1 of face 4, F7-P1 the
exact piece of face 7."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..options import Options
from ..readers.base import MeshInput, StepInput, validate_mesh
from ..surface import GridSurface
from .regions import CapPiece, Part

__all__ = ["step_parts"]

GRID_FACES = False  # untrimmed freeform faces as stripes of their (u, v) grid, else as facets of their mesh
SEAM_REACH_SHARE = 0.25  # a vertex this share of the tolerance from a neighbour's edge lies on it: the
# chords of two faces along their common circle part by up to their sagitta (cad_faces.SAGITTA_SHARE; a fillet
# torus's band and its cylinder 0.02 mm apart over 21 mm failed the seam test at 1e-3)


def _built(cap: CapPiece):
    return lambda stripes, end: cap


def _facet_caps(path: str, face: Any, options: Options) -> list[CapPiece]:
    """A freeform face as exactly developable pieces of its own mesh's simplified facets
    (meshes/divide.py), each within the tolerance of the mesh. A face small against the tolerance
    (its mesh would collapse whole) is simplified at a tenth of its own size instead."""
    import dataclasses

    from .divide import divide_into_facets, facet_pieces, slivers
    from .seams import CHECKED_SEAM_SHARE
    from .simplify import rim_edges

    mesh: MeshInput = validate_mesh(path, face.mesh_vertices, face.mesh_triangles)
    size = float(np.linalg.norm(np.ptp(mesh.vertices, axis=0)))
    tolerances = [options.tolerance] + [t for t in (0.1 * size, 0.01 * size) if t < options.tolerance]
    for k, tol in enumerate(tolerances):
        opts = options if tol == options.tolerance else dataclasses.replace(options, tolerance=tol)
        try:
            division = divide_into_facets(mesh.vertices, mesh.faces, opts, path, shared_rim=True)
            v3, pieces, _ = facet_pieces(division, opts)
        except ValueError:  # every facet collapsed
            if k == len(tolerances) - 1:
                raise
            continue
        if pieces:
            break
    # a sliver of the face's mesh (a triangle 3.5 mm long and 0.09 mm wide along a lofted rib's
    # foot) would put a second side beside a neighbour's seam
    dropped = slivers(v3, pieces, CHECKED_SEAM_SHARE * options.tolerance, rim=mesh.vertices[rim_edges(mesh.faces)])
    return [CapPiece(v3[p.vertex_ids], p.flat, p.triangles, p.outline, max_deviation=p.stats.max_deviation,
                     mean_deviation=p.stats.mean_deviation) for k, p in enumerate(pieces) if k not in dropped]


def step_parts(data: StepInput, options: Options) -> tuple[list[Part], dict[str, Any]]:
    from .cad_faces import BANDED_KINDS, EXACT_KINDS, exact_pieces

    parts: list[Part] = []
    faces_info = []
    for face in data.faces:
        name = f"F{face.tag}"
        exact = exact_pieces(face, options.tolerance) if face.kind in EXACT_KINDS + BANDED_KINDS else None
        if exact:
            caps = [("lo", f"P{k}", _built(cap)) for k, cap in enumerate(exact, start=1)]
            parts.append(Part(name, "face", None, None, caps=caps,
                              info={"face": face.tag, "type": face.kind, "sampled": "unrolled exactly"}))
            faces_info.append({"face": face.tag, "type": face.kind, "as": "exact", "pieces": len(exact)})
            continue
        if face.inside.all() and GRID_FACES:
            surface = GridSurface(face.grid)
            parts.append(Part(name, "face", surface, None, margin=surface.interpolation_gap(),
                              info={"face": face.tag, "type": face.kind, "sampled": "grid in (u, v)"}))
            faces_info.append({"face": face.tag, "type": face.kind, "as": "grid"})
            continue
        facets = _facet_caps(data.path, face, options)
        for cap in facets:
            cap.level = -float(face.tag)  # (a facet piece: measured again against the whole part, _remeasure)
        caps = [("lo", f"P{k}", _built(cap)) for k, cap in enumerate(facets, start=1)]
        parts.append(Part(name, "face", None, None, caps=caps,
                          info={"face": face.tag, "type": face.kind, "sampled": "facets of its mesh"}))
        faces_info.append({"face": face.tag, "type": face.kind, "as": "facets", "pieces": len(facets)})
    _sew(parts, data, options)
    return parts, {"faces": faces_info, "units": data.units}


def _sew(parts: list[Part], data: StepInput, options: Options) -> None:
    """The seams between the faces' pieces made to run through the same points (cad_faces.sew_seams),
    and the facet pieces measured against the whole part (_remeasure)."""
    from .cad_faces import sew_seams
    from .simplify import SAMPLE_SPACING

    caps = [(part, k, build(None, end)) for part in parts for k, (end, _, build) in enumerate(part.caps)]
    if not caps:
        return
    pts = data.points.reshape(-1, 3)
    diagonal = float(np.linalg.norm(pts.max(axis=0) - pts.min(axis=0)))
    sewn = sew_seams([c for _, _, c in caps], max(SEAM_REACH_SHARE * options.tolerance, 1e-9 * diagonal))
    _remeasure(sewn, data, SAMPLE_SPACING * options.tolerance)
    for (part, k, _), cap in zip(caps, sewn, strict=True):
        end, name, _ = part.caps[k]
        part.caps[k] = (end, name, _built(cap))


def _remeasure(caps: list[CapPiece], data: StepInput, spacing: float) -> None:
    """A facet piece's deviation as the checkers measure it: the piece, sampled ``spacing`` fine inside
    its triangles, to the whole part, and its own face's mesh, sampled as finely, to the nearest piece
    of any face (the facets of a face measured against that face alone over-state it where they cut a
    corner towards the face's neighbour). Exact pieces keep their own, exact figure."""
    from ..distance import TriangleSearch, farthest_on_triangles, surface_samples

    facet = [c for c in caps if c.level < 0]
    if not facet:
        return
    offsets = np.cumsum([0] + [len(f.mesh_vertices) for f in data.faces])
    v = np.vstack([f.mesh_vertices for f in data.faces])
    t = np.vstack([f.mesh_triangles + o for f, o in zip(data.faces, offsets, strict=False)])
    part = TriangleSearch(v[t])
    pieces = TriangleSearch(np.vstack([c.points[c.triangles] for c in caps]))
    faces = {f.tag: f for f in data.faces}
    cover = {tag: float(pieces.distances(surface_samples(faces[tag].mesh_vertices, faces[tag].mesh_triangles,
                                                         spacing)).max())
             for tag in sorted({int(-c.level) for c in facet})}
    # every facet piece's triangles measured in one pass (one lattice, one budget for the fine samples)
    first = np.cumsum([0] + [len(c.points) for c in facet])
    points = np.vstack([c.points for c in facet])
    triangles = np.vstack([c.triangles + o for c, o in zip(facet, first, strict=False)])
    counts = [len(c.triangles) for c in facet]
    hug = farthest_on_triangles(part, points, triangles, spacing)
    tri = points[triangles]
    near = part.distances(np.vstack([points, tri.mean(axis=1)]))
    starts = np.cumsum([0] + counts[:-1])
    hug_max = np.maximum.reduceat(hug, starts)
    for k, cap in enumerate(facet):
        at_points = near[first[k]:first[k + 1]]
        at_centres = near[len(points) + starts[k]:len(points) + starts[k] + counts[k]]
        cap.max_deviation = max(float(hug_max[k]), min(cover[int(-cap.level)], cap.max_deviation))
        cap.mean_deviation = float(np.concatenate([at_points, at_centres]).mean())
        cap.level = 0.0
