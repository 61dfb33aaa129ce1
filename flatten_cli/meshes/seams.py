"""Outlines resolved finely where pieces meet.

Near a junction (where three pieces meet: a cap's section ending on the band's rim) and where a
piece's side leaves a seam at a grazing angle, a piece's outline runs close to a neighbour's
boundary without lying on it. (meshes/flatten.py refines the pieces of curved caps and of their bands; a
neck's junction keeps its own marks, bodies._marked.) There its edges are cut into
short ones, at most REFINED_SHARE of the tolerance long, so that whatever compares the pieces'
outlines by proximity (a seam check, a nesting clearance) sees the same length on both sides of a
seam, to within a short edge, whatever the angle at which the two boundaries part.

The new points lie on the edges, in 3D and in the plane, so nothing moves and every edge keeps
its length: the triangle on a cut edge becomes a fan from its third corner. Pieces sharing an
edge get the same points, with the same vertex ids, so seams stay sewn vertex for vertex.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..check import NEAR_SEAM_SHARE as CHECKED_SEAM_SHARE  # a seam check's reach: as `flatten check` pairs outlines
from ..distance import points_to_segments
from ..model import FlatPiece

__all__ = ["CHECKED_SEAM_SHARE", "NEAR_SHARE", "REFINED_SHARE", "refine_near_junctions", "cut_at_corners",
           "split_outline_edges"]

NEAR_SHARE = 1.0  # of the tolerance: an edge this close to a piece it does not border is refined there
REFINED_SHARE = 0.02  # of the tolerance: the longest edge there
FOLD_SHARE = 0.01  # of the reach: a piece's outline coming back this close to itself folds there
_SEARCH_STEPS = 40  # of the bisections along an edge (each halves the interval: to 1e-12 of the edge)


def _nearest_param(a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray) -> np.ndarray:
    """(m,) the parameter t of the point a + t (b - a) of each segment a-b nearest its segment c-d
    (the clamped solution of the two segments' closest points; one of them where they run parallel)."""
    u, v, w = b - a, d - c, a - c
    uu, vv = np.einsum("ij,ij->i", u, u), np.einsum("ij,ij->i", v, v)
    uv, uw, vw = np.einsum("ij,ij->i", u, v), np.einsum("ij,ij->i", u, w), np.einsum("ij,ij->i", v, w)
    tiny = 1e-300
    denominator = uu * vv - uv * uv
    t = np.where(denominator > 1e-12 * uu * vv, np.clip((uv * vw - uw * vv) / np.maximum(denominator, tiny), 0, 1), 0.0)
    s = (uv * t + vw) / np.maximum(vv, tiny)  # along c-d
    t = np.where(s < 0, np.clip(-uw / np.maximum(uu, tiny), 0, 1),
                 np.where(s > 1, np.clip((uv - uw) / np.maximum(uu, tiny), 0, 1), t))
    return np.where(uu > tiny, t, 0.0)


def _near_intervals(a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray, reach: float, touch: float
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Where along each segment a-b the segment c-d is within reach but does not touch it (is
    farther than touch): (near (m,) bool, spans (m, 2, 2) the two intervals [t0, t1] of
    a + t (b - a), either of which may be empty (t0 > t1); for pairs not near, empty). The distance
    is convex in t (distance to a convex set along a line): each level set is one interval around
    the nearest point, its ends found by bisection, only for the pairs that come within reach."""
    best = _nearest_param(a, b, c, d)
    least = points_to_segments(a + best[:, None] * (b - a), c, d)

    def edge_of(k: np.ndarray, outside: float, level: float) -> np.ndarray:
        """The end, towards t = outside, of the stretch of pairs k within level (from their nearest points)."""
        a_k, ab_k, c_k, d_k = a[k], b[k] - a[k], c[k], d[k]  # gathered once for the bisection

        def gap(t: np.ndarray) -> np.ndarray:
            return points_to_segments(a_k + t[:, None] * ab_k, c_k, d_k)

        inside, far = best[k], np.full(len(k), outside)
        fixed = gap(far) <= level  # the whole side is within
        for _ in range(_SEARCH_STEPS):
            middle = 0.5 * (inside + far)
            within = gap(middle) <= level
            inside, far = np.where(within, middle, inside), np.where(within, far, middle)
        return np.where(fixed, far, inside)

    spans = np.stack([np.column_stack([best, best - 1]), np.column_stack([best + 1, best])], axis=1)  # empty
    within = np.flatnonzero(least <= reach)
    if len(within):
        s0, s1 = best[within].copy(), best[within].copy()
        touching = np.flatnonzero(least[within] <= touch)
        if len(touching):
            s0[touching] = edge_of(within[touching], 0.0, touch)
            s1[touching] = edge_of(within[touching], 1.0, touch)
        t0, t1 = edge_of(within, 0.0, reach), edge_of(within, 1.0, reach)
        spans[within] = np.stack([np.column_stack([t0, s0]), np.column_stack([s1, t1])], axis=1)
    near = np.zeros(len(a), dtype=bool)
    near[within] = True
    return near & ((spans[:, 0, 1] - spans[:, 0, 0] > 0) | (spans[:, 1, 1] - spans[:, 1, 0] > 0)), spans


@dataclasses.dataclass(frozen=True)
class _OutlineEdges:
    """Every outline edge of every piece: its piece (e,), position in that outline (e,), the vertex
    ids of its two ends (e,) each, and its key (e,) into keys (u, 2), the unique edges (lo, hi)."""

    piece: np.ndarray
    position: np.ndarray
    start: np.ndarray
    end: np.ndarray
    keys: np.ndarray
    edge: np.ndarray


def _outline_edges(pieces: list[FlatPiece]) -> _OutlineEdges:
    piece, position, start, end = [], [], [], []
    for k, p in enumerate(pieces):
        ids, outline = np.asarray(p.vertex_ids, dtype=np.int64), np.asarray(p.outline, dtype=np.int64)
        piece.append(np.full(len(outline), k))
        position.append(np.arange(len(outline)))
        start.append(ids[outline])
        end.append(ids[np.roll(outline, -1)])
    piece_, position_, start_, end_ = (np.concatenate(x) for x in (piece, position, start, end))
    keys, edge = np.unique(np.column_stack([np.minimum(start_, end_), np.maximum(start_, end_)]), axis=0,
                           return_inverse=True)
    return _OutlineEdges(piece_, position_, start_, end_, keys, edge.ravel())


def _refined_params(points: np.ndarray, lo: np.ndarray, hi: np.ndarray, owners: np.ndarray, slit: np.ndarray,
                    reach: float, only: np.ndarray | None = None, around: np.ndarray | None = None
                    ) -> dict[int, list[tuple[float, float]]]:
    """For each edge (lo[e], hi[e]) of the outlines (unique), owned by the pieces owners[e] (2,)
    (-1: none), the intervals of its parameter (from lo to hi) lying within reach of an edge of a
    piece that does not own it, where the two do not simply coincide. slit (e,) bool: the edge
    is on both sides of a cut within one piece (a closed band's seam), left as it is. only (q, 2):
    pairs of pieces (either order); when given, an edge is refined only near its pair's edges.
    around (k,): pieces; when given (in place of only), an edge is refined where it or the edge
    near it is one of theirs."""
    from scipy.spatial import cKDTree

    a, b = points[lo], points[hi]
    length = np.linalg.norm(b - a, axis=1)
    # samples no farther apart than the reach: two edges within reach have samples within twice it
    count = np.maximum(np.ceil(length / reach).astype(np.int64) + 1, 2)
    if only is not None and around is None:  # (only the pairs' pieces' edges can be kept, either side)
        count[~np.isin(owners, only).any(axis=1)] = 0
    edge = np.repeat(np.arange(len(lo)), count)
    first = np.concatenate([[0], np.cumsum(count)[:-1]])
    t = (np.arange(len(edge)) - np.repeat(first, count)) / np.repeat(np.maximum(count - 1, 1), count)
    samples = a[edge] + t[:, None] * (b - a)[edge]
    pairs = cKDTree(samples).query_pairs(2.0 * reach, output_type="ndarray")
    e, f = edge[pairs[:, 0]], edge[pairs[:, 1]]
    e, f = np.concatenate([e, f]), np.concatenate([f, e])
    foreign = ((owners[f] >= 0) & (owners[f] != owners[e][:, :1]) & (owners[f] != owners[e][:, 1:])).any(axis=1)
    scale = 1e-9 * max(float(np.ptp(points, axis=0).max()), 1e-300)
    # a fold of one piece's outline (a section up a wall and back, closed by a dart): both sides
    # are that piece's, so no neighbour has a seam to match there; its edges stay as they are
    own = (e != f) & (owners[e] == owners[f]).all(axis=1)
    middle = 0.5 * (a + b)
    folded = np.unique(e[own][points_to_segments(middle[e[own]], a[f[own]], b[f[own]]) <= FOLD_SHARE * reach])
    keep = foreign & ~np.isin(e, folded) & ~slit[e]
    if around is not None:
        keep &= np.isin(owners[e], around).any(axis=1) | np.isin(owners[f], around).any(axis=1)
    elif only is not None:
        span = int(max(owners.max(), only.max(initial=0))) + 2
        both_orders = np.vstack([only, only[:, ::-1]])
        wanted = (both_orders[:, 0] + 1) * span + both_orders[:, 1] + 1
        paired = np.zeros(len(e), dtype=bool)
        for i in (0, 1):
            for j in (0, 1):
                paired |= np.isin((owners[e, i] + 1) * span + owners[f, j] + 1, wanted)
        keep &= paired
    e, f = e[keep], f[keep]
    if len(e) == 0:
        return {}
    both = np.unique(np.column_stack([e, f]), axis=0)
    e, f = both[:, 0], both[:, 1]
    near, spans = _near_intervals(a[e], b[e], a[f], b[f], reach, scale)
    e, spans = np.repeat(e[near], 2), spans[near].reshape(-1, 2)
    live = spans[:, 1] > spans[:, 0]
    e, t0, t1 = e[live], spans[live, 0], spans[live, 1]
    found: dict[int, list[tuple[float, float]]] = {}
    for k, start, stop in sorted(zip(e.tolist(), t0.tolist(), t1.tolist(), strict=True)):
        merged = found.setdefault(k, [])
        if merged and start <= merged[-1][1]:  # overlapping the one before: one interval
            merged[-1] = (merged[-1][0], max(merged[-1][1], stop))
        else:
            merged.append((start, stop))
    return found


def split_outline_edges(piece: FlatPiece, splits: list[tuple[int, np.ndarray, np.ndarray]]) -> FlatPiece:
    """The piece with points inserted into outline edges, each edge's triangle a fan from its
    third corner (a triangle on two such edges is fanned twice, the second time the fan's
    triangle on that edge). splits: (outline position, params (n,) ascending along the
    outline's direction in (0, 1), their vertex ids (n,)); the piece's vertex ids, flat points,
    triangles and outline grow, its stats stay."""
    ids = np.asarray(piece.vertex_ids, dtype=np.int64)
    flat = np.asarray(piece.flat, dtype=float)
    outline = np.asarray(piece.outline, dtype=np.int64)
    triangles = np.asarray(piece.triangles, dtype=np.int64)
    following = np.roll(outline, -1)
    wanted = {(min(int(outline[p]), int(following[p])), max(int(outline[p]), int(following[p]))) for p, _, _ in splits}
    # the triangle on each edge to split, and on the other edges of those triangles
    corner_pairs = np.sort(triangles[:, [[0, 1], [1, 2], [2, 0]]], axis=2)
    code = corner_pairs[..., 0] * (len(flat) + 1) + corner_pairs[..., 1]
    wanted_code = np.array([u * (len(flat) + 1) + w for u, w in wanted], dtype=np.int64)
    rows = np.flatnonzero(np.isin(code, wanted_code).any(axis=1))
    owner: dict[tuple[int, int], int] = {}
    for r in rows.tolist():
        for i, j in ((0, 1), (1, 2), (2, 0)):
            a, b = int(triangles[r, i]), int(triangles[r, j])
            owner[(min(a, b), max(a, b))] = r
    tri_list = triangles.tolist()
    dropped: set[int] = set()
    new_flat, new_ids, inserts = [flat], [ids], []
    count = len(flat)
    for position, params, point_ids in splits:
        u, w = int(outline[position]), int(following[position])
        found = owner.get((min(u, w), max(u, w)))
        if found is None:
            continue
        corner = tri_list[found]
        c = next(x for x in corner if x != u and x != w)
        added = list(range(count, count + len(params)))
        new_flat.append(flat[u] + params[:, None] * (flat[w] - flat[u]))
        new_ids.append(point_ids)
        count += len(params)
        at = corner.index(u)
        chain = [u, *added, w] if corner[(at + 1) % 3] == w else [w, *added[::-1], u]
        first_fan = len(tri_list)
        tri_list += [[chain[i], chain[i + 1], c] for i in range(len(chain) - 1)]
        dropped.add(found)
        # the triangle's other two edges now lie in the fan's first and last triangles
        owner[(min(chain[0], c), max(chain[0], c))] = first_fan
        owner[(min(chain[-1], c), max(chain[-1], c))] = len(tri_list) - 1
        inserts.append((position + 1, np.asarray(added, dtype=np.int64)))
    if not inserts:
        return piece
    for place, extra in sorted(inserts, key=lambda item: -item[0]):
        outline = np.insert(outline, place, extra)
    kept = np.array([i for i in range(len(tri_list)) if i not in dropped], dtype=np.int64)
    return dataclasses.replace(piece, vertex_ids=np.concatenate(new_ids), flat=np.vstack(new_flat),
                               triangles=np.asarray(tri_list, dtype=np.int64)[kept], outline=outline)


def refine_near_junctions(points_3d: np.ndarray, pieces: list[FlatPiece], tolerance: float,
                          only: np.ndarray | None = None, reach_share: float = NEAR_SHARE,
                          step_share: float = REFINED_SHARE, around: np.ndarray | None = None
                          ) -> tuple[np.ndarray, list[FlatPiece]]:
    """The pattern's 3D points (with the new ones appended) and its pieces, their outline edges
    cut short where they run within reach_share * tolerance of a piece they do not border (with
    only (q, 2), of their pair's piece in those pairs of piece indices; with around (k,), where
    they or that piece are one of those): into edges at most step_share * tolerance long.

    points_3d : (n, 3) float, the table the pieces' vertex_ids index
    """
    if len(pieces) < 2 or not tolerance > 0:
        return points_3d, pieces
    reach, step = reach_share * tolerance, step_share * tolerance
    edges = _outline_edges(pieces)
    piece, keys, edge = edges.piece, edges.keys, edges.edge
    # up to two owners per edge (its pieces on either side), the smallest and the largest index
    smallest = np.full(len(keys), len(pieces), dtype=np.int64)
    largest = np.full(len(keys), -1, dtype=np.int64)
    np.minimum.at(smallest, edge, piece)
    np.maximum.at(largest, edge, piece)
    owners = np.column_stack([smallest, np.where(largest != smallest, largest, -1)])
    # an edge twice in one piece's outline: the two sides of a cut within it
    pair_keys, uses = np.unique(np.column_stack([edge, piece]), axis=0, return_counts=True)
    slit = np.zeros(len(keys), dtype=bool)
    slit[pair_keys[uses > 1, 0]] = True
    found = _refined_params(points_3d, keys[:, 0], keys[:, 1], owners, slit, reach, only, around)
    if not found:
        return points_3d, pieces
    length = np.linalg.norm(points_3d[keys[:, 1]] - points_3d[keys[:, 0]], axis=1)
    params: dict[int, np.ndarray] = {}
    for k, spans in found.items():
        parts = []
        for t0, t1 in spans:
            n = max(int(np.ceil((t1 - t0) * length[k] / step)), 1)
            parts.append(t0 + (t1 - t0) * np.arange(n + 1) / n)
        # points closer than a millionth of the tolerance to the one before (or to an end) are one point:
        # an interval's end on another's, or on the edge's end, would leave an edge of no length
        t = np.unique(np.concatenate([[0.0], *parts, [1.0]]))
        apart = np.diff(t) * length[k] > 1e-6 * tolerance
        t = t[1:][apart]
        t = t[:-1] if len(t) and t[-1] == 1.0 else t
        t = t[(t > 0.0) & (t < 1.0)]
        if len(t) and (1.0 - t[-1]) * length[k] <= 1e-6 * tolerance:
            t = t[:-1]
        if len(t):
            params[k] = t
    return _cut_edges(points_3d, pieces, edges, params)


def _cut_edges(points_3d: np.ndarray, pieces: list[FlatPiece], edges: _OutlineEdges, params: dict[int, np.ndarray]
               ) -> tuple[np.ndarray, list[FlatPiece]]:
    """The points (new ones appended) and the pieces with the unique outline edges edges.keys[k]
    (lo, hi) cut at params[k] (ascending in (0, 1), from lo), in every piece whose outline runs along them."""
    if not params:
        return points_3d, pieces
    piece, position, start, keys, edge = edges.piece, edges.position, edges.start, edges.keys, edges.edge
    point_ids: dict[int, np.ndarray] = {}
    new_points = []
    total = len(points_3d)
    for k, t in params.items():
        point_ids[k] = total + np.arange(len(t))
        total += len(t)
        a, b = points_3d[keys[k, 0]], points_3d[keys[k, 1]]
        new_points.append(a + t[:, None] * (b - a))
    per_piece: dict[int, list[tuple[int, np.ndarray, np.ndarray]]] = {}
    for i in np.flatnonzero(np.isin(edge, np.fromiter(params, dtype=np.int64))).tolist():
        k = int(edge[i])
        t, ids = params[k], point_ids[k]
        if start[i] != keys[k, 0]:  # the outline walks this edge from hi to lo
            t, ids = 1.0 - t[::-1], ids[::-1]
        per_piece.setdefault(int(piece[i]), []).append((int(position[i]), t, ids))
    refined = list(pieces)
    for k, splits in per_piece.items():
        refined[k] = split_outline_edges(pieces[k], splits)
    return np.vstack([points_3d, *new_points]), refined


def _parting(edges: _OutlineEdges, rows: np.ndarray, corner: int, shared: np.ndarray) -> np.ndarray:
    """The unique edges (keys) among the outline edges rows that end at corner and are not shared."""
    at = rows[(edges.start[rows] == corner) | (edges.end[rows] == corner)]
    return np.unique(edges.edge[at][~np.isin(edges.edge[at], shared)])


def cut_at_corners(points_3d: np.ndarray, pieces: list[FlatPiece], uneven: list[tuple[int, int, float]],
                   reach: float) -> tuple[np.ndarray, list[FlatPiece]]:
    """The points and pieces with b's outline cut short at the corners it shares with a, for each
    (a, b, deficit) in uneven: piece a's boundary measures deficit more along b's than b's along a's.

    Where two pieces' outlines part at a shared corner, an edge of a's at the corner shorter than
    two reaches lies within reach of b's boundary by its midpoint, so a seam check counts it for b,
    while b's long edge there counts nothing for a (a CAD part's bottom face meeting a cone's facets
    at one corner: 0.08 for 0, twice). b's long edge at the corner is cut that far from it (at most
    1.8 reaches: the short part's midpoint lies within reach of the corner, the rest's beyond), so
    both sides count the same. Edges the two share are left alone.
    """
    if not uneven:
        return points_3d, pieces
    edges = _outline_edges(pieces)
    keys, edge, start = edges.keys, edges.edge, edges.start
    length = np.linalg.norm(points_3d[keys[:, 1]] - points_3d[keys[:, 0]], axis=1)
    by_piece = np.argsort(edges.piece, kind="stable")  # each piece's outline edges: one sort, not a scan a pair
    rows_of = np.split(by_piece, np.cumsum(np.bincount(edges.piece, minlength=len(pieces)))[:-1])
    short = 2.0 * reach
    wanted: dict[int, list[float]] = {}
    for a, b, deficit in uneven:
        in_a, in_b = rows_of[a], rows_of[b]
        shared = np.intersect1d(edge[in_a], edge[in_b])
        for corner in np.intersect1d(start[in_a], start[in_b]).tolist():
            at_a, at_b = _parting(edges, in_a, corner, shared), _parting(edges, in_b, corner, shared)
            excess = length[at_a][length[at_a] <= short].sum() - length[at_b][length[at_b] <= short].sum()
            for k in at_b[length[at_b] > short].tolist():
                cut = min(excess, deficit, 0.9 * short)
                if cut <= 1e-9 * length[k]:
                    break
                wanted.setdefault(k, []).append(cut / length[k] if keys[k, 0] == corner else 1.0 - cut / length[k])
                excess, deficit = excess - cut, deficit - cut
            if deficit <= 0:
                break
    params: dict[int, np.ndarray] = {}
    for k, cuts in wanted.items():  # cuts wanted by two pairs a hair apart are one
        t = np.unique(cuts)
        params[k] = t[np.concatenate([[True], np.diff(t) * length[k] > 1e-9 * reach])]
    return _cut_edges(points_3d, pieces, edges, params)
