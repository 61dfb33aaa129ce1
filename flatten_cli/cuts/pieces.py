"""Pieces of any input cut along style lines: its surface as triangles, divided into facets within
the tolerance (meshes/divide.py), the facets split along the curves, and pieces grown (or, with
--max-strain, merged) in each region without crossing a cut."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..options import Options

__all__ = ["cut_parts", "surface_triangles", "grid_mesh"]


def _zip_rows(a: np.ndarray, b: np.ndarray, ja: np.ndarray, jb: np.ndarray) -> np.ndarray:
    """Triangles between two rows of vertex ids a (p,) and b (q,) at grid columns ja, jb (both
    increasing from the same first to the same last column): each step advances the row whose
    next column comes first, so no triangle spans more than the coarser row's step."""
    if len(a) == 1 or len(b) == 1:  # a pole: a fan
        fan, ring = (a[0], b) if len(a) == 1 else (b[0], a)
        tri = np.column_stack([np.full(len(ring) - 1, fan), ring[:-1], ring[1:]])
        return tri[:, [0, 2, 1]] if len(a) == 1 else tri
    keys = np.concatenate([0.5 * (ja[1:] + ja[:-1]), 0.5 * (jb[1:] + jb[:-1])])
    from_a = np.concatenate([np.ones(len(a) - 1, dtype=bool), np.zeros(len(b) - 1, dtype=bool)])
    order = np.argsort(keys, kind="stable")
    step_a = from_a[order]
    i = np.concatenate([[0], np.cumsum(step_a)])  # position along a before each step
    j = np.concatenate([[0], np.cumsum(~step_a)])
    i0, j0 = i[:-1], j[:-1]
    # orientation as the grid's own cells a-b-d / a-d-c (row a above row b in i)
    tri_a = np.column_stack([a[i0], a[np.minimum(i0 + 1, len(a) - 1)], b[j0]])
    tri_b = np.column_stack([a[i0], b[np.minimum(j0 + 1, len(b) - 1)], b[j0]])
    return np.where(step_a[:, None], tri_a, tri_b)


def grid_mesh(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A grid as well-shaped triangles: each row keeps as many of its columns as its length
    needs (a row that shrinks to a pole keeps few, the pole one), consecutive rows zipped
    together. The points are the grid's own; only the slivers of a thin row are gone."""
    pts = np.asarray(points, dtype=float)
    row_len = np.linalg.norm(np.diff(pts, axis=1), axis=2).sum(axis=1)
    col_len = np.linalg.norm(np.diff(pts, axis=0), axis=2).sum(axis=0)
    if col_len.min() < 1e-9 * max(col_len.max(), 1e-300) < row_len.min():  # poles at the ends of columns
        pts, row_len = pts.transpose(1, 0, 2), col_len
    nv, nu = pts.shape[:2]
    longest = max(float(row_len.max()), 1e-300)
    vertices, rows, cols = [], [], []
    total = 0
    for i in range(nv):
        if row_len[i] <= 1e-9 * longest:
            keep = np.array([0])
        else:
            n = int(np.clip(np.ceil((nu - 1) * row_len[i] / longest), 2, nu - 1))
            keep = np.unique(np.round(np.linspace(0, nu - 1, n + 1)).astype(np.int64))
        vertices.append(pts[i, keep])
        rows.append(total + np.arange(len(keep)))
        cols.append(keep.astype(float) if len(keep) > 1 else np.array([0.0]))
        total += len(keep)
    faces = [_zip_rows(rows[i], rows[i + 1], cols[i], cols[i + 1]) for i in range(nv - 1)]
    return np.vstack(vertices), np.vstack(faces).astype(np.int64)


def surface_triangles(data: Any) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (n, 3), faces (t, 3)) of the input's surface: a mesh itself, a grid's own
    triangulation (closed seams and poles weld when the facets are cleaned), every face of a STEP
    file, the grids of a section scan's parts."""
    if data.kind == "mesh":
        return np.asarray(data.vertices, dtype=float), np.asarray(data.faces, dtype=np.int64)
    if data.kind == "grid":
        return grid_mesh(np.asarray(data.points, dtype=float))
    if data.kind == "step":
        offsets = np.cumsum([0] + [len(f.mesh_vertices) for f in data.faces])
        return (np.vstack([f.mesh_vertices for f in data.faces]),
                np.vstack([f.mesh_triangles + o for f, o in zip(data.faces, offsets, strict=False)]))
    from ..errors import OptionsError

    raise OptionsError(f"--cuts takes grids, meshes and STEP files; this input is {data.kind}")


def cut_parts(data: Any, options: Options) -> Any:
    """The pieces of the input between its cuts (a PartsResult)."""
    from ..parts import PartsResult, _MeshFrame, _patch_summary
    from ..meshes.divide import divide_into_facets, facet_pieces
    from .curves import read_cuts
    from .regions import cut_division, piece_names

    curves = read_cuts(list(options.cuts))
    vertices, faces = surface_triangles(data)
    division = divide_into_facets(vertices, faces, options, data.path)
    division, regions = cut_division(division, curves, options)
    grown = division.pieces
    method = "facets, cut along the style lines"
    if options.max_strain > 0:
        from ..elastic.mesh_merge import merge_pieces

        v, f = division.facets.vertices, division.facets.faces
        grown = merge_pieces(v, f, division.neighbours, division.blocked, grown, options.max_strain,
                             options.max_ease)
        method = "facets, cut along the style lines, exact pieces merged within the strain"
    names = piece_names(regions, grown)
    points, pieces, block = facet_pieces(division, options, grown=grown, names=names)
    block["method"] = method
    areas = np.zeros(len(regions.names))
    pieces_of: list[list[str]] = [[] for _ in regions.names]
    for piece, grown_piece in zip(pieces, grown, strict=True):
        r = int(regions.of_face[grown_piece.faces[0]])
        areas[r] += piece.stats.area_3d
        pieces_of[r].append(piece.id)
    block["cuts"] = regions.block(areas, pieces_of)

    def patch(report: dict[str, Any]) -> None:
        summary = _patch_summary(report, data, block)
        if report["surface"].get("area") is None:
            report["surface"]["area"] = float(summary["area_3d"])

    return PartsResult(points, pieces, [], _MeshFrame(points[:, None, :]), "facets", 0.0, patch,
                       all(p.stats.within_tolerance for p in pieces))
