"""Exact pieces (stripes, caps, facet pieces, elastic bands) cut along the style lines.

The pieces' 3D triangles make one mesh (they share their vertices along common directrices); the
curves are laid into it as edges (insert.py), every split made in a triangle's own plane, so each
new corner's place on the sheet is its barycentric image in its piece's flat triangle and every
edge keeps its length (or its strain). Each piece then falls apart into the parts between the
cuts. A ring that only had to be opened somewhere (a tube's stripe, cut across by the style line)
is joined again across its old seam, so it opens along the cut instead. A part that a cut does
not cut through (the tip of a dart inside it, a small loop inside it) is split across its width
there, so every piece stays a simple polygon and no piece runs across a cut.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..model import FlatPiece
from .curves import CutCurve
from .insert import MIN_SAMPLES, CutMesh, EdgeKeys, edge_mask, edge_set, lay_along, lay_curves
from .regions import SPLIT_NAME, face_components, find_regions

__all__ = ["clip_pieces", "ClippedPattern"]

MAX_SPLITS = 40  # parts split across their width (dart tips, inner loops) before giving up


@dataclass
class ClippedPattern:
    points_3d: np.ndarray
    pieces: list[FlatPiece]
    block: dict[str, Any]  # the report's "cuts": regions, curves
    lines: list[np.ndarray]  # the style lines as laid (k, 3) each


@dataclass
class _Part:
    """One piece-to-be: the faces (into the cut mesh) of one source piece between the cuts."""

    source: int
    faces: np.ndarray  # (f,) into the cut mesh
    vertex_ids: np.ndarray  # (n,) into the cut mesh's vertices
    flat: np.ndarray  # (n, 2)
    triangles: np.ndarray  # (f, 3) into the part's vertices
    sources: tuple[int, ...] = ()  # elastic parts merged into this one: every source piece


def _weld(points: np.ndarray, ids: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Coincident 3D points made one vertex (parts of a STEP file, caps on rims): (table, new ids)."""
    from ..meshes.clean import weld_points

    first, inverse = weld_points(points)
    return points[first], inverse[ids]


def _flat_corners(mesh: CutMesh, source_flat: np.ndarray, source_ids: np.ndarray) -> np.ndarray:
    """(t, 3, 2): each cut face's corners on the sheet, through its parent triangle: a corner that
    is one of the parent's keeps its place, a new one is the barycentric image of its 3D point."""
    parent = mesh.parent
    p3 = mesh.vertices[source_ids[parent]]  # (t, 3, 3) the parent's corners in 3D
    q = mesh.vertices[mesh.faces]  # (t, 3, 3)
    e1, e2 = p3[:, 1] - p3[:, 0], p3[:, 2] - p3[:, 0]
    g11, g12, g22 = (np.einsum("ij,ij->i", e1, e1), np.einsum("ij,ij->i", e1, e2), np.einsum("ij,ij->i", e2, e2))
    det = np.maximum(g11 * g22 - g12 * g12, 1e-300)
    out = np.empty(mesh.faces.shape + (2,))
    f0, f1, f2 = source_flat[:, 0], source_flat[:, 1], source_flat[:, 2]
    for k in range(3):
        r = q[:, k] - p3[:, 0]
        b1, b2 = np.einsum("ij,ij->i", r, e1), np.einsum("ij,ij->i", r, e2)
        s = (g22 * b1 - g12 * b2) / det
        t = (g11 * b2 - g12 * b1) / det
        image = f0[parent] + s[:, None] * (f1[parent] - f0[parent]) + t[:, None] * (f2[parent] - f0[parent])
        same = source_ids[parent] == mesh.faces[:, k][:, None]  # a corner of the parent itself
        exact = np.where(same[:, :, None], source_flat[parent], 0.0).sum(axis=1)
        out[:, k] = np.where(same.any(axis=1)[:, None], exact, image)
    return out


def _half_edges(tri: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
    """Every triangle edge in the triangles' direction (3 t, 2), how many triangles share each one's
    undirected edge (3 t,), and the number of distinct edges."""
    directed = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]])
    n = int(tri.max()) + 1
    key = np.minimum(directed[:, 0], directed[:, 1]) * n + np.maximum(directed[:, 0], directed[:, 1])
    _, inverse, counts = np.unique(key, return_inverse=True, return_counts=True)
    return directed, counts[inverse.ravel()], len(counts)


def _parts_of(piece_faces: np.ndarray, mesh: CutMesh, corners_flat: np.ndarray, source: int) -> list[_Part]:
    """The faces of one source piece split into the parts the cuts leave (faces joined through an
    edge with the same two corners on the sheet that is not a cut)."""
    f3 = mesh.faces[piece_faces]
    flat = corners_flat[piece_faces].reshape(-1, 2)
    ids = f3.reshape(-1)
    scale = float(np.ptp(flat, axis=0).max()) or 1.0
    key = np.column_stack([ids, np.round(flat / (1e-7 * scale)).astype(np.int64)])
    _, first, local = np.unique(key, axis=0, return_index=True, return_inverse=True)
    local = local.ravel().reshape(-1, 3)
    count, label = face_components(local, mesh.cut[piece_faces].reshape(-1))
    parts = []
    for c in range(count):
        sel = np.flatnonzero(label == c)
        tri = local[sel]
        used, inverse = np.unique(tri, return_inverse=True)
        parts.append(_Part(source, piece_faces[sel], ids[first[used]], flat[first[used]], inverse.reshape(-1, 3)))
    return parts


def _loops(triangles: np.ndarray, vertex_ids: np.ndarray, cut_edges: EdgeKeys) -> tuple[list[list[int]], bool]:
    """The part's boundary loops (edges of one of its triangles only, or cut edges inside it), and
    whether the part is a disc whose outline visits each vertex once."""
    directed, uses, edges_count = _half_edges(triangles)
    once = uses == 1
    g = vertex_ids[directed]
    inner_cut = ~once & cut_edges.contains(g[:, 0], g[:, 1])
    boundary = directed[once | inner_cut]
    nxt: dict[int, list[int]] = {}
    for x, y in boundary:
        nxt.setdefault(int(x), []).append(int(y))
    simple = all(len(v) == 1 for v in nxt.values()) and not inner_cut.any()
    loops: list[list[int]] = []
    seen: set[tuple[int, int]] = set()
    for x, y in boundary:
        if (int(x), int(y)) in seen:
            continue
        loop, cur, step = [int(x)], int(y), (int(x), int(y))
        seen.add(step)
        while cur != loop[0] and len(loop) <= len(boundary):
            options = [w for w in nxt.get(cur, []) if (cur, w) not in seen]
            if not options:
                break
            seen.add((cur, options[0]))
            loop.append(cur)
            cur = options[0]
        loops.append(loop)
    euler = int(triangles.max()) + 1 - edges_count + len(triangles)
    return loops, simple and len(loops) == 1 and euler == 1


def _problem_point(part: _Part, loops: list[list[int]], cut_edges: EdgeKeys) -> np.ndarray:
    """Where a part that is not a simple disc must be split, on the sheet: the tip of a cut that
    ends inside it, else a point of its smallest boundary loop."""
    directed, uses, _ = _half_edges(part.triangles)
    g = part.vertex_ids[directed]
    outline = set(directed[uses == 1].ravel().tolist())
    inner = (uses == 2) & (directed[:, 0] < directed[:, 1]) & cut_edges.contains(g[:, 0], g[:, 1])
    degree: dict[int, int] = {}
    for w in directed[inner].ravel().tolist():
        degree[w] = degree.get(w, 0) + 1
    tips = [w for w, d in degree.items() if d == 1 and w not in outline]
    if tips:
        return part.flat[tips[0]]
    if degree:  # a cut through the part that ends on its outline at both ends, yet leaves it whole
        inner = [w for w in degree if w not in outline]
        return part.flat[inner[len(inner) // 2] if inner else next(iter(degree))]
    if len(loops) > 1:
        smallest = min(loops, key=len)
        return part.flat[smallest].mean(axis=0)
    seen: dict[int, int] = {}
    for w in loops[0]:
        seen[w] = seen.get(w, 0) + 1
    twice = [w for w, c in seen.items() if c > 1]
    return part.flat[twice[0] if twice else loops[0][0]]


def _across(part: _Part, point: np.ndarray, mesh_points: np.ndarray) -> list[np.ndarray]:
    """3D polylines of the straight line across the part's narrow width through point (on the
    sheet), inside the part: where it runs over the part's triangles, mapped to 3D."""
    flat = part.flat
    centred = flat - flat.mean(axis=0)
    minor = np.linalg.svd(centred, full_matrices=False)[2][-1]
    reach = float(np.ptp(flat, axis=0).max()) * 2 + 1.0
    tri2 = flat[part.triangles]
    tri3 = mesh_points[part.vertex_ids[part.triangles]]
    edge = np.linalg.norm(tri2[:, 1] - tri2[:, 0], axis=1)
    step = max(float(np.median(edge)) / 3, 1e-9 * reach)
    t = np.arange(-reach, reach + step, step)
    samples = point[None, :] + t[:, None] * minor[None, :]
    inside, mapped = _locate(samples, tri2, tri3)
    runs, current = [], []
    centre = int(np.argmin(np.abs(t)))
    for k in range(len(t)):
        if inside[k]:
            current.append(k)
        elif current:
            runs.append(current)
            current = []
    if current:
        runs.append(current)
    holding = [r for r in runs if r[0] <= centre <= r[-1]]
    if not holding:  # the point is in a hole of the part: the nearest run on either side
        before = [r for r in runs if r[-1] < centre]
        after = [r for r in runs if r[0] > centre]
        holding = ([before[-1]] if before else []) + ([after[0]] if after else [])
    return [mapped[r] for r in holding if len(r) >= 2]


def _locate(samples: np.ndarray, tri2: np.ndarray, tri3: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Which sheet points lie on the flat triangles, and their 3D images (barycentric)."""
    a, b, c = tri2[:, 0], tri2[:, 1], tri2[:, 2]
    inside = np.zeros(len(samples), dtype=bool)
    mapped = np.zeros((len(samples), 3))
    den = (b[:, 1] - c[:, 1]) * (a[:, 0] - c[:, 0]) + (c[:, 0] - b[:, 0]) * (a[:, 1] - c[:, 1])
    den = np.where(np.abs(den) > 1e-300, den, 1e-300)
    for k, p in enumerate(samples):
        l1 = ((b[:, 1] - c[:, 1]) * (p[0] - c[:, 0]) + (c[:, 0] - b[:, 0]) * (p[1] - c[:, 1])) / den
        l2 = ((c[:, 1] - a[:, 1]) * (p[0] - c[:, 0]) + (a[:, 0] - c[:, 0]) * (p[1] - c[:, 1])) / den
        l3 = 1 - l1 - l2
        hit = np.flatnonzero((l1 >= -1e-9) & (l2 >= -1e-9) & (l3 >= -1e-9))
        if len(hit):
            h = hit[0]
            inside[k] = True
            mapped[k] = l1[h] * tri3[h, 0] + l2[h] * tri3[h, 1] + l3[h] * tri3[h, 2]
    return inside, mapped


def _rejoin(parts: list[_Part], cut_edges: EdgeKeys) -> list[_Part]:
    """Parts of one source piece that meet across its own old seam (the same 3D edge on two places
    of its outline, not a cut) joined again, one moved rigidly onto the other, where the union is
    still a simple polygon that does not overlap itself."""
    from shapely.geometry import Polygon

    changed = True
    while changed and len(parts) > 1:
        changed = False
        for i in range(len(parts)):
            for j in range(len(parts)):
                if i == j:
                    continue
                joined = _join(parts[i], parts[j], cut_edges, Polygon)
                if joined is not None:
                    parts = [p for k, p in enumerate(parts) if k not in (i, j)] + [joined]
                    changed = True
                    break
            if changed:
                break
    return parts


def _boundary_edges(part: _Part) -> dict[tuple[int, int], tuple[int, int]]:
    """Directed boundary edges of a part as {(global a, global b): (local a, local b)}."""
    directed, uses, _ = _half_edges(part.triangles)
    local = directed[uses == 1]
    ends = part.vertex_ids[local]
    return {(x, y): (p, q) for (p, q), (x, y) in zip(local.tolist(), ends.tolist(), strict=True)}


def _join(a: _Part, b: _Part, cut_edges: EdgeKeys, polygon: Any) -> _Part | None:
    ea, eb = _boundary_edges(a), _boundary_edges(b)
    shared = [(x, y) for (x, y) in ea if (y, x) in eb and (min(x, y), max(x, y)) not in cut_edges]
    if not shared:
        return None
    # the rigid motion that lays b's side of the first shared edge onto a's
    x, y = shared[0]
    pa, qa = a.flat[ea[(x, y)][0]], a.flat[ea[(x, y)][1]]
    pb, qb = b.flat[eb[(y, x)][1]], b.flat[eb[(y, x)][0]]  # b runs y -> x
    da, db = qa - pa, qb - pb
    angle = np.arctan2(da[1], da[0]) - np.arctan2(db[1], db[0])
    rot = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    moved = (b.flat - pb) @ rot.T + pa
    # every shared edge must land on its partner, else the two are not one piece of the plane
    scale = float(np.ptp(np.vstack([a.flat, moved]), axis=0).max()) or 1.0
    for x, y in shared:
        la, lb = ea[(x, y)], eb[(y, x)]
        if (np.linalg.norm(a.flat[la[0]] - moved[lb[1]]) > 1e-7 * scale
                or np.linalg.norm(a.flat[la[1]] - moved[lb[0]]) > 1e-7 * scale):
            return None
    ids = np.concatenate([a.vertex_ids, b.vertex_ids])
    flat = np.vstack([a.flat, moved])
    tri = np.vstack([a.triangles, b.triangles + len(a.vertex_ids)])
    key = np.column_stack([ids, np.round(flat / (1e-7 * scale)).astype(np.int64)])
    _, first, local = np.unique(key, axis=0, return_index=True, return_inverse=True)
    joined = _Part(a.source, np.concatenate([a.faces, b.faces]), ids[first], flat[first], local.ravel()[tri])
    loops, simple = _loops(joined.triangles, joined.vertex_ids, cut_edges)
    if not simple:
        return None
    # the union's outline holds exactly the two parts' triangles: they do not overlap
    from ..methods.common import signed_areas

    outline = polygon(joined.flat[loops[0]])
    inside = float(np.abs(signed_areas(a.flat, a.triangles)).sum() + np.abs(signed_areas(b.flat, b.triangles)).sum())
    if not outline.is_valid or abs(outline.area - inside) > 1e-6 * max(outline.area, 1e-300):
        return None
    return joined


def clip_pieces(points_3d: np.ndarray, pieces: list[FlatPiece], curves: list[CutCurve], tolerance: float,
                elastic: tuple[float, float, Any] | None = None) -> ClippedPattern:
    """The pieces cut along the curves (already checked to lie on the surface). elastic: (the
    strain limit, the ease limit, the grain or None) for elastic pieces, whose parts are then
    merged with their neighbours in the same region while within both (elastic/mesh_merge.py)."""

    where = curves[0].source
    sizes = [len(p.triangles) for p in pieces]
    owner = np.repeat(np.arange(len(pieces)), sizes)
    table, welded = _weld(np.asarray(points_3d, dtype=float), np.concatenate([p.vertex_ids for p in pieces]))
    starts = np.concatenate([[0], np.cumsum([len(p.vertex_ids) for p in pieces])])
    ids_of = [welded[starts[k]:starts[k + 1]] for k in range(len(pieces))]
    faces = np.vstack([ids_of[k][p.triangles] for k, p in enumerate(pieces)])
    flat_of_face = np.concatenate([p.flat[p.triangles] for p in pieces])  # (t, 3, 2)
    ruling = np.zeros(faces.shape, dtype=bool)
    lo = np.concatenate([[0], np.cumsum(sizes)])
    for k, p in enumerate(pieces):  # a piece's own rulings only: its neighbour may run other ones
        if len(p.rulings):
            pairs = np.sort(ids_of[k][p.rulings], axis=1)
            ruling[lo[k]:lo[k + 1]] = edge_mask(faces[lo[k]:lo[k + 1]], set(map(tuple, pairs.tolist())))
    mesh = lay_along(table, faces, {"ruling": ruling}, curves, tolerance)
    splits_made = 0
    for _ in range(MAX_SPLITS + 1):
        cut_edges = EdgeKeys(edge_set(mesh.faces, mesh.cut), len(mesh.vertices))
        corners = _flat_corners(mesh, flat_of_face, faces)
        parts: list[_Part] = []
        source_of_face = owner[mesh.parent]
        order = np.argsort(source_of_face, kind="stable")
        bounds = np.searchsorted(source_of_face[order], np.arange(len(pieces) + 1))
        for k in range(len(pieces)):
            mine = order[bounds[k]:bounds[k + 1]]
            if len(mine):
                parts += _rejoin(_parts_of(mine, mesh, corners, k), cut_edges)
        bad = []
        for part in parts:
            loops, simple = _loops(part.triangles, part.vertex_ids, cut_edges)
            if not simple:
                bad.append((part, loops))
        if not bad or splits_made >= MAX_SPLITS:
            break
        extra, stops = [], np.zeros((0, 2), dtype=np.int64)
        for part, loops in bad[:1]:
            point = _problem_point(part, loops, cut_edges)
            for k, line in enumerate(_across(part, point, mesh.vertices)):
                extra.append(CutCurve(f"{SPLIT_NAME}{splits_made + 1}.{k + 1}", line, False, where))
            stops = part.vertex_ids[np.array([(w, loop[(k + 1) % len(loop)]) for loop in loops
                                              for k, w in enumerate(loop)], dtype=np.int64).reshape(-1, 2)]
        splits_made += 1
        if not extra:
            break
        mesh = _extend(mesh, extra, tolerance, where, stops)
    merged = 0
    if elastic is not None and len(parts) > 1:
        before = len(parts)
        parts = _merge_elastic(mesh, parts, elastic[0], elastic[1])
        merged = before - len(parts)
    pieces_out, regions, region_of = _assemble(mesh, parts, pieces, cut_edges, elastic)
    block = regions.block(pieces_out, region_of)
    block["splits_across"] = splits_made
    if elastic is not None:
        block["elastic_merges"] = merged
    return ClippedPattern(mesh.vertices, pieces_out, block, regions.lines)


def _merge_elastic(mesh: CutMesh, parts: list[_Part], strain: float, ease: float) -> list[_Part]:
    """Elastic parts joined with their neighbours across edges that are not cuts, while the union
    flattened again stays within the strain and every seam within the ease."""
    from ..elastic.mesh_merge import merge_pieces
    from ..meshes.clean import edge_table
    from ..meshes.unfold import GrownPiece
    from ..methods.common import boundary_loop

    _, _, neighbours = edge_table(mesh.faces)
    try:
        grown = [GrownPiece(p.faces, p.vertex_ids, p.flat, p.triangles, boundary_loop(p.triangles, len(p.vertex_ids)))
                 for p in parts]
    except ValueError:  # a part left not a disc (the splits ran out): no merging
        return parts
    source_of_face = np.empty(len(mesh.faces), dtype=np.int64)
    for p in parts:
        source_of_face[p.faces] = p.source
    out = []
    for g in merge_pieces(mesh.vertices, mesh.faces, neighbours, mesh.cut, grown, strain, ease):
        sources = tuple(sorted({int(x) for x in source_of_face[g.faces]}))
        out.append(_Part(sources[0], g.faces, g.vertices, g.flat, g.triangles, sources))
    return out


def _extend(mesh: CutMesh, extra: list[CutCurve], tolerance: float, where: str, stops: np.ndarray) -> CutMesh:
    """More cuts laid into an already cut mesh, its marks and its faces' parents kept; their ends
    run on to the stops (the edges of the part they split) or a cut."""
    marks = dict(mesh.marks)
    marks["cut"] = mesh.cut
    step = max(float(np.linalg.norm(np.diff(c.points, axis=0), axis=1).max()) for c in extra)
    again = lay_curves(mesh.vertices, mesh.faces, marks, extra, tolerance,
                       max(0.2 * tolerance, min(c.length for c in extra) / MIN_SAMPLES), 2.0 * step + tolerance,
                       where, stops)
    cut = again.cut | again.marks.pop("cut")
    return CutMesh(again.vertices, again.faces, cut, again.marks, mesh.curves + again.curves,
                   mesh.parent[again.parent])


def _assemble(mesh: CutMesh, parts: list[_Part], pieces: list[FlatPiece], cut_edges: EdgeKeys,
              elastic: tuple[float, float, Any] | None = None) -> tuple[list[FlatPiece], Any, list[int]]:
    """The parts as FlatPieces named by region (R2-S03, R2-S03b), the regions, and each piece's region."""
    from ..methods.common import areas_3d, signed_areas

    regions = find_regions(mesh)
    region, names = regions.of_face, regions.names
    ruling_edges = EdgeKeys(edge_set(mesh.faces, mesh.marks["ruling"]), len(mesh.vertices))
    out: list[FlatPiece] = []
    region_of: list[int] = []
    ordered = sorted(parts, key=lambda p: (p.source, int(region[p.faces[0]]), int(p.faces.min())))
    for part in ordered:
        source = pieces[part.source]
        r = int(region[part.faces[0]])
        loops, _ = _loops(part.triangles, part.vertex_ids, cut_edges)
        points = mesh.vertices[part.vertex_ids]
        directed = np.concatenate([part.triangles[:, [0, 1]], part.triangles[:, [1, 2]], part.triangles[:, [2, 0]]])
        ends = part.vertex_ids[directed]
        bends = ruling_edges.contains(ends[:, 0], ends[:, 1])
        rulings = np.unique(np.sort(directed[bends], axis=1), axis=0) if bends.any() else np.zeros((0, 2), np.int64)
        stats = dataclasses.replace(source.stats, area_3d=float(areas_3d(points, part.triangles).sum()),
                                    area_flat=float(np.abs(signed_areas(part.flat, part.triangles)).sum()))
        if part.sources and elastic is not None:  # merged elastic parts: flattened again, measured again
            from ..elastic.strain import strain_figures

            limit, _, grain = elastic
            figures = strain_figures(points[part.triangles], part.flat[part.triangles],
                                     None if grain is None else np.asarray(grain, dtype=float)).as_dict()
            within = (all(pieces[k].stats.within_tolerance for k in part.sources)
                      and figures["max"] <= limit * (1 + 1e-9))
            stats = dataclasses.replace(stats, strain=figures, within_tolerance=within,
                                        max_deviation=max(pieces[k].stats.max_deviation for k in part.sources))
        out.append(FlatPiece(f"{names[r]}-{source.id}", part.vertex_ids.copy(), part.flat.copy(),
                             part.triangles.copy(), np.array(loops[0], dtype=np.int64), rulings, stats))
        region_of.append(r)
    # a piece split into several in one region: a, b, c ...
    counts: dict[str, int] = {}
    for piece in out:
        counts[piece.id] = counts.get(piece.id, 0) + 1
    seen: dict[str, int] = {}
    for piece in out:
        if counts[piece.id] > 1:
            k = seen.get(piece.id, 0)
            seen[piece.id] = k + 1
            piece.id = f"{piece.id}{chr(ord('a') + k) if k < 26 else k}"
    return out, regions, region_of
