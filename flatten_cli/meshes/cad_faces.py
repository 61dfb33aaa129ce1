"""Exact pieces of the developable faces of a CAD part: planes, cylinders and cones, unrolled in
their own (u, v) with no stripes.

A plane is its own development. A cylinder or cone is replaced by the prism or pyramid inscribed
through rulings at every u where its mesh's boundary has a node (so its trim curves, and the seams
with the neighbouring faces, keep their 3D points exactly) and wherever the chord's sagitta would
exceed SAGITTA_SHARE of the tolerance: each strip between two rulings is planar, so the piece's
flat image is an exact isometry of its 3D triangles, and they lie within the sagitta of the face.

A face with holes cannot be one simple outline: it is cut across its holes by the fewest parallel
lines that cross every hole (over a few directions), into pieces without holes.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..readers.step_files import boundary_loops, evaluate
from .regions import CapPiece

__all__ = ["EXACT_KINDS", "BANDED_KINDS", "exact_pieces", "sew_seams"]

EXACT_KINDS = ("Plane", "Cylinder", "Cone", "Surface of extrusion")
BANDED_KINDS = ("Torus", "Sphere")  # untrimmed: bands of cones between parallels
SAGITTA_SHARE = 0.25  # a strip's chord stays within this share of the tolerance of its face
SNAP_SHARE = 0.125  # a cut across holes bends through a boundary point this share of the tolerance away
BAND_SHARE = 0.5  # a band's chord across the meridian arc stays within this share of the tolerance
CUT_MIDDLE_SHARE = 0.1  # of a hole's height across a cut: the cut crosses it no nearer its top or bottom, if it can
CUT_DIRECTIONS = 12  # directions tried for the lines across a face's holes (every 15 degrees)
_MAX_RULINGS = 20_000
EXTRUSION_SAMPLES = 1025  # samples of an extrusion's curve, for its rulings


@dataclass
class _Development:
    """A face's development: its (u, v) boundary points to the plane, the strips of the plane
    (polygons, each mapped to 3D by one affine map) and the largest sagitta."""

    kind: str
    params: dict[str, Any]
    rulings: np.ndarray  # (k,) u of the rulings, increasing; empty for a plane
    flat_at: np.ndarray  # (k,) the rulings' place in the plane: x (cylinder), angle (cone)
    sagitta: float
    across: np.ndarray | None = None  # extrusion: (k, 3) the curve at the rulings, across the direction
    along: np.ndarray | None = None  # extrusion: (k,) the curve's offset along the direction there

    def to_flat(self, uv: np.ndarray) -> np.ndarray:
        u, v = uv[:, 0], uv[:, 1]
        if self.kind == "Plane":
            return uv.copy()
        if self.kind == "Surface of extrusion":
            assert self.along is not None
            x = np.interp(u, self.rulings, self.flat_at)
            return np.column_stack([x, v + np.interp(u, self.rulings, self.along)])
        if self.kind == "Cylinder":
            return np.column_stack([np.interp(u, self.rulings, self.flat_at), v])
        rho = v + self.params["radius"] / np.sin(self.params["semi_angle"])
        phi = np.interp(u, self.rulings, self.flat_at)
        return np.column_stack([rho * np.cos(phi), rho * np.sin(phi)])

    def strips(self, bounds: tuple[float, float, float, float]) -> np.ndarray:
        """Polygons (s,) covering the piece's bounding box, one per strip between two rulings."""
        import shapely

        x0, y0, x1, y1 = bounds
        pad = 1e-6 * max(x1 - x0, y1 - y0, 1e-9)
        if self.kind == "Plane":
            return np.array([shapely.box(x0 - pad, y0 - pad, x1 + pad, y1 + pad)])
        a, b = self.flat_at[:-1], self.flat_at[1:]
        if self.kind in ("Cylinder", "Surface of extrusion"):
            return shapely.box(a, y0 - pad, b, y1 + pad)
        reach = 2.0 * max(abs(x0), abs(x1), abs(y0), abs(y1)) + 1.0
        tri = np.stack([np.zeros((len(a), 2)), reach * np.column_stack([np.cos(a), np.sin(a)]),
                        reach * np.column_stack([np.cos(b), np.sin(b)])], axis=1)
        return shapely.polygons(tri)

    def to_3d(self, flat: np.ndarray) -> np.ndarray:
        if self.kind == "Plane":
            return evaluate("Plane", self.params, flat[:, 0], flat[:, 1])
        if self.kind == "Surface of extrusion":
            assert self.across is not None
            x = flat[:, 0]
            i = np.clip(np.searchsorted(self.flat_at, x, side="right") - 1, 0, len(self.rulings) - 2)
            t = (x - self.flat_at[i]) / (self.flat_at[i + 1] - self.flat_at[i])
            base = (1 - t)[:, None] * self.across[i] + t[:, None] * self.across[i + 1]
            return base + flat[:, 1:2] * self.params["direction"]
        if self.kind == "Cylinder":
            x = flat[:, 0]
            i = np.clip(np.searchsorted(self.flat_at, x, side="right") - 1, 0, len(self.rulings) - 2)
            t = (x - self.flat_at[i]) / (self.flat_at[i + 1] - self.flat_at[i])
            a = evaluate("Cylinder", self.params, self.rulings[i], flat[:, 1])
            b = evaluate("Cylinder", self.params, self.rulings[i + 1], flat[:, 1])
            return (1 - t)[:, None] * a + t[:, None] * b
        # cone: each sector between two rulings maps linearly (through the apex) onto its plane
        p = self.params
        s = np.sin(p["semi_angle"])
        apex = evaluate("Cone", p, np.zeros(1), np.array([-p["radius"] / s]))[0]
        phi = np.arctan2(flat[:, 1], flat[:, 0])
        lo = self.flat_at[0]
        phi = lo + np.mod(phi - lo + 1e-12, 2 * np.pi) - 1e-12
        i = np.clip(np.searchsorted(self.flat_at, phi, side="right") - 1, 0, len(self.rulings) - 2)
        rho_units = 1.0
        da = evaluate("Cone", p, self.rulings[i], rho_units - p["radius"] / s) - apex
        db = evaluate("Cone", p, self.rulings[i + 1], rho_units - p["radius"] / s) - apex
        ea = np.column_stack([np.cos(self.flat_at[i]), np.sin(self.flat_at[i])])
        eb = np.column_stack([np.cos(self.flat_at[i + 1]), np.sin(self.flat_at[i + 1])])
        # flat = alpha * ea + beta * eb  ->  3D = apex + alpha * da + beta * db
        det = ea[:, 0] * eb[:, 1] - ea[:, 1] * eb[:, 0]
        alpha = (flat[:, 0] * eb[:, 1] - flat[:, 1] * eb[:, 0]) / det
        beta = (ea[:, 0] * flat[:, 1] - ea[:, 1] * flat[:, 0]) / det
        return apex + alpha[:, None] * da + beta[:, None] * db


def _rulings(u_nodes: np.ndarray, max_step: float) -> np.ndarray:
    """The boundary nodes' u (near-equal ones merged), with more between them where a gap exceeds max_step."""
    u = np.unique(u_nodes)
    span = float(u[-1] - u[0]) if len(u) else 0.0
    if len(u) > 1:
        keep = np.concatenate([[True], np.diff(u) > 1e-9 * max(span, 1.0)])
        u = u[keep]
    gaps = np.diff(u)
    extra = np.maximum(np.ceil(gaps / max_step).astype(np.int64) - 1, 0)
    if extra.sum() + len(u) > _MAX_RULINGS:
        raise ValueError("too many rulings")
    pieces = [np.linspace(a, b, k + 2)[:-1] for a, b, k in zip(u[:-1], u[1:], extra, strict=True)]
    return np.concatenate([*pieces, u[-1:]])


def _extrusion(p: dict[str, Any], u_nodes: np.ndarray, sag: float) -> _Development:
    """A surface of linear extrusion P(u, v) = C(u) + v D: rulings along D at the boundary nodes'
    u and wherever the curve (across D) strays more than sag from its chord (Douglas-Peucker on
    EXTRUSION_SAMPLES samples); each strip between two rulings is planar."""
    d = p["direction"] / np.linalg.norm(p["direction"])
    nodes = np.unique(u_nodes)
    dense = np.unique(np.concatenate([nodes, np.linspace(nodes[0], nodes[-1], EXTRUSION_SAMPLES)]))
    c = p["curve"](dense)
    across = c - np.outer(c @ d, d)
    keep = np.isin(dense, nodes)
    stack = list(zip(np.flatnonzero(keep)[:-1], np.flatnonzero(keep)[1:], strict=True))
    worst = 0.0
    while stack:
        i, j = stack.pop()
        if j - i < 2:
            continue
        a, b = across[i], across[j]
        ab = b - a
        m = across[i + 1:j] - a
        t = np.clip((m @ ab) / max(float(ab @ ab), 1e-300), 0.0, 1.0)
        dist = np.linalg.norm(m - t[:, None] * ab, axis=1)
        k = int(np.argmax(dist))
        if dist[k] > sag:
            keep[i + 1 + k] = True
            stack += [(i, i + 1 + k), (i + 1 + k, j)]
        else:
            worst = max(worst, float(dist[k]))
    if keep.sum() > _MAX_RULINGS:
        raise ValueError("too many rulings")
    rulings, across, c = dense[keep], across[keep], c[keep]
    flat_at = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(across, axis=0), axis=1))])
    if np.any(np.diff(flat_at) <= 0):
        raise ValueError("the curve runs along the direction")
    params = {**p, "direction": d}
    return _Development("Surface of extrusion", params, rulings, flat_at, worst, across, c @ d)


def _development(face: Any, uv_boundary: np.ndarray, tolerance: float) -> _Development:
    kind, p = face.kind, face.params
    if kind == "Plane":
        return _Development(kind, p, np.zeros(0), np.zeros(0), 0.0)
    sag = SAGITTA_SHARE * tolerance
    if kind == "Surface of extrusion":
        return _extrusion(p, uv_boundary[:, 0], sag)
    if kind == "Cylinder":
        radius = p["radius"]
        step = 2.0 * np.arccos(max(1.0 - sag / radius, -1.0))
        rulings = _rulings(uv_boundary[:, 0], step)
        d = np.diff(rulings)
        flat_at = np.concatenate([[0.0], np.cumsum(2.0 * radius * np.sin(d / 2))])
        sagitta = float(radius * (1 - np.cos(d / 2)).max()) if len(d) else 0.0
        return _Development(kind, p, rulings, flat_at, sagitta)
    # cone: the sagitta grows with the distance from the apex
    s = np.sin(p["semi_angle"])
    rho = uv_boundary[:, 1] + p["radius"] / s
    widest = float(np.abs(rho).max() * abs(s))
    step = 2.0 * np.arccos(max(1.0 - sag / max(widest, 1e-12), -1.0))
    rulings = _rulings(uv_boundary[:, 0], step)
    d = np.diff(rulings)
    theta = 2.0 * np.arcsin(np.clip(abs(s) * np.sin(d / 2), -1.0, 1.0))
    flat_at = np.concatenate([[0.0], np.cumsum(theta)])
    if flat_at[-1] >= 2 * np.pi - 1e-9:
        raise ValueError("the cone's development wraps around")
    sagitta = float(widest * (1 - np.cos(d / 2)).max()) if len(d) else 0.0
    return _Development(kind, p, rulings, flat_at, sagitta)


def _boundary_uv(uv: np.ndarray, loop: np.ndarray, rulings: np.ndarray) -> np.ndarray:
    """A boundary loop's (u, v) points, with a point inserted wherever a segment crosses a ruling
    (v interpolated along it), so that in the plane each piece of it lies within one strip."""
    pts = uv[loop]
    if len(rulings) == 0:
        return pts
    nxt = np.roll(pts, -1, axis=0)
    out = []
    for a, b in zip(pts, nxt, strict=True):
        out.append(a[None])
        lo, hi = sorted((a[0], b[0]))
        i0, i1 = np.searchsorted(rulings, [lo, hi], side="left")
        inner = rulings[i0:i1]
        inner = inner[(inner > lo) & (inner < hi)]
        if len(inner):
            t = (inner - a[0]) / (b[0] - a[0])
            if b[0] < a[0]:
                t = t[::-1] if t[0] > t[-1] else t
            t = np.sort(t)
            out.append(a + t[:, None] * (b - a))
    return np.vstack(out)


def _stab(intervals: np.ndarray) -> list[list[int]]:
    """Groups of intervals (k, 2) that the fewest positions can each fall strictly inside (greedy by
    right end): the holes one line cuts across."""
    order = np.argsort(intervals[:, 1])
    groups: list[list[int]] = []
    hi_group = None
    for k in order:
        lo, hi = intervals[k]
        if hi_group is not None and lo < hi_group:
            groups[-1].append(int(k))
            hi_group = min(hi_group, hi)
            continue
        groups.append([int(k)])
        hi_group = hi
    return groups


def _crossings(heights: np.ndarray, at: float, eps: float) -> int:
    """How often a hole's boundary (its points' heights across the line, in ring order) meets the
    line at that height: sign changes around the ring, a touch (a point on the line with both
    neighbours on one side) counted as two, since the cut grazes the hole there."""
    side = np.where(np.abs(heights - at) <= eps, 0, np.sign(heights - at)).astype(np.int64)
    where = np.flatnonzero(side)
    if not len(where):
        return len(side)
    following = np.roll(where, -1)
    apart = (following - where) % len(side) != 1  # points on the line between the two
    flips = side[where] != side[following]
    return int(np.count_nonzero(flips) + 2 * np.count_nonzero(apart & ~flips))


def _square_groups(intervals: np.ndarray) -> list[list[int]]:
    """_stab's groups of holes, each split again where no one line can cross all its holes away from
    their tops and bottoms (outside CUT_MIDDLE_SHARE of their heights): a small hole reaching just into
    a row's bottoms shared a line with the row 0.3 mm above those bottoms, and the row's outlines ran
    along the cut there, within a seam check's reach of it, on both sides."""
    middles = intervals + CUT_MIDDLE_SHARE * np.ptp(intervals, axis=1)[:, None] * np.array([1.0, -1.0])
    out = []
    for group in _stab(intervals):
        if middles[group, 0].max() < middles[group, 1].min():
            out.append(group)
        else:
            out += [[group[k] for k in part] for part in _stab(middles[group])]
    return out


def _line_at(heights: list[np.ndarray], snap: float) -> float:
    """Where a line across holes (their boundary points' heights across it) runs: where it meets each
    hole's boundary only twice, if it can (a long wavy slot cut along its waves leaves slivers
    between the waves and the cut), through boundary points where it can (a row of like holes
    shares them), never within snap of one it misses, nearest a hole's middle, else in the middle
    of the range all the holes span."""
    lo = max(float(h.min()) for h in heights)
    hi = min(float(h.max()) for h in heights)
    middle = 0.5 * (lo + hi)
    margin = 0.1 * (hi - lo)
    every = np.concatenate(heights)
    inside = np.unique(every[(every > lo + margin) & (every < hi - margin)])
    if snap <= 0 or not len(inside):
        return middle
    eps = 1e-9 * max(1.0, abs(middle))

    def crossings(candidates: np.ndarray) -> np.ndarray:
        return np.array([sum(_crossings(h, float(c), eps) for h in heights) for c in candidates])

    candidates = np.append(inside, middle)
    crossed = crossings(candidates)
    if crossed.min() > 2 * len(heights):
        # no boundary point gives a clean cut: the middles of the gaps between them may
        gaps = np.unique(every[(every >= lo) & (every <= hi)])
        mids = 0.5 * (gaps[1:] + gaps[:-1])
        candidates = np.append(candidates, mids)
        crossed = np.append(crossed, crossings(mids))
    misses = np.zeros(len(candidates))
    for h in heights:
        gap = np.abs(h[None, :] - candidates[:, None]).min(axis=1)
        misses += (gap > eps) & (gap < snap)
    # through a hole's middle its boundary crosses the line square, the same on both sides of the cut;
    # near its top or bottom the two sides' outlines run close together beside the cut
    centres = np.array([0.5 * (float(h.min()) + float(h.max())) for h in heights])
    halves = np.array([max(0.5 * float(np.ptp(h)), eps) for h in heights])
    off_centre = (np.abs(candidates[:, None] - centres[None, :]) / halves[None, :]).max(axis=1)
    grazing = (off_centre > 1.0 - 2.0 * CUT_MIDDLE_SHARE).astype(int)
    best = np.lexsort((np.abs(candidates - middle), off_centre, misses, grazing, crossed))[0]
    return float(candidates[best])


def _without_holes(poly: Any, snap: float = 0.0, depth: int = 0) -> list[Any]:
    """Polygons without holes that make up poly: cut along the fewest parallel lines across its holes.
    A line runs through the holes' boundary points where it can, and never within snap of one it
    misses (a sliver of an edge beside the cut looks like a second seam to a seam checker)."""
    import shapely

    if poly.is_empty:
        return []
    if len(poly.interiors) == 0 or depth > 3:
        return [poly]
    holes = [np.asarray(r.coords) for r in poly.interiors]
    shell = np.asarray(poly.exterior.coords)
    best = None
    for k in range(CUT_DIRECTIONS):
        angle = np.pi * k / CUT_DIRECTIONS + 0.01 * depth
        normal = np.array([-np.sin(angle), np.cos(angle)])
        intervals = np.array([[(h @ normal).min(), (h @ normal).max()] for h in holes])
        groups = _square_groups(intervals)
        if best is None or len(groups) < len(best[1]):
            best = (angle, groups)
    assert best is not None
    angle, groups = best
    d = np.array([np.cos(angle), np.sin(angle)])
    n = np.array([-np.sin(angle), np.cos(angle)])
    lines = sorted(_line_at([holes[k] @ n for k in group], snap) for group in groups)
    s_reach = np.abs(shell @ d).max() * 2 + 1
    t_all = shell @ n
    cuts = [t_all.min() - 1.0, *lines, t_all.max() + 1.0]
    bands = []
    for t0, t1 in zip(cuts[:-1], cuts[1:], strict=True):
        corners = np.array([[-s_reach, t0], [s_reach, t0], [s_reach, t1], [-s_reach, t1]])
        bands.append(shapely.Polygon(corners[:, :1] * d + corners[:, 1:] * n))
    out = []
    for part in shapely.get_parts(shapely.intersection(poly, np.array(bands, dtype=object))):
        for g in shapely.get_parts(part):
            if g.geom_type == "Polygon" and g.area > 0:
                out += _without_holes(g, snap, depth + 1)
    return out


def _region(loops_flat: list[np.ndarray]) -> Any:
    """The face's region in the plane from its boundary loops (even-odd)."""
    import shapely

    region = None
    for pts in loops_flat:
        ring = shapely.make_valid(shapely.Polygon(pts))
        region = ring if region is None else shapely.symmetric_difference(region, ring)
    return region


def _triangulate(poly: Any, dev: _Development) -> tuple[np.ndarray, np.ndarray] | None:
    """(flat vertices (n, 2), triangles (t, 3)) of a polygon without holes, every triangle within one strip."""
    import shapely
    from scipy.spatial import cKDTree

    strips = dev.strips(poly.bounds)
    if len(strips) > 1:
        tree = shapely.STRtree(strips)
        hit = tree.query(poly, predicate="intersects")
        strips = strips[np.sort(hit)]
    parts = shapely.intersection(poly, strips)
    parts = shapely.get_parts(parts)
    parts = parts[(shapely.get_type_id(parts) == 3) & (shapely.area(parts) > 0)]
    if not len(parts):
        return None
    tris = shapely.get_parts(shapely.constrained_delaunay_triangles(parts))
    if not len(tris):
        return None
    corners = shapely.get_coordinates(shapely.get_exterior_ring(tris)).reshape(len(tris), 4, 2)[:, :3]
    pts = corners.reshape(-1, 2)
    scale = max(poly.bounds[2] - poly.bounds[0], poly.bounds[3] - poly.bounds[1], 1e-12)
    tree = cKDTree(pts)
    groups = tree.query_ball_point(pts, 1e-9 * scale)
    rep = np.array([min(g) for g in groups], dtype=np.int64)
    uniq, inverse = np.unique(rep, return_inverse=True)
    flat = pts[uniq]
    tri = inverse.reshape(-1, 3)
    tri = tri[(tri[:, 0] != tri[:, 1]) & (tri[:, 1] != tri[:, 2]) & (tri[:, 0] != tri[:, 2])]
    a, b, c = flat[tri[:, 0]], flat[tri[:, 1]], flat[tri[:, 2]]
    signed = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    tri = np.where((signed < 0)[:, None], tri[:, [0, 2, 1]], tri)
    tri = tri[np.abs(signed) > 1e-14 * scale * scale]
    used = np.unique(tri)
    remap = np.full(len(flat), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    return flat[used], remap[tri]


def _outward(face: Any, points: np.ndarray) -> np.ndarray:
    """The face's outward normal (3,) near the given points: its mesh's mean triangle normal there."""
    v, f = face.mesh_vertices, face.mesh_triangles
    n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    from scipy.spatial import cKDTree

    _, k = cKDTree(v[f].mean(axis=1)).query(points.mean(axis=0))
    return n[k]


def face_area(face: Any) -> float:
    """The area of a STEP face's own triangulation."""
    v, f = face.mesh_vertices, face.mesh_triangles
    return float(0.5 * np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1).sum())


def _pieces_of(region: Any, dev: _Development, face: Any, deviation: float, tolerance: float
               ) -> list[CapPiece] | None:
    """The pieces without holes of a developed region, triangulated strip by strip, in 3D through
    the development, seen from outside the face."""
    import shapely

    pieces: list[CapPiece] = []
    polys = [g for g in shapely.get_parts(region) if g.geom_type == "Polygon" and g.area > 0]
    for poly in polys:
        rings = [np.asarray(poly.exterior.coords), *(np.asarray(r.coords) for r in poly.interiors)]
        edges = np.concatenate([np.linalg.norm(np.diff(r, axis=0), axis=1) for r in rings])
        snap = min(SNAP_SHARE * tolerance, 0.4 * float(np.median(edges))) if len(rings) > 1 else 0.0
        for part in _without_holes(poly, snap):
            done = _triangulate(part, dev)
            if done is None:
                return None
            flat, t = done
            loops_flat = boundary_loops(t)
            if len(loops_flat) != 1:
                return None
            points = dev.to_3d(flat)
            # seen from outside: mirror the flat image where its triangles face inward
            p3 = points[t]
            normal = np.cross(p3[:, 1] - p3[:, 0], p3[:, 2] - p3[:, 0]).sum(axis=0)
            outline = loops_flat[0]
            if float(normal @ _outward(face, points)) < 0:
                flat = flat * np.array([-1.0, 1.0])
                t = t[:, [0, 2, 1]]
                outline = outline[::-1].copy()
            pieces.append(CapPiece(points, flat, t, outline, max_deviation=deviation,
                                   mean_deviation=deviation / 2))
    return pieces


def _area_kept(pieces: list[CapPiece] | None, face: Any, area3: float | None = None) -> bool:
    """Whether the pieces cover the face's area, or the area given (a development that lost part of
    a degenerate trim does not)."""
    import shapely

    if not pieces:
        return False
    area3 = face_area(face) if area3 is None else area3
    flat_area = sum(float(shapely.area(shapely.Polygon(p.flat[p.outline]))) for p in pieces)
    return abs(flat_area - area3) <= 0.02 * area3 + 1e-9


def exact_pieces(face: Any, tolerance: float) -> list[CapPiece] | None:
    """The exact pieces of a plane, cylinder or cone face, or of an untrimmed torus or sphere
    (bands of cones), or None where it cannot be unrolled this way (then its mesh's facets serve)."""
    if face.params is None or face.mesh_uv is None:
        return None
    if face.kind in BANDED_KINDS:
        return _banded_pieces(face, tolerance)
    if face.kind not in EXACT_KINDS:
        return None
    uv, tri = face.mesh_uv, face.mesh_triangles
    loops = boundary_loops(tri)
    if not loops:
        return None
    try:
        dev = _development(face, uv[np.concatenate(loops)], tolerance)
    except ValueError:
        return None
    region = _region([dev.to_flat(_boundary_uv(uv, loop, dev.rulings)) for loop in loops])
    if region is None or region.is_empty:
        return None
    pieces = _pieces_of(region, dev, face, dev.sagitta, tolerance)
    return pieces if _area_kept(pieces, face) else None


def _torus_distance(params: dict[str, Any], points: np.ndarray) -> np.ndarray:
    """Distances of points (n, 3) from a torus (a sphere: major radius 0)."""
    rel = points - params["origin"]
    h = rel @ params["z"]
    rho = np.linalg.norm(rel - h[:, None] * params["z"], axis=1)
    major = params.get("major", 0.0)
    minor = params.get("minor", params.get("radius"))
    return np.abs(np.hypot(rho - major, h) - minor)


def _banded_pieces(face: Any, tolerance: float) -> list[CapPiece] | None:
    """An untrimmed torus or sphere face as bands between parallels, each a strip of triangles
    between two circles' polylines, unrolled exactly (a strip has no inner vertex): its boundary
    circles keep the face's own mesh nodes, so the seams with the neighbouring faces are the same
    points; a band's chord across the meridian arc stays within BAND_SHARE of the tolerance, the
    polylines of the inner circles within SAGITTA_SHARE."""
    if not face.inside.all():
        return None
    p = face.params
    major = p.get("major", 0.0)
    minor = p.get("minor", p.get("radius"))
    uv = face.mesh_uv
    loops = boundary_loops(face.mesh_triangles)
    if not loops:
        return None
    nodes = np.unique(np.concatenate(loops))
    (u0, v0), (u1, v1) = uv.min(axis=0), uv.max(axis=0)
    eps = 1e-7 * max(v1 - v0, 1e-12)
    circles = []
    for level in (v0, v1):
        on = nodes[np.abs(uv[nodes, 1] - level) <= eps]
        order = np.argsort(uv[on, 0], kind="stable")
        on = on[order]
        if len(on) < 2 or uv[on[0], 0] > u0 + 1e-9 or uv[on[-1], 0] < u1 - 1e-9:
            return None  # not a band between two parallels over the whole u range
        circles.append(on)
    step_v = 2.0 * np.arccos(max(1.0 - BAND_SHARE * tolerance / minor, -1.0))
    bands = max(1, int(np.ceil((v1 - v0) / step_v - 1e-9)))
    levels = np.linspace(v0, v1, bands + 1)
    inner_u = np.unique(np.concatenate([uv[circles[0], 0], uv[circles[1], 0]]))
    widest = float((major + minor * np.cos(levels)).max())
    step_u = 2.0 * np.arccos(max(1.0 - SAGITTA_SHARE * tolerance / max(widest, 1e-12), -1.0))
    try:
        inner_u = _rulings(inner_u, step_u)
    except ValueError:
        return None
    lines = [(face.mesh_vertices[circles[0]], uv[circles[0], 0])]
    for level in levels[1:-1]:
        lines.append((evaluate(face.kind, p, inner_u, np.full(len(inner_u), level)), inner_u))
    lines.append((face.mesh_vertices[circles[1]], uv[circles[1], 0]))
    pieces: list[CapPiece] = []
    for (lo, ulo), (hi, uhi) in zip(lines[:-1], lines[1:], strict=True):
        piece = _strip_piece(lo, ulo, hi, uhi)
        if piece is None:
            return None
        tri = piece.points[piece.triangles]
        probe = np.vstack([tri.mean(axis=1), 0.5 * (tri[:, 0] + tri[:, 1]), 0.5 * (tri[:, 1] + tri[:, 2]),
                           0.5 * (tri[:, 2] + tri[:, 0]), piece.points])
        d = _torus_distance(p, probe)
        piece.max_deviation, piece.mean_deviation = float(d.max()), float(d.mean())
        normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]).sum(axis=0)
        if float(normal @ _outward(face, piece.points)) < 0:
            piece.flat = piece.flat * np.array([-1.0, 1.0])
            piece.triangles = piece.triangles[:, [0, 2, 1]]
            piece.outline = piece.outline[::-1].copy()
        pieces.append(piece)
    return pieces


def _strip_piece(lo: np.ndarray, ulo: np.ndarray, hi: np.ndarray, uhi: np.ndarray) -> CapPiece | None:
    """The strip of triangles between two polylines (m, 3) and (n, 3), ordered by u, unrolled
    triangle by triangle (each new corner placed from its two edges, across the edge it shares
    with the last one): an exact isometry; None where the flat strip overlaps itself."""
    import shapely

    m, n = len(lo), len(hi)
    points = np.vstack([lo, hi])
    tris, behind = [], []  # each triangle, and its corner the next one does not share
    i = j = 0
    while i < m - 1 or j < n - 1:
        if i < m - 1 and (j == n - 1 or ulo[i + 1] <= uhi[j + 1]):
            tris.append((i, i + 1, m + j))
            behind.append(i)
            i += 1
        else:
            tris.append((i, m + j + 1, m + j))
            behind.append(m + j)
            j += 1
    flat = np.full((m + n, 2), np.nan)
    flat[0] = (0.0, 0.0)
    flat[m] = (0.0, float(np.linalg.norm(hi[0] - lo[0])))
    if flat[m, 1] <= 0:
        return None
    previous = None
    for (a, b, c), left in zip(tris, behind, strict=True):
        known = [k for k in (a, b, c) if not np.isnan(flat[k, 0])]
        (new,) = [k for k in (a, b, c) if np.isnan(flat[k, 0])]
        pk, qk = known
        pf, qf = flat[pk], flat[qk]
        d = float(np.linalg.norm(qf - pf))
        ra, rb = float(np.linalg.norm(points[new] - points[pk])), float(np.linalg.norm(points[new] - points[qk]))
        e = (qf - pf) / d
        nrm = np.array([-e[1], e[0]])
        x = (ra * ra - rb * rb + d * d) / (2 * d)
        y = np.sqrt(max(ra * ra - x * x, 0.0))
        side = 1.0
        if previous is not None:
            side = -1.0 if float((flat[previous] - pf) @ nrm) > 0 else 1.0
        flat[new] = pf + x * e + side * y * nrm
        previous = left  # the next triangle's new corner goes across the edge from this one
    tri = np.array(tris, dtype=np.int64)
    f = flat[tri]
    e1, e2 = f[:, 1] - f[:, 0], f[:, 2] - f[:, 0]
    signed = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    if np.any(np.sign(signed) != np.sign(signed[0])):
        return None
    if signed[0] < 0:
        tri = tri[:, [0, 2, 1]]
    outline = np.concatenate([np.arange(m), m + np.arange(n)[::-1]])
    ring = flat[outline]
    x, y = ring[:, 0], ring[:, 1]
    if 0.5 * float((x * np.roll(y, -1) - np.roll(x, -1) * y).sum()) < 0:
        outline = outline[::-1].copy()
    if not shapely.LinearRing(flat[outline]).is_simple:
        return None
    return CapPiece(points, flat, tri, outline)


def _cylinder_dev(params: dict[str, Any], rulings: np.ndarray) -> _Development:
    radius = params["radius"]
    d = np.diff(rulings)
    flat_at = np.concatenate([[0.0], np.cumsum(2.0 * radius * np.sin(d / 2))])
    return _Development("Cylinder", params, rulings, flat_at, float(radius * (1 - np.cos(d / 2)).max()))


def _cone_dev(params: dict[str, Any], rulings: np.ndarray, length: float) -> _Development | None:
    s = np.sin(params["semi_angle"])
    d = np.diff(rulings)
    theta = 2.0 * np.arcsin(np.clip(abs(s) * np.sin(d / 2), -1.0, 1.0))
    flat_at = np.concatenate([[0.0], np.cumsum(theta)])
    if flat_at[-1] >= 2 * np.pi - 1e-6:  # a flat ring: no simple outline in one piece
        return None
    widest = params["radius"] + length * s
    return _Development("Cone", params, rulings, flat_at, float(widest * (1 - np.cos(d / 2)).max()))


END_SHARE = 0.01  # of the seam reach: a neighbour's vertex this near an edge's end is that end


def sew_seams(pieces: list[CapPiece], reach: float) -> list[CapPiece]:
    """Insert into every piece's boundary edges the other pieces' boundary vertices lying on them
    (within reach, away from the edge's ends), so both sides of a seam run through the same points:
    a face cut across its holes, or a strip's ruling, puts vertices on the edges of its neighbours.
    A vertex goes only where the other pieces' outlines pass nearest it, into each piece's nearest edge.
    The triangle on a split edge is fanned from its third corner; the new flat points divide the
    flat edge as the 3D ones divide the 3D edge, so every piece stays an exact isometry."""
    from scipy.spatial import cKDTree

    if len(pieces) < 2:
        return pieces
    ends = [p.points[p.outline] for p in pieces]
    owner = np.concatenate([np.full(len(e), k) for k, e in enumerate(ends)])
    q = np.vstack(ends)
    tree = cKDTree(q)
    # nearer an edge's end than this, a neighbour's vertex is that end (a margin of the whole reach
    # left out a plane's cut 0.11 mm from a hole's polygon vertex, and the seam's lengths differed)
    end_gap = END_SHARE * reach
    found_k, found_e, found_c, found_t, found_d = [], [], [], [], []
    spans = []
    for k, piece in enumerate(pieces):
        loop = piece.outline
        a, b = piece.points[loop], piece.points[np.roll(loop, -1)]
        length = np.linalg.norm(b - a, axis=1)
        spans.append((a, b))
        near = tree.query_ball_point(0.5 * (a + b), 0.5 * length + reach)
        for e, cand in enumerate(near):
            if not cand or length[e] <= 2 * end_gap:
                continue
            c = np.asarray(cand)
            c = c[owner[c] != k]
            if not len(c):
                continue
            ab = b[e] - a[e]
            t = ((q[c] - a[e]) @ ab) / (length[e] ** 2)
            d = np.linalg.norm(q[c] - (a[e] + t[:, None] * ab), axis=1)
            ok = (d <= reach) & (t * length[e] > end_gap) & ((1 - t) * length[e] > end_gap)
            found_k.append(np.full(int(ok.sum()), k))
            found_e.append(np.full(int(ok.sum()), e))
            found_c.append(c[ok])
            found_t.append(t[ok])
            found_d.append(d[ok])
    if not found_e:
        return pieces
    k_all, e_all, c_all, t_all, d_all = (np.concatenate(x) for x in (found_k, found_e, found_c, found_t, found_d))
    # a vertex goes only where the other pieces' outlines pass nearest it (within sagittas: twice that,
    # plus the end margin), not into every edge within reach: a hole's wall's corner at the hole's
    # bottom, a corner of the plate's piece above a cut, went into the cut 2.4 mm below it as well;
    # an inner seam's corner 1.4 mm beside a face's rim went into the neighbour's rim, cutting it into
    # short edges within a seam check's reach of the inner seam
    nearest = np.full(len(q), np.inf)
    np.minimum.at(nearest, c_all, d_all)
    others = min(8, len(q))
    rows = np.unique(c_all)
    gap, at = tree.query(q[rows], k=others)
    gap, at = gap.reshape(-1, others), at.reshape(-1, others)
    apart = np.where(owner[at] != owner[rows][:, None], gap, np.inf).min(axis=1)
    nearest[rows] = np.minimum(nearest[rows], apart)
    keep = d_all <= 2.0 * nearest[c_all] + end_gap
    k_all, e_all, c_all, t_all, d_all = k_all[keep], e_all[keep], c_all[keep], t_all[keep], d_all[keep]
    # ... and into each piece's nearest edge only: on a rim edge, not also into an inner edge beside it
    order = np.lexsort((d_all, c_all, k_all))
    first = np.ones(len(order), dtype=bool)
    first[1:] = (c_all[order][1:] != c_all[order][:-1]) | (k_all[order][1:] != k_all[order][:-1])
    chosen = order[first]
    chosen = chosen[np.argsort(k_all[chosen], kind="stable")]
    starts = np.searchsorted(k_all[chosen], np.arange(len(pieces) + 1))
    out = []
    for k, piece in enumerate(pieces):
        mine = chosen[starts[k]:starts[k + 1]]
        if not len(mine):
            out.append(piece)
            continue
        a, b = spans[k]
        inserts: dict[int, list[tuple[float, np.ndarray]]] = {}
        for e in np.unique(e_all[mine]).tolist():
            ts = np.unique(np.round(t_all[mine][e_all[mine] == e], 12))
            inserts[e] = [(float(x), a[e] + x * (b[e] - a[e])) for x in ts]
        out.append(_split_edges(piece, inserts))
    return out


def _split_edges(piece: CapPiece, inserts: dict[int, list[tuple[float, np.ndarray]]]) -> CapPiece:
    """The piece with the points inserted into its outline edges, the triangle on each a fan from
    its third corner. A triangle on two split edges (a narrow face's corner) is fanned twice: the
    second time the fan's triangle that now holds that edge."""
    loop = piece.outline
    points, flat = list(piece.points), list(piece.flat)
    tri = piece.triangles.tolist()
    # the triangle holding each boundary edge (a -> b, in the outline's direction or against it)
    edge_tri: dict[tuple[int, int], int] = {}
    for i, (x, y, z) in enumerate(tri):
        for s, t in ((x, y), (y, z), (z, x)):
            edge_tri[(s, t)] = i
    new_loop: list[int] = []
    drop: set[int] = set()
    n = len(loop)
    for e in range(n):
        va, vb = int(loop[e]), int(loop[(e + 1) % n])
        new_loop.append(va)
        if e not in inserts:
            continue
        ids = []
        fa, fb = piece.flat[va], piece.flat[vb]
        for t, p3 in inserts[e]:
            points.append(p3)
            flat.append(fa + t * (fb - fa))
            ids.append(len(points) - 1)
        new_loop += ids
        found = edge_tri.get((va, vb))
        forward = found is not None
        if found is None:
            found = edge_tri.get((vb, va))
        if found is None:  # pragma: no cover - an outline edge always belongs to a triangle
            continue
        corner = [v for v in tri[found] if v not in (va, vb)][0]
        chain = [va, *ids, vb]
        drop.add(found)
        for s, t in zip(chain[:-1], chain[1:], strict=True):
            fan = [s, t, corner] if forward else [t, s, corner]
            for x, y in ((fan[0], fan[1]), (fan[1], fan[2]), (fan[2], fan[0])):
                edge_tri[(x, y)] = len(tri)
            tri.append(fan)
    triangles = np.array([t for i, t in enumerate(tri) if i not in drop], dtype=np.int64).reshape(-1, 3)
    return CapPiece(np.array(points), np.array(flat), triangles, np.array(new_loop, dtype=np.int64),
                    piece.max_deviation, piece.mean_deviation, piece.level)
