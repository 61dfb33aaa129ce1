"""Pieces for cutting: seam allowance, match marks (notches), labels and grain lines.

Runs after unrolling and before the layout, in each piece's own flat frame; the layout moves
everything stored here with its piece, and the writers only draw it.

Shared edges are found from the 3D vertex ids of the outline segments: two pieces share an edge
where their outlines run through the same 3D vertices (adjacent stripes along a directrix, the
two sides of a closed band's cut, the pieces of a stripe cut along a ruling). Notches are put at
the same 3D arc length on both sides; every outline segment is a triangle edge, which unrolling
keeps at its exact length, so the same parameter gives the same point of the seam on both pieces.
"""

from __future__ import annotations

import dataclasses
import math
import re
from dataclasses import dataclass
from typing import Any

import numpy as np
import shapely
from shapely.ops import polylabel

from .errors import OptionsError
from .layout import MITRE_LIMIT, offset_outline, valid_polygon
from .model import FlatPiece, Label
from .options import UNIT_MM, Options, Units

__all__ = [
    "SharedEdge",
    "shared_edges",
    "notch_points",
    "split_long_pieces",
    "split_where_allowance_overlaps",
    "prepare_pieces",
    "seam_summary",
    "label_anchor",
    "cut_area",
    "cutting_report",
    "cutting_pieces",
    "MAX_LABEL_MM",
]

MAX_LABEL_MM = 10.0  # piece names are never taller than this, whatever the piece size
LABEL_FRACTION = 0.25  # of the diameter of the largest circle inside the piece


@dataclass(frozen=True)
class SharedEdge:
    """A boundary curve that two pieces (or the two sides of one piece's cut) have in common.

    pieces     : (2,) the indices of the pieces on side 0 and side 1 (equal for a band's cut)
    vertex_ids : (n + 1,) int  the common 3D vertices, in order along the edge
    positions  : per side, (n + 1,) int  the outline index of each of these vertices
    length_3d  : float  arc length of the edge in 3D
    lengths    : per side, the arc length of the edge on the flat piece
    """

    pieces: tuple[int, int]
    vertex_ids: np.ndarray
    positions: tuple[np.ndarray, np.ndarray]
    length_3d: float
    lengths: tuple[float, float]

    @property
    def mismatch(self) -> float:
        return abs(self.lengths[0] - self.lengths[1])


def _signed_area(loop: np.ndarray) -> float:
    x, y = loop[:, 0], loop[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def shared_edges(pieces: list[FlatPiece], points_3d: np.ndarray) -> list[SharedEdge]:
    """Every edge two pieces share, from the 3D vertex ids of their outline segments.

    pieces    : each with ``outline`` (k,) into its vertices and ``vertex_ids`` into points_3d
    points_3d : (N, 3) float
    A shared edge is a maximal run of consecutive outline segments whose partners (the same
    segment, by vertex ids, on another piece or elsewhere on the same outline) are consecutive too.
    """
    loops = [np.asarray(p.vertex_ids, dtype=np.int64)[np.asarray(p.outline, dtype=np.int64)] for p in pieces]
    sizes = np.array([len(g) for g in loops], dtype=np.int64)
    if sizes.sum() == 0:
        return []
    starts = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    piece_of = np.repeat(np.arange(len(pieces)), sizes)
    pos = np.arange(int(sizes.sum())) - np.repeat(starts, sizes)
    g0 = np.concatenate(loops)
    g1 = np.concatenate([np.roll(g, -1) for g in loops])
    pts = np.asarray(points_3d, dtype=float)
    seg3 = np.linalg.norm(pts[g1] - pts[g0], axis=1)
    scale = float(np.ptp(pts, axis=0).max()) if len(pts) else 1.0
    live = (g0 != g1) & (seg3 > 1e-12 * max(scale, 1e-300))  # pole rows collapse to a point

    # pair the segments with the same two end vertices (either direction)
    key = np.minimum(g0, g1) * (int(pts.shape[0]) + 1) + np.maximum(g0, g1)
    idx = np.flatnonzero(live)
    order = idx[np.argsort(key[idx], kind="stable")]
    _, first, counts = np.unique(key[order], return_index=True, return_counts=True)
    pair = first[counts == 2]  # a segment of three or more outlines is not a seam
    partner = np.full(len(g0), -1, dtype=np.int64)
    partner[order[pair]] = order[pair + 1]
    partner[order[pair + 1]] = order[pair]

    # a segment continues the run of its predecessor when their partners are neighbours too
    prev = np.where(pos == 0, starts[piece_of] + sizes[piece_of] - 1, np.arange(len(g0)) - 1)
    nxt = np.where(pos == sizes[piece_of] - 1, starts[piece_of], np.arange(len(g0)) + 1)
    shared = partner >= 0
    pp = partner[prev]
    ps = np.where(shared, partner, 0)
    continues = shared & (pp >= 0) & ((pp == nxt[ps]) | (pp == prev[ps]))
    continues &= partner != prev  # the tip of a slit (a cap cut open from its pole) ends a run
    run_start = shared & ~continues

    run_of = np.full(len(g0), -1, dtype=np.int64)
    runs: list[np.ndarray] = []  # global segment indices of each run, in outline order
    for k in range(len(pieces)):
        lo, n = int(starts[k]), int(sizes[k])
        sh = shared[lo : lo + n]
        if not sh.any():
            continue
        st = run_start[lo : lo + n].copy()
        first_start = int(np.flatnonzero(st)[0]) if st.any() else int(np.flatnonzero(sh)[0])
        rotated = (np.arange(n) + first_start) % n
        st_r, sh_r = st[rotated], sh[rotated]
        st_r[0] = True
        ids = np.cumsum(st_r) - 1
        for r in range(int(ids[-1]) + 1):
            segs = lo + rotated[(ids == r) & sh_r]
            if len(segs):
                run_of[segs] = len(runs)
                runs.append(segs)

    edges: list[SharedEdge] = []
    flats = [np.asarray(p.flat, dtype=float)[np.asarray(p.outline, dtype=np.int64)] for p in pieces]
    for r, segs in enumerate(runs):
        other = int(run_of[partner[segs[0]]])
        if other <= r:  # each pair once; a run partnered with itself is a slit, not a seam
            continue
        osegs = runs[other]
        if len(osegs) != len(segs):
            continue
        a, b = int(piece_of[segs[0]]), int(piece_of[osegs[0]])
        verts = np.append(g0[segs], g1[segs[-1]])
        pos_a = np.append(pos[segs], (pos[segs[-1]] + 1) % sizes[a])
        pos_b = np.append(pos[osegs], (pos[osegs[-1]] + 1) % sizes[b])
        other_verts = np.append(g0[osegs], g1[osegs[-1]])
        if not np.array_equal(other_verts, verts):
            pos_b = pos_b[::-1]  # the usual case: the neighbour runs the other way round
        lengths = tuple(
            float(np.linalg.norm(np.diff(flats[k][p], axis=0), axis=1).sum()) for k, p in ((a, pos_a), (b, pos_b))
        )
        edges.append(SharedEdge((a, b), verts, (pos_a, pos_b), float(seg3[segs].sum()), (lengths[0], lengths[1])))
    return edges


def notch_points(edge: SharedEdge, points_3d: np.ndarray, spacing: float) -> tuple[np.ndarray, np.ndarray]:
    """Where the notches of a shared edge go: the same 3D arc lengths for both sides.

    Evenly spaced, at most ``spacing`` apart, including both ends.
    returns segment (q,) int and fraction (q,) float along the edge's polyline (vertex_ids order)
    """
    p = np.asarray(points_3d, dtype=float)[edge.vertex_ids]
    seg = np.linalg.norm(np.diff(p, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    total = float(cum[-1])
    intervals = max(1, math.ceil(total / spacing - 1e-9)) if spacing > 0 else 1
    t = np.linspace(0.0, total, intervals + 1)
    j = np.clip(np.searchsorted(cum, t, side="right") - 1, 0, len(seg) - 1)
    frac = np.clip((t - cum[j]) / np.maximum(seg[j], 1e-300), 0.0, 1.0)
    return j, frac


def _along(loop: np.ndarray, positions: np.ndarray, j: np.ndarray, frac: np.ndarray):
    """Points and unit tangents (edge order) at (segment, fraction) of an edge on a flat piece."""
    poly = loop[positions]
    start, end = poly[j], poly[j + 1]
    d = end - start
    tangent = d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-300)
    return start + frac[:, None] * d, tangent


def _anchor(outline: np.ndarray, units: Units) -> tuple[np.ndarray, float, float]:
    """Centre (2,), text height and inscribed radius of a piece's name; see label_anchor."""
    poly = valid_polygon(outline)
    if poly.is_empty or poly.area <= 0:
        centre = np.asarray(outline, dtype=float).mean(axis=0)
        return centre, MAX_LABEL_MM / UNIT_MM[units] * 0.1, 0.0
    size = math.sqrt(poly.area)
    try:
        point = polylabel(poly, tolerance=max(size * 2e-2, 1e-12))  # a label needs no more
    except Exception:  # polylabel rejects some degenerate rings; any interior point will do
        point = poly.point_on_surface()
    radius = float(poly.exterior.distance(point))
    height = min(MAX_LABEL_MM / UNIT_MM[units], LABEL_FRACTION * 2 * radius)
    return np.array([point.x, point.y]), float(height), radius


def label_anchor(outline: np.ndarray, units: Units) -> tuple[np.ndarray, float]:
    """Where to write a piece's name and how tall, so the text sits inside the piece.

    outline : (k, 2) float  boundary loop
    returns the text centre (2,) float and the text height in input units:
    min(10 mm, 0.25 x the diameter of the largest inscribed circle).
    """
    centre, height, _ = _anchor(outline, units)
    return centre, height


# ---- cutting long pieces along rulings ------------------------------------------------------


def _length_along_rulings(piece: FlatPiece) -> np.ndarray:
    """Cumulative distance (r,) between the midpoints of successive rulings on the flat piece."""
    flat = np.asarray(piece.flat, dtype=float)
    mid = flat[np.asarray(piece.rulings, dtype=np.int64)].mean(axis=1)
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(mid, axis=0), axis=1))])


def _cut_along(piece: FlatPiece, ruling: np.ndarray, points_3d: np.ndarray):
    """The two pieces either side of a ruling (2,) (local indices) of the piece, each with the
    piece's local indices it kept (sorted); None where the ruling is no chord of the outline."""
    outline = np.asarray(piece.outline, dtype=np.int64)
    where = [np.flatnonzero(outline == v) for v in ruling]
    if any(len(w) != 1 for w in where):
        return None
    i, j = sorted(int(w[0]) for w in where)
    if j - i < 2 or i + len(outline) - j < 2:
        return None  # the ruling is an outline segment already
    loops = (outline[i : j + 1], np.concatenate([outline[j:], outline[: i + 1]]))
    tri = np.asarray(piece.triangles, dtype=np.int64)
    rulings = np.asarray(piece.rulings, dtype=np.int64).reshape(-1, 2)
    n = len(piece.flat)
    parts = []
    taken = np.zeros(len(tri), dtype=bool)
    for loop in loops:
        inside = np.zeros(n, dtype=bool)
        inside[loop] = True
        mine = inside[tri].all(axis=1) & ~taken
        taken |= mine
        keep = np.unique(np.concatenate([loop, tri[mine].ravel()]))
        remap = np.full(n, -1, dtype=np.int64)
        remap[keep] = np.arange(len(keep))
        sub_rulings = rulings[inside[rulings].all(axis=1)]
        flat = np.asarray(piece.flat, dtype=float)[keep]
        ids = np.asarray(piece.vertex_ids, dtype=np.int64)[keep]
        local_tri = remap[tri[mine]]
        t3 = np.asarray(points_3d, dtype=float)[ids][local_tri]
        t2 = flat[local_tri]
        area_3d = 0.5 * float(np.linalg.norm(np.cross(t3[:, 1] - t3[:, 0], t3[:, 2] - t3[:, 0]), axis=1).sum())
        e1, e2 = t2[:, 1] - t2[:, 0], t2[:, 2] - t2[:, 0]
        area_flat = 0.5 * float(np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]).sum())
        stats = dataclasses.replace(piece.stats, area_3d=area_3d, area_flat=area_flat, rulings=len(sub_rulings))
        part = dataclasses.replace(
            piece, vertex_ids=ids, flat=flat, triangles=local_tri, outline=remap[loop],
            rulings=remap[sub_rulings], stats=stats, edges={},
        )
        parts.append((part, keep))
    if not taken.all():
        return None  # the ruling is not an edge of the triangulation
    return parts


def _split(piece: FlatPiece, cuts: np.ndarray, points_3d: np.ndarray) -> list[FlatPiece]:
    """The piece cut along its rulings ``cuts`` (indices into piece.rulings, ascending), in order."""
    rulings = np.asarray(piece.rulings, dtype=np.int64)
    start = int(rulings[0, 0])  # a vertex of the first ruling: it stays in the first part
    current = np.arange(len(piece.flat))  # original local index -> index in ``rest`` (-1: gone)
    rest: FlatPiece = piece
    parts: list[FlatPiece] = []
    for c in cuts[::-1]:  # from the far end, so ``rest`` always holds the rulings still to cut
        halves = _cut_along(rest, current[rulings[c]], points_3d)
        if halves is None:
            continue
        (first, keep_first), (second, keep_second) = halves
        if not np.isin(current[start], keep_first):
            (first, keep_first), (second, keep_second) = (second, keep_second), (first, keep_first)
        parts.insert(0, second)
        moved = np.full(len(rest.flat), -1, dtype=np.int64)
        moved[keep_first] = np.arange(len(keep_first))
        current = np.where(current >= 0, moved[np.maximum(current, 0)], -1)
        rest = first
    return [rest, *parts]


_ID = re.compile(r"^(.*?\d+)([a-z]*)$")


def _letters(k: int, count: int) -> str:
    if count <= 26:
        return chr(ord("a") + k)
    return chr(ord("a") + k // 26) + chr(ord("a") + k % 26)


def _name_by_stripe(out: list[list[FlatPiece]]) -> list[FlatPiece]:
    """Flatten the parts of each piece, named by stripe and a letter (S07a, S07b, ...), in order."""
    groups: dict[str, list[FlatPiece]] = {}
    for parts in out:
        for part in parts:
            m = _ID.match(part.id)
            groups.setdefault(m.group(1) if m else part.id, []).append(part)
    named = []
    for base, members in groups.items():
        if len(members) == 1:
            named.append(members[0])
        else:
            named += [dataclasses.replace(p, id=base + _letters(k, len(members))) for k, p in enumerate(members)]
    return named


def split_long_pieces(pieces: list[FlatPiece], points_3d: np.ndarray, max_length: float | None) -> list[FlatPiece]:
    """Cut pieces longer than ``max_length`` (along their rulings) into equal parts along rulings.

    Shorter, straighter pieces nest with much less waste; each cut is a seam like any other.
    Pieces of one stripe are named by the stripe and a letter (S07a, S07b, ...), in order.
    """
    if max_length is None:
        return list(pieces)
    if not (math.isfinite(max_length) and max_length > 0):
        raise OptionsError(f"the maximum piece length must be a number > 0, got {max_length}")
    out: list[list[FlatPiece]] = []
    for piece in pieces:
        parts = [piece]
        if len(piece.rulings) > 2:
            cum = _length_along_rulings(piece)
            count = math.ceil(cum[-1] / max_length - 1e-9)
            if count > 1:
                targets = cum[-1] * np.arange(1, count) / count
                cuts = np.unique(np.clip(np.abs(cum[None, :] - targets[:, None]).argmin(axis=1), 1, len(cum) - 2))
                parts = _split(piece, cuts, points_3d)
        out.append(parts)
    return _name_by_stripe(out)


def _allowance_encloses(piece: FlatPiece, allowance: float) -> bool:
    """Whether the seam allowance of the piece closes over a gap (a ring cut open by a narrow slit)."""
    if allowance <= 0 or len(piece.outline) < 3:
        return False
    loop = np.asarray(piece.flat, dtype=float)[np.asarray(piece.outline, dtype=np.int64)]
    grown = valid_polygon(loop).buffer(allowance, join_style="mitre", mitre_limit=MITRE_LIMIT)
    polygons = getattr(grown, "geoms", [grown])
    return any(len(g.interiors) > 0 for g in polygons)


def split_where_allowance_overlaps(pieces: list[FlatPiece], points_3d: np.ndarray,
                                   allowance: float) -> list[FlatPiece]:
    """Cut, along their middle ruling, the pieces whose allowance would close over a slit.

    A band near a pole unrolls to an almost closed ring; offset outward, the two sides of its
    narrow cut merge and the cut line would lose the whole inner edge. Half rings cut cleanly.
    """
    out: list[list[FlatPiece]] = []
    changed = False
    for piece in pieces:
        todo: list[FlatPiece] = [piece]
        parts: list[FlatPiece] = []
        while todo:
            part = todo.pop(0)
            if len(part.rulings) > 2 and len(parts) + len(todo) < 16 and _allowance_encloses(part, allowance):
                halves = _split(part, np.array([len(part.rulings) // 2]), points_3d)
                if len(halves) == 2:
                    todo[:0] = halves
                    changed = True
                    continue
            parts.append(part)
        out.append(parts)
    return _name_by_stripe(out) if changed else list(pieces)


# ---- marks ------------------------------------------------------------------------------------


def _grain_direction(piece: FlatPiece, points_3d: np.ndarray, grain: np.ndarray) -> np.ndarray | None:
    """The 3D grain direction (3,) carried onto the flat piece: area-weighted over its triangles."""
    tri = np.asarray(piece.triangles, dtype=np.int64)
    if len(tri) == 0:
        return None
    p = np.asarray(points_3d, dtype=float)[np.asarray(piece.vertex_ids, dtype=np.int64)][tri]  # (t, 3, 3)
    q = np.asarray(piece.flat, dtype=float)[tri]  # (t, 3, 2)
    e = np.stack([p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]], axis=2)  # (t, 3, 2)
    f = np.stack([q[:, 1] - q[:, 0], q[:, 2] - q[:, 0]], axis=2)  # (t, 2, 2)
    gram = np.einsum("tki,tkj->tij", e, e)
    rhs = np.einsum("tki,k->ti", e, grain)
    ok = np.abs(np.linalg.det(gram)) > 1e-300
    if not ok.any():
        return None
    coef = np.linalg.solve(gram[ok], rhs[ok][:, :, None])[:, :, 0]  # the tangent part of the grain
    flat_dir = np.einsum("tij,tj->ti", f[ok], coef)
    area = 0.5 * np.linalg.norm(np.cross(e[ok, :, 0], e[ok, :, 1]), axis=1)
    d = (flat_dir * area[:, None]).sum(axis=0)
    n = float(np.linalg.norm(d))
    return d / n if n > 1e-12 * max(float(area.sum()), 1e-300) else None


def _grain_line(poly: shapely.Polygon, centre: np.ndarray, direction: np.ndarray, fraction: float,
                barb: float) -> np.ndarray:
    """A double-headed arrow (5, 2, 2) through centre along direction, ``fraction`` of the chord."""
    reach = math.sqrt(poly.area) + poly.length
    chord = shapely.LineString([centre - reach * direction, centre + reach * direction]).intersection(poly)
    pieces = [g for g in getattr(chord, "geoms", [chord]) if isinstance(g, shapely.LineString) and not g.is_empty]
    if not pieces:
        return np.zeros((0, 2, 2))
    point = shapely.Point(centre)
    line = min(pieces, key=lambda g: g.distance(point))
    ends = np.asarray(line.coords)[[0, -1]]
    mid = ends.mean(axis=0)
    a, b = mid + (ends - mid) * fraction
    u = (b - a) / max(float(np.linalg.norm(b - a)), 1e-300)
    n = np.array([-u[1], u[0]])
    barb = min(barb, 0.25 * float(np.linalg.norm(b - a)))
    return np.array([
        [a, b],
        [b, b - barb * u + 0.5 * barb * n], [b, b - barb * u - 0.5 * barb * n],
        [a, a + barb * u + 0.5 * barb * n], [a, a + barb * u - 0.5 * barb * n],
    ])


def _ascii(text: str) -> str:
    return text.encode("ascii", "replace").decode("ascii")


def prepare_pieces(pieces: list[FlatPiece], points_3d: np.ndarray, options: Options,
                   name: str) -> tuple[list[FlatPiece], list[SharedEdge]]:
    """The pieces ready for cutting: cut line, notches, labels, grain line, neighbours.

    Each returned piece is a copy whose ``edges`` holds "cut" (m, 2), "notches" (q, 2, 2) with
    "notch_edge" (q,) the index of each notch's shared edge in the returned list,
    "grain" (g, 2, 2), "grain_angle" (the grain direction in the piece frame, radians, or None),
    "labels" (list of Label) and "neighbours" (sorted ids), all in the frame of ``flat``.
    Also returns the shared edges (for the report and the tests).
    """
    units = options.length_units
    unit_mm = UNIT_MM[units]
    marks = options.marks
    allowance = float(options.seam_allowance)
    if not (math.isfinite(options.notch_spacing) and options.notch_spacing > 0):
        raise OptionsError(f"the notch spacing must be a number > 0, got {options.notch_spacing}")
    depth = marks.notch_depth_mm / unit_mm
    if allowance > 0:
        depth = min(depth, marks.notch_allowance_fraction * allowance)
    edges = shared_edges(pieces, points_3d)
    loops = [np.asarray(p.flat, dtype=float)[np.asarray(p.outline, dtype=np.int64)] for p in pieces]
    orient = [1.0 if _signed_area(loop) >= 0 else -1.0 for loop in loops]
    found = [_anchor(loop, units) for loop in loops]
    anchors = [(c, h) for c, h, _ in found]
    radius = [r for _, _, r in found]  # of the largest circle inside each piece

    notches: list[list[np.ndarray]] = [[] for _ in pieces]
    labels: list[list[Label]] = [[] for _ in pieces]
    neighbours: list[set[str]] = [set() for _ in pieces]
    polygons = [valid_polygon(loop) for loop in loops]
    notch_edge: list[list[np.ndarray]] = [[] for _ in pieces]
    for number, edge in enumerate(edges):
        j, frac = notch_points(edge, points_3d, options.notch_spacing)
        marks_of_edge, keep = [], np.ones(len(j), dtype=bool)
        for side in (0, 1):
            k = edge.pieces[side]
            at, tangent = _along(loops[k], edge.positions[side], j, frac)
            # the outline's own direction along this edge: does the edge run with it?
            step = (edge.positions[side][1] - edge.positions[side][0]) % len(loops[k])
            along = tangent * (1.0 if step == 1 else -1.0) * orient[k]  # counter-clockwise travel
            outward = np.stack([along[:, 1], -along[:, 0]], axis=1)
            segments = np.stack([at, at + depth * outward], axis=1)
            # at a reflex corner (the tip of a cap cut open) an end notch would reach back into
            # the piece: leave that place out, on both sides, so the counts stay equal
            keep &= ~shapely.contains_xy(polygons[k], segments[:, 1, 0], segments[:, 1, 1])
            marks_of_edge.append(segments)
        for side in (0, 1):
            notches[edge.pieces[side]].append(marks_of_edge[side][keep])
            notch_edge[edge.pieces[side]].append(np.full(int(keep.sum()), number))
        for side in (0, 1):
            k, other = edge.pieces[side], edge.pieces[1 - side]
            neighbours[k].add(pieces[other].id)
            step = (edge.positions[side][1] - edge.positions[side][0]) % len(loops[k])
            sense = 1.0 if step == 1 else -1.0
            # the neighbour's id, inside the piece, halfway along the edge (a quarter if that is
            # where the piece's own name sits)
            length = edge.lengths[side]
            height = min(marks.neighbour_label_mm / unit_mm, length / 5.0, 0.4 * radius[k])
            if height <= 0.05 * marks.neighbour_label_mm / unit_mm:
                continue
            centre, id_height = anchors[k]
            for t in (0.5, 0.25, 0.75):
                mid_j, mid_f = _param_at(edge, points_3d, t)
                mid, tan = _along(loops[k], edge.positions[side], mid_j, mid_f)
                direction = tan[0] * sense * orient[k]
                inward = np.array([-direction[1], direction[0]])
                spot = mid[0] + inward * 0.8 * height
                if np.linalg.norm(spot - centre) > 2.5 * id_height + 2 * height:
                    break
            angle = math.atan2(direction[1], direction[0])  # read from inside the piece
            labels[k].append(Label(pieces[other].id, (float(spot[0]), float(spot[1])), angle, height, "neighbour"))

    grain = None if options.grain is None else np.asarray(options.grain, dtype=float)
    if grain is not None and not (np.all(np.isfinite(grain)) and np.linalg.norm(grain) > 0):
        raise OptionsError(f"the grain direction must be a non-zero 3D vector, got {options.grain}")
    ready = []
    for k, piece in enumerate(pieces):
        loop = loops[k]
        centre, height = anchors[k]
        own = [Label(piece.id, (float(centre[0]), float(centre[1])), 0.0, height, "id")]
        short = _ascii(name)
        name_height = min(0.5 * height, 1.6 * radius[k] / max(0.6 * len(short), 1.0))
        if short:
            own.append(Label(short, (float(centre[0]), float(centre[1] - 1.05 * height)), 0.0, name_height, "name"))
        poly = valid_polygon(loop)
        grain_line, grain_angle = np.zeros((0, 2, 2)), None
        if grain is not None:
            direction = _grain_direction(piece, points_3d, grain)
            if direction is not None:
                grain_angle = math.atan2(direction[1], direction[0])
        else:
            direction = _middle_ruling(piece, centre)
        if direction is not None and poly.area > 0:
            grain_line = _grain_line(poly, centre, direction, marks.grain_fraction, 2.0 * height)
        cut = offset_outline(loop, allowance)
        extra: dict[str, Any] = {
            "cut": cut,
            "notches": np.concatenate(notches[k]) if notches[k] else np.zeros((0, 2, 2)),
            "notch_edge": np.concatenate(notch_edge[k]) if notch_edge[k] else np.zeros(0, dtype=np.int64),
            "grain": grain_line,
            "grain_angle": grain_angle,
            "labels": own + labels[k],
            "neighbours": sorted(neighbours[k]),
        }
        ready.append(dataclasses.replace(piece, edges={**piece.edges, **extra}))
    return ready, edges


def _param_at(edge: SharedEdge, points_3d: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray]:
    """(segment, fraction) of the point at ``t`` x the 3D length of the edge."""
    p = np.asarray(points_3d, dtype=float)[edge.vertex_ids]
    seg = np.linalg.norm(np.diff(p, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    s = t * cum[-1]
    j = int(np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(seg) - 1))
    return np.array([j]), np.array([min(max((s - cum[j]) / max(seg[j], 1e-300), 0.0), 1.0)])


def _middle_ruling(piece: FlatPiece, centre: np.ndarray) -> np.ndarray | None:
    """Direction (2,) of the ruling nearest the piece's label: the default grain line."""
    rulings = np.asarray(piece.rulings, dtype=np.int64).reshape(-1, 2)
    if len(rulings) == 0:
        return None
    seg = np.asarray(piece.flat, dtype=float)[rulings]
    d = seg[:, 1] - seg[:, 0]
    length = np.linalg.norm(d, axis=1)
    live = length > 1e-12 * max(float(length.max()), 1e-300)
    if not live.any():
        return None
    mid = seg.mean(axis=1)
    k = int(np.flatnonzero(live)[np.argmin(np.linalg.norm(mid[live] - centre, axis=1))])
    return d[k] / length[k]


def cut_area(pieces: list[FlatPiece]) -> float:
    """Material the pieces take: the area inside their cut lines (outlines where none is stored)."""
    total = 0.0
    for p in pieces:
        cut = p.edges.get("cut") if isinstance(p.edges, dict) else None
        loop = cut if cut is not None else np.asarray(p.flat, dtype=float)[np.asarray(p.outline, dtype=np.int64)]
        if len(loop) >= 3:
            total += abs(_signed_area(np.asarray(loop, dtype=float)))
    return total


def seam_summary(pieces: list[FlatPiece], edges: list[SharedEdge], options: Options) -> dict[str, Any]:
    """The report's seam figures: shared edges, notches, the worst length mismatch and the verdict."""
    unit_mm = UNIT_MM[options.length_units]
    worst: SharedEdge | None = max(edges, key=lambda e: e.mismatch, default=None)
    if options.max_strain > 0:  # stretched pieces: the two sides differ by their ease, within --max-ease
        ok = all(e.mismatch <= options.max_ease * e.length_3d + 1e-9 * max(e.lengths) for e in edges)
    else:
        ok = all(e.mismatch <= max(options.marks.seam_abs_limit_mm / unit_mm,
                                   options.marks.seam_rel_limit * max(e.lengths)) for e in edges)
    notches = sum(len(p.edges.get("notches", ())) for p in pieces)
    out: dict[str, Any] = {"shared_edges": len(edges), "notches": int(notches), "seams_match": ok}
    if options.max_strain > 0:
        eases = [(e.lengths[0] - e.lengths[1]) / max(e.length_3d, 1e-300) for e in edges]
        seams = [{"pieces": [pieces[e.pieces[0]].id, pieces[e.pieces[1]].id], "length_3d": e.length_3d,
                  "lengths": list(e.lengths), "ease": ease} for e, ease in zip(edges, eases, strict=True)]
        out.update(seams=seams, max_ease=options.max_ease, worst_ease=max((abs(x) for x in eases), default=0.0))
    if worst is None:
        out.update(worst_seam_mismatch=0.0, worst_seam=None)
    else:
        a, b = (pieces[i].id for i in worst.pieces)
        out.update(
            worst_seam_mismatch=worst.mismatch,
            worst_seam_relative=worst.mismatch / max(max(worst.lengths), 1e-300),
            worst_seam={"pieces": [a, b], "lengths": list(worst.lengths), "length_3d": worst.length_3d},
        )
    return out


def cutting_report(report: dict[str, Any], pieces: list[FlatPiece], edges: list[SharedEdge], options: Options,
                   sheet: np.ndarray) -> None:
    """Add the cutting figures to a run's report (in place).

    Per piece its ``neighbours``; in the summary the layout, the seam figures (worst mismatch of
    the two lengths of a shared edge) and the ``utilisation``: the material inside the cut lines
    over the sheet area used (``utilisation_outline`` counts the stitch outlines only).
    """
    for entry, piece in zip(report.get("stripes", []), pieces, strict=False):
        entry["neighbours"] = list(piece.edges.get("neighbours", []))
    sheet_area = float(np.prod(np.asarray(sheet, dtype=float)))
    summary = report.setdefault("summary", {})
    area_flat = sum(p.stats.area_flat for p in pieces)
    material = cut_area(pieces)
    summary.update(
        layout=str(getattr(options.layout, "value", options.layout)),
        seam_allowance=float(options.seam_allowance),
        gap=float(options.gap),
        cut_area=material,
        utilisation=material / sheet_area if sheet_area > 0 else 0.0,
        utilisation_outline=area_flat / sheet_area if sheet_area > 0 else 0.0,
        **seam_summary(pieces, edges, options),
    )


def cutting_pieces(pieces: list[FlatPiece], points_3d: np.ndarray, options: Options) -> list[FlatPiece]:
    """The pieces as they will be cut: longer than ``--max-piece-length`` cut along rulings, and
    rings whose seam allowance would close over their own slit cut in half."""
    pieces = split_long_pieces(pieces, points_3d, options.max_piece_length)
    return split_where_allowance_overlaps(pieces, points_3d, float(options.seam_allowance))
