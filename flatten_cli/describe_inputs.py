"""`flatten info` for meshes, cross-sections and STEP files: counts, box, units, open/closed,
Gaussian curvature, developability and an estimate of the stripe count."""

from __future__ import annotations

from collections import Counter
from typing import Any

import numpy as np

from .options import Options

__all__ = ["describe_other", "mesh_curvature"]


def mesh_curvature(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, int]:
    """Discrete Gaussian curvature at interior vertices (angle defect over a third of the
    surrounding area), and the number of boundary edges.

    vertices : (n, 3), faces : (t, 3) ; returns K (m,) at the interior vertices used, boundary edges
    """
    p = vertices[faces]  # (t, 3, 3)
    angles = np.empty(faces.shape)
    for k in range(3):
        a, b = p[:, (k + 1) % 3] - p[:, k], p[:, (k + 2) % 3] - p[:, k]
        angles[:, k] = np.arctan2(np.linalg.norm(np.cross(a, b), axis=1), np.einsum("ij,ij->i", a, b))
    area = 0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1)
    n = len(vertices)
    angle_sum = np.bincount(faces.ravel(), weights=angles.ravel(), minlength=n)
    area_sum = np.bincount(faces.ravel(), weights=np.repeat(area / 3, 3), minlength=n)
    edges = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    uniq, counts = np.unique(edges, axis=0, return_counts=True)
    boundary = uniq[counts == 1]
    on_boundary = np.zeros(n, dtype=bool)
    on_boundary[boundary.ravel()] = True
    used = (area_sum > 0) & ~on_boundary
    return (2 * np.pi - angle_sum[used]) / area_sum[used], int(len(boundary))


def _box(pts: np.ndarray) -> str:
    lo, hi = pts.min(0), pts.max(0)
    return (f"bounding box: [{', '.join(f'{x:.6g}' for x in lo)}] .. [{', '.join(f'{x:.6g}' for x in hi)}]"
            f" (size {' x '.join(f'{x:.6g}' for x in hi - lo)})")


def _curvature_lines(K: np.ndarray, size: float) -> tuple[list[str], float]:
    finite = K[np.isfinite(K)]
    if finite.size > 100:
        lo, hi = (float(x) for x in np.percentile(finite, [0.5, 99.5]))  # facets and noise: robust ends
    else:
        lo, hi = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 0.0)
    typical = 1.0 / max(size, 1e-300) ** 2
    developable = max(abs(lo), abs(hi)) < 1e-2 * typical
    return [f"Gaussian curvature: {lo:.4g} .. {hi:.4g}", f"developable: {'yes' if developable else 'no'}"], \
        max(abs(lo), abs(hi))


def _mesh_plan(data: Any, options: Options) -> tuple[str, str, str, Any]:
    """The slicing axis, the sections' estimate and the division by facets, as `flatten run` weighs
    them: the facets first; sections only where a dry run of them on the facets (a coarse copy, cheap
    to slice) covers the mesh with no crease along the axis. Three lines, and the division (None
    where the tolerance keeps too many facets)."""
    from .errors import BudgetError
    from .meshes.bodies import axis_vector, seam_vector
    from .meshes.divide import divide_into_facets, sections_may_serve

    tol = options.tolerance
    try:
        division = divide_into_facets(data.vertices, data.faces, options, data.path)
    except BudgetError as exc:
        return ("slicing axis: not estimated", "sections: not estimated",
                f"division by facets at tolerance {tol:g}: not made: {exc}", None)
    facets = (f"division by facets at tolerance {tol:g}: {len(division.facets.faces)} facets "
              f"(deviation {division.facets.deviation:.4g}), {division.creases} crease edge(s) as seams, "
              f"{division.parts} part(s), {len(division.pieces)} pieces")
    try:
        axis = axis_vector(data.vertices, options.axis.value, data.faces)
        axis_line = f"slicing axis ({options.axis.value}): [{', '.join(f'{x:.4g}' for x in axis)}]"
        seam = seam_vector(options.seam.value)
        if not sections_may_serve(division, axis, seam):
            return (axis_line, "sections: not used (a dry run of them on the facets leaves part of the mesh "
                               "uncovered, or creases run along the axis): the run divides it by facets", facets,
                    division)
        return axis_line, _sections_estimate(division, axis, seam, tol), facets, division
    except Exception as exc:  # noqa: BLE001 - the sections' estimate is advice; the facets serve any mesh
        return "slicing axis: not estimated", f"sections: not estimated ({exc})", facets, division


def _field_plan(data: Any, options: Options, division: Any) -> str:
    """One line: whether level sets of a harmonic field can stripe the mesh, whole or cut into
    regions at its branches (how many), as `flatten run` would try them: not across a CAD part's
    creases, and on the same coarse copy of the mesh (the field over a 1.3M-triangle scan's own
    vertices took 3 minutes and 3.6 GB)."""
    from .meshes.branches import cut_each_part
    from .meshes.clean import clean_mesh
    from .meshes.fields import STILL_SHARE, body_ends, harmonic_field, still_share
    from .meshes.flatten import FIELD_COARSE_SHARE, FIELD_CREASES, FIELD_FACES, crease_length, fewer_faces
    from .meshes.slicing import mesh_components

    try:
        if division is not None:
            creases = crease_length(division) / division.mesh.diagonal
            if creases > FIELD_CREASES:
                return f"field: not used (creases {creases:.3g} diagonals long: a CAD part's edges)"
        mesh = division.reference if division is not None else clean_mesh(data.vertices, data.faces)
        mesh, spent = fewer_faces(mesh, FIELD_FACES)
        if spent > FIELD_COARSE_SHARE * options.tolerance:
            return (f"field: not used ({FIELD_FACES} faces of the mesh lie {spent:.3g} from it, over a tenth of "
                    "the tolerance)")
        v, f = mesh.vertices, mesh.faces
        count, _, part = mesh_components(len(v), f)
        shapes = []
        for k in range(count):
            ends = body_ends(v, f[part == k])
            if ends is None or still_share(v, f[part == k], harmonic_field(v, f[part == k], ends.low, ends.high)) \
                    > STILL_SHARE:
                break
            shapes.append(ends.shape)
        else:
            return f"field: level sets over the whole body ({', '.join(sorted(set(shapes)))})"
        cut = cut_each_part(v, f, options.tolerance)
        if cut is None:
            return "field: not used (a part is no sphere, disk or sleeve, nor cut into them at its branches)"
        return f"field: level sets over {cut[2]} regions, the body cut where its branches leave it"
    except Exception as exc:  # noqa: BLE001 - the field's plan is advice
        return f"field: not estimated ({exc})"


def _sections_estimate(division: Any, axis: np.ndarray, seam: np.ndarray, tol: float) -> str:
    """One line: the runs of sections along the axis (on the facets' copy) and their stripe estimate."""
    from .curvature import stripe_estimate
    from .meshes.bodies import mesh_runs
    from .readers.base import MeshInput

    facets = MeshInput("facets", "mesh", division.facets.vertices, division.facets.faces, None)
    runs, plan = mesh_runs(facets, axis, seam, tol)
    bands = sum(stripe_estimate(r.surface.points, tol) for r in runs)
    caps = sum(end == "cap" for r in runs for end in r.ends)
    gaps = len(plan.get("not_covered", []))
    return (f"estimated stripes at tolerance {tol:g}: about {bands + caps} ({len(runs)} run(s) of sections "
            f"along the axis: {bands} stripes, plus {caps} cap(s)"
            + (f"; {gaps} junction(s) they cannot sew, so a run divides it by facets" if gaps else "") + ")")


def describe_other(path: Any, data: Any, options: Options | None = None) -> list[str]:
    from .curvature import curvatures, stripe_estimate

    options = options or Options()
    tol = options.tolerance
    pts = data.points.reshape(-1, 3)
    size = float(np.linalg.norm(np.ptp(pts, axis=0)))
    units = data.units or "not stated (mm assumed)"
    lines = [f"file: {path}"]
    if data.kind == "mesh":
        from .meshes.slicing import mesh_components

        v, f = data.vertices, data.faces
        parts, _, _ = mesh_components(len(v), f)
        K, boundary = mesh_curvature(v, f)
        curv, _ = _curvature_lines(K, size)
        axis_line, sections, facets, division = _mesh_plan(data, options)
        lines += [f"kind: mesh, {len(v)} vertices, {len(f)} triangles, {parts} connected part(s)",
                  f"units: {units}", _box(pts),
                  f"closed: {'yes (no boundary edges)' if boundary == 0 else f'no ({boundary} boundary edges)'}",
                  axis_line, *curv, sections, _field_plan(data, options, division), facets]
    elif data.kind == "sections":
        from .meshes.section_stack import section_grid
        from .surface import GridSurface

        grid, closed, _ = section_grid(data, Options())
        K, _, _ = curvatures(GridSurface(grid))
        curv, _ = _curvature_lines(K[1:-1, 1:-1].ravel(), size)
        counts = [len(s) for s in data.sections]
        bands, caps = stripe_estimate(grid, tol), 2 if closed else 0
        lines += [f"kind: sections, {len(data.sections)} sections of {min(counts)} to {max(counts)} points",
                  f"units: {units}", _box(pts),
                  f"closed sections: {'yes' if closed else 'no'} (closed in u: {'yes' if closed else 'no'},"
                  " closed in v: no)", *curv,
                  f"estimated stripes at tolerance {tol:g}: about {bands + caps}"
                  + (f" ({bands} stripes, plus {caps} end caps)" if caps else "")]
    else:
        from .meshes.cad_faces import EXACT_KINDS, face_area
        from .surface import GridSurface

        allK = [np.zeros(1)]
        est = 0
        kinds = []
        exact = 0
        for face in data.faces:
            kinds.append(face.kind)
            if face.kind in EXACT_KINDS:  # developable: no curvature, one exact piece (cad_faces.py)
                exact += 1
                continue
            K, _, k_v = curvatures(GridSurface(face.grid))
            allK.append(K[1:-1, 1:-1][face.inside[1:-1, 1:-1]])
            est += stripe_estimate(face.grid, tol, k_v)
        curv, _ = _curvature_lines(np.concatenate(allK), size)
        trimmed = sum(1 for f in data.faces if not f.inside.all())
        # a face's area over its longest extent: how wide it is on the whole
        narrow = sum(1 for f in data.faces if face_area(f) < tol * float(np.ptp(f.mesh_vertices, axis=0).max()))
        kind_counts = ", ".join(f"{n} {k}" for k, n in sorted(Counter(kinds).items(), key=lambda kv: -kv[1]))
        lines += [f"kind: step, {len(data.faces)} faces ({kind_counts}), {trimmed} trimmed",
                  f"units: {units} (OpenCASCADE converts the file's unit)", _box(pts),
                  "closed: each face flattened on its own", *curv,
                  f"exact pieces: {exact} planes, cylinders and cones, about one piece each",
                  f"estimated stripes at tolerance {tol:g}: about {est} for the other {len(kinds) - exact} faces",
                  f"faces narrower than the tolerance: {narrow} (a run checks the faces' pieces first and divides "
                  "the part's triangulation by facets where they fail)"]
    return lines
