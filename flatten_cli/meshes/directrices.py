"""SectionSurface: a surface whose directrices are plane sections of a mesh, taken at any level
along an axis, with the same protocol as GridSurface (v_range, closed_u, closed_v, size,
dense_curve, directrix, required_count, interpolation_gap), so the stripe machinery works on it
unchanged. level = position along the axis.

Every section is resampled by arc length from the same seam side and in the same orientation
(counter-clockwise about the axis), so consecutive directrices correspond and no band twists.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..surface import Directrix, polyline_required_count
from .slicing import MeshSlicer, Section

__all__ = ["Track", "SectionSurface", "plane_basis", "align_loop", "resample_polyline", "closest_on_loop",
           "squared_ends", "SQUARE_DEPTH"]


def plane_basis(axis: np.ndarray, seam: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(e1, e2): e1 the seam direction within the section plane, e2 = axis x e1.

    axis, seam : (3,) unit vectors; a seam (nearly) along the axis falls back to +z, then +x.
    """
    e1 = seam - np.dot(seam, axis) * axis
    for helper in (np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0])):
        if np.linalg.norm(e1) >= 0.1:
            break
        e1 = helper - np.dot(helper, axis) * axis  # a seam along the axis: the top, else +x
    e1 = e1 / np.linalg.norm(e1)
    return e1, np.cross(axis, e1)


def _centroid_2d(xy: np.ndarray) -> np.ndarray:
    """Area centroid of a closed polygon (k, 2); the mean of its points where it has no area."""
    x, y = xy[:, 0], xy[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cross = x * yn - xn * y
    area = cross.sum() / 2
    if abs(area) <= 1e-14 * max(float(np.ptp(xy, axis=0).prod()), 1e-300):
        return xy.mean(axis=0)
    return np.array([((x + xn) * cross).sum(), ((y + yn) * cross).sum()]) / (6 * area)


def align_loop(points: np.ndarray, closed: bool, axis: np.ndarray, e1: np.ndarray, e2: np.ndarray) -> np.ndarray:
    """The section in its standard order.

    A loop runs counter-clockwise about the axis and starts where the ray from its centroid in
    the seam direction e1 leaves it (the outermost crossing), the returned array repeating that
    first point at the end. An open curve runs in the direction of e2.
    points : (k, 3) float ; returns (k', 3) float
    """
    o = points.mean(axis=0)
    xy = np.column_stack([(points - o) @ e1, (points - o) @ e2])
    if not closed:
        return points[::-1].copy() if np.dot(points[-1] - points[0], e2) < 0 else points.copy()
    x, y = xy[:, 0], xy[:, 1]
    area = 0.5 * float((x * np.roll(y, -1) - np.roll(x, -1) * y).sum())
    if area < 0:
        points, xy = points[::-1], xy[::-1]
    c = _centroid_2d(xy)
    q = xy - c
    qn = np.roll(q, -1, axis=0)
    crosses = (q[:, 1] <= 0) & (qn[:, 1] > 0)  # counter-clockwise: the ray y = 0, x > 0 is crossed upwards
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(crosses, -q[:, 1] / (qn[:, 1] - q[:, 1]), 0.0)
    xs = q[:, 0] + t * (qn[:, 0] - q[:, 0])
    ok = crosses & (xs > 0)
    if not ok.any():
        k = int(np.argmax(q[:, 0]))
        ring = np.roll(points, -k, axis=0)
        return np.vstack([ring, ring[:1]])
    k = int(np.flatnonzero(ok)[np.argmax(xs[ok])])
    tk = float(t[k])
    start = points[k] + tk * (points[(k + 1) % len(points)] - points[k])
    ring = np.roll(points, -(k + 1), axis=0)  # P_{k+1}, ..., P_k
    return np.vstack([start, ring, start])


def resample_polyline(points: np.ndarray, count: int) -> tuple[np.ndarray, np.ndarray]:
    """count points equally spaced in arc length along a polyline, and their normalised arc
    length in [0, 1]. points : (k, 3) ; returns (count, 3), (count,)"""
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    total = s[-1]
    if total <= 0:
        return np.repeat(points[:1], count, axis=0), np.linspace(0.0, 1.0, count)
    keep = np.concatenate([[True], seg > 0])  # np.interp wants increasing abscissae
    s, pts = s[keep], points[keep]
    target = np.linspace(0.0, total, count)
    out = np.column_stack([np.interp(target, s, pts[:, k]) for k in range(3)])
    return out, target / total


def closest_on_loop(points: np.ndarray, loop: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The closest point of a closed polyline to each point: (distance (p,), segment (p,) int,
    t (p,) float), the closest point being loop[segment] + t (loop[segment + 1] - loop[segment]).

    points : (p, 3) float ; loop : (k, 3) float, its first point not repeated
    """
    a = loop[None, :, :]
    ab = np.roll(loop, -1, axis=0)[None, :, :] - a
    ap = points[:, None, :] - a
    t = np.clip(np.einsum("pki,pki->pk", ap, np.broadcast_to(ab, ap.shape))
                / np.maximum(np.einsum("ki,ki->k", ab[0], ab[0]), 1e-300)[None, :], 0.0, 1.0)
    gap = np.linalg.norm(ap - t[:, :, None] * ab, axis=2)
    segment = np.argmin(gap, axis=1)
    rows = np.arange(len(points))
    return gap[rows, segment], segment, t[rows, segment]


CORNER_DEGREES = 15.0  # a section turning by more than this at one of its points has a corner there
# of the reach: how far from the rim a fold's first vertex beyond its end lies (_cleared_fold)
FOLD_CLEARANCE = 2.2


def _cleared_fold(d: Directrix, gap: np.ndarray, reach: float) -> Directrix:
    """A cap's section that leaves the rim and comes back to the same point, or within the reach
    of it (at an extreme of the cap along its slicing axis, up a wall standing above the cap's
    level and down again), without its vertices near that point, nor repeated ones.

    Both halves of such a fold lie in one piece, and the rim runs on into that piece on either
    side, so the band has no seam there to match what a seam check by proximity counts of the
    fold's first edges. From each end the fold goes straight to its first vertex farther than
    FOLD_CLEARANCE * reach from the rim: that edge's midpoint lies beyond the reach. A fold all
    within that distance becomes its end, the tip of the cap.
    gap : (n,) each point's distance from the rim
    """
    clear = np.flatnonzero(gap[1:-1] > FOLD_CLEARANCE * reach) + 1
    if len(clear) == 0:  # a low wall: the tip of the cap, as a section all within the reach
        return Directrix(d.level, d.points[:1].copy(), np.zeros(1), closed=False)
    kept = np.concatenate([[0], np.arange(clear[0], clear[-1] + 1), [len(d.points) - 1]])
    # a point repeated (up to rounding, where the section passes a mesh vertex) would make a flat
    # edge of no length, on which the piece's outline touches itself
    step = np.linalg.norm(np.diff(d.points[kept], axis=0), axis=1)
    kept = kept[np.concatenate([step > 1e-9 * max(float(step.sum()), 1e-300), [True]])]
    return Directrix(d.level, d.points[kept], d.params[kept], closed=False)


SQUARE_DEPTH = 1.5  # of the reach: how far from the rim a cap's section turns to meet it square


def _on_mesh(points: np.ndarray, tri: np.ndarray, boxes: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """(p, 3) the closest point of the mesh to each of a few points (p, 3) close to it.
    tri : (t, 3, 3) the mesh's triangles ; boxes : their (t, 3) lower and upper corners"""
    from ..distance import closest_points_on_triangles

    margin = float(np.ptp(points, axis=0).max()) + 1e-9
    lo, hi = points.min(axis=0) - margin, points.max(axis=0) + margin
    near = np.flatnonzero(((boxes[1] >= lo) & (boxes[0] <= hi)).all(axis=1))
    if len(near) == 0:
        return points
    tri = tri[near]
    p = np.repeat(points, len(tri), axis=0)
    t = np.tile(tri, (len(points), 1, 1))
    q = closest_points_on_triangles(p, t[:, 0], t[:, 1], t[:, 2]).reshape(len(points), len(tri), 3)
    best = np.argmin(np.linalg.norm(q - points[:, None, :], axis=2), axis=1)
    return q[np.arange(len(points)), best]


def squared_ends(curve: np.ndarray, rim: np.ndarray, depth: float, tri: np.ndarray,
                 boxes: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """A cap's open section (k, 3) whose ends meet the rim loop (r, 3) at right angles.

    Where a section reaches the rim at a slant, the two cap pieces on either side of it have a
    sharp and a blunt corner there, and the sharp one runs on along the rim, within a seam's
    reach of the other piece, for much longer than the blunt one does. From the point where the
    section is `depth` from the rim, it goes instead the shortest way to the rim, over the mesh
    (tri (t, 3, 3), their boxes): every corner at the rim is square.
    A section within depth of the rim throughout, or folding back to where it started, stays.
    """
    if len(curve) < 3 or np.linalg.norm(curve[0] - curve[-1]) <= 2 * depth:
        return curve
    gap = np.full(len(curve), np.nan)

    def first_far(order: np.ndarray) -> int | None:
        for chunk in np.array_split(order, max(len(order) // 32, 1)):  # from the end, until one is far
            gap[chunk] = closest_on_loop(curve[chunk], rim)[0]
            far = chunk[gap[chunk] >= depth]
            if len(far):
                return int(far[0])
        return None

    start = first_far(np.arange(len(curve)))
    stop = first_far(np.arange(len(curve))[::-1]) if start is not None else None
    if start is None or stop is None or not 0 < start <= stop < len(curve) - 1:
        return curve
    ends = []
    for i, before in ((start, start - 1), (stop, stop + 1)):
        share = (depth - gap[before]) / max(gap[i] - gap[before], 1e-300)
        turn = curve[before] + np.clip(share, 0.0, 1.0) * (curve[i] - curve[before])
        gap_t, segment, along = closest_on_loop(turn[None, :], rim)
        foot = rim[segment[0]] + along[0] * (np.roll(rim, -1, axis=0)[segment[0]] - rim[segment[0]])
        count = max(int(np.ceil(float(gap_t[0]) / max(depth / 4, 1e-300))), 2)
        path = foot + np.linspace(0.0, 1.0, count + 1)[1:-1, None] * (turn - foot)
        ends.append((foot, _on_mesh(path, tri, boxes) if len(path) else path, turn))
    (foot0, path0, turn0), (foot1, path1, turn1) = ends
    return np.vstack([foot0, path0, turn0, curve[start : stop + 1], turn1, path1[::-1], foot1])


def _with_corners(d: Directrix, polyline: np.ndarray, rim: np.ndarray | None = None, away: float = 0.0
                  ) -> Directrix:
    """The resampled curve d with the sharp corners of the polyline it was sampled from (k, 3)
    inserted in order of arc length (params: the same normalised arc length); with a rim (r, 3),
    only the corners farther than `away` from it."""
    if len(polyline) < 3 or d.is_point:
        return d
    step = np.diff(polyline, axis=0)
    size = np.linalg.norm(step, axis=1)
    live = size > 0
    step, size = step[live], size[live]
    points = np.vstack([polyline[:1], polyline[1:][live]])
    if len(step) < 2:
        return d
    turn = np.einsum("ij,ij->i", step[1:], step[:-1]) / (size[1:] * size[:-1])
    corner = np.flatnonzero(turn < np.cos(np.radians(CORNER_DEGREES))) + 1
    if len(corner) == 0:
        return d
    arc = np.concatenate([[0.0], np.cumsum(size)])
    at = arc[corner] / arc[-1]
    fresh = np.abs(at[:, None] - d.params[None, :]).min(axis=1) > 1e-9  # not on a sample already
    if rim is not None:
        fresh &= closest_on_loop(points[corner], rim)[0] > away
    corner, at = corner[fresh], at[fresh]
    if len(corner) == 0:
        return d
    params = np.concatenate([d.params, at])
    order = np.argsort(params, kind="stable")
    return Directrix(d.level, np.vstack([d.points, points[corner]])[order], params[order], closed=d.closed)


@dataclass
class Track:
    """Which section of a level belongs to one run of stripes.

    component  : the connected part of the mesh
    levels     : (k,) increasing levels where the run's section is known, centroids (k, 3) there
    lo, hi     : the run's level range; lo_point / hi_point: the point a section collapses to at
                 that end (a pole), or None
    closed     : the run's sections are loops
    """

    component: int
    levels: np.ndarray
    centroids: np.ndarray
    lo: float
    hi: float
    closed: bool
    lo_point: np.ndarray | None = None
    hi_point: np.ndarray | None = None

    def expected_centroid(self, level: float) -> np.ndarray:
        return np.array([np.interp(level, self.levels, self.centroids[:, k]) for k in range(3)])


class SectionSurface:
    """The surface of one run: directrix(level) is the run's section of the mesh at that level."""

    def __init__(self, slicer: MeshSlicer, track: Track, seam: np.ndarray, spacing: float,
                 cache: int = 512, gap: float = 0.0):
        self.gap = gap
        self.slicer = slicer
        self.track = track
        self.axis = slicer.axis
        self.e1, self.e2 = plane_basis(self.axis, np.asarray(seam, float))
        self.spacing = spacing  # dense sampling step along a section: about the mesh edge length
        self.closed_u = track.closed
        self.closed_v = False
        probe = [self._curve(float(v)) for v in np.linspace(track.lo, track.hi, 9)]
        pts = np.vstack(probe)
        self.size = float(np.linalg.norm(np.ptp(pts, axis=0))) if len(pts) > 1 else 0.0
        self._curves: OrderedDict[float, np.ndarray] = OrderedDict()
        self._cache = cache
        self._grid: np.ndarray | None = None
        self._rim: tuple[np.ndarray, float, float] | None = None  # rim, its step, reach
        self._fixed: dict[float, np.ndarray] = {}  # level -> the directrix there, vertex for vertex
        self._triangles: tuple[np.ndarray, tuple[np.ndarray, np.ndarray]] | None = None  # with their boxes
        self._search: Any = None  # distance.TriangleSearch over this run's part, once needed

    def end_at(self, end: int, level: float, loop: np.ndarray) -> None:
        """Let the run end (end 0: lower, 1: upper) at this level with exactly this directrix
        (k, 3), a loop repeating its first point: at a junction the runs that meet there share
        one polyline (bodies.join_junctions), so their seam has the same vertices on both sides."""
        if end == 0:
            self.track.lo = float(level)
        else:
            self.track.hi = float(level)
        self._fixed[float(level)] = np.asarray(loop, float)
        self._curves.clear()
        self._grid = None

    def seam_towards(self, direction: np.ndarray) -> None:
        """Let the sections start where a ray from their centroid along this direction (3,),
        within their planes, leaves them (instead of the seam side given at construction)."""
        self.e1, self.e2 = plane_basis(self.axis, np.asarray(direction, float) / max(float(np.linalg.norm(direction)),
                                                                                       1e-300))
        self._curves.clear()
        self._grid = None

    def _fixed_at(self, level: float) -> np.ndarray | None:
        span = max(self.track.hi - self.track.lo, 1e-300)
        return next((c for at, c in self._fixed.items() if abs(at - level) <= 1e-12 * span), None)

    def end_on(self, rim: np.ndarray, reach: float) -> None:
        """Let every open section end exactly on rim (k, 3), the loop this surface's boundary is
        sewn to (a band's last directrix around a curved cap), at the rim's closest point (within
        the rim's chord error of the section's own end; an end farther than a rim step stays
        where it is). A section lying all within `reach` of the rim is the tip of the surface
        there: it becomes the rim point closest to it, the next stripe a fan."""
        rim = np.asarray(rim, float)
        step = float(np.median(np.linalg.norm(np.roll(rim, -1, axis=0) - rim, axis=1)))
        self._rim = (rim, step, reach)
        self._curves.clear()
        self._grid = None

    def distances_to_surface(self, points: np.ndarray) -> np.ndarray:
        """(p,) the exact distance from each point (p, 3) to the mesh's own facets of this run's
        part: the surface itself, which a stripe is measured against (not its sampled sections).
        The search is built at the first call and kept."""
        if self._search is None:
            from ..distance import TriangleSearch

            faces = self.slicer.faces[self.slicer.face_component == self.track.component]
            self._search = TriangleSearch(self.slicer.vertices[faces])
        return self._search.distances(points)

    # -- the protocol of GridSurface ------------------------------------------------------------

    @property
    def v_range(self) -> tuple[float, float]:
        return float(self.track.lo), float(self.track.hi)

    def interpolation_gap(self) -> float:
        """The directrices are the mesh's own sections; between the sections a stripe is measured
        at, the mesh's facets can stand out by up to this much (bodies.facet_gap)."""
        return self.gap

    def transposed(self) -> SectionSurface:
        raise NotImplementedError("the directrices of a section surface are its sections (direction v)")

    def curve(self, level: float) -> np.ndarray:
        """(k, 3) the aligned section at this level (a loop repeats its first point); one point
        where the run's section collapses to a pole."""
        level = float(level)
        fixed = self._fixed_at(level)
        if fixed is not None:
            return fixed
        found = self._curves.get(level)
        if found is None:
            found = self._curve(level)
            if self._rim is not None and not self.closed_u:
                rim, _, reach = self._rim
                if self._triangles is None:
                    tri = self.slicer.vertices[self.slicer.faces]
                    self._triangles = (tri, (tri.min(axis=1), tri.max(axis=1)))
                found = squared_ends(found, rim, SQUARE_DEPTH * reach, *self._triangles)
            self._curves[level] = found
            if len(self._curves) > self._cache:
                self._curves.popitem(last=False)
        return found

    def dense_curve(self, level: float, per_interval: int = 6, spline: Callable | None = None
                    ) -> tuple[np.ndarray, np.ndarray]:
        """The section at this level sampled about every mesh edge length: (params (d,), points (d, 3))."""
        c = self.curve(level)
        if len(c) == 1:
            return np.zeros(1), c
        length = float(np.linalg.norm(np.diff(c, axis=0), axis=1).sum())
        count = int(np.clip(np.ceil(length / self.spacing) + 1, 64, 20001))
        pts, t = resample_polyline(c, count)
        if self.closed_u:
            pts[-1] = pts[0]
        return t, pts

    def required_count(self, levels: np.ndarray, chord_error: float) -> int:
        """Fewest points, equally spaced in arc length, that keep the chord error of every
        section at the given levels under chord_error (from the curvature of the sections)."""
        need = 2
        for level in levels:
            _, pts = self.dense_curve(float(level))
            need = max(need, polyline_required_count(pts, chord_error, self.size))
        return need

    def directrix(self, level: float, count: int) -> Directrix:
        """The section at this level resampled to `count` points equally spaced in arc length;
        params = normalised arc length from the seam. On a curved cap (end_on), an open section
        also keeps its sharp corners away from the rim (a stripe's edge follows the crease it
        crosses) and ends on the rim it is sewn to; the surface samples (curves) keep the
        section's own ends. At a junction's level (end_at), the directrix is the shared loop
        itself, whatever the count."""
        fixed = self._fixed_at(level)
        if fixed is not None:
            arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(fixed, axis=0), axis=1))])
            return Directrix(float(level), fixed.copy(), arc / max(arc[-1], 1e-300), closed=self.closed_u)
        if self._rim is None or self.closed_u:
            return self._resampled(level, count)
        rim, step, reach = self._rim
        # corners near the rim stay off: a short first step there would cross the seam's reach
        found = _with_corners(self._resampled(level, count), self.curve(level), rim, reach)
        if found.is_point:
            return found
        pts = found.points
        gap, segment, along = closest_on_loop(pts, rim)
        start, end = rim[segment], np.roll(rim, -1, axis=0)[segment]
        on_rim = start + along[:, None] * (end - start)
        if gap.max() <= reach:
            middle = int(np.argmin(np.linalg.norm(pts - pts.mean(axis=0), axis=1)))
            return Directrix(float(level), on_rim[middle : middle + 1], np.zeros(1), closed=False)
        pts[[0, -1]] = np.where((gap[[0, -1]] <= step)[:, None], on_rim[[0, -1]], pts[[0, -1]])
        if np.linalg.norm(pts[0] - pts[-1]) <= reach:
            return _cleared_fold(found, gap, reach)
        return found

    def _resampled(self, level: float, count: int) -> Directrix:
        c = self.curve(level)
        if len(c) == 1:
            return Directrix(float(level), c.copy(), np.zeros(1), closed=False)
        pts, t = resample_polyline(c, count)
        if self.closed_u:
            pts[-1] = pts[0]
        return Directrix(float(level), pts, t, closed=self.closed_u)

    def curves(self, levels: np.ndarray, counts: np.ndarray | None = None,
               spacing: float | None = None) -> list[Directrix]:
        """Sections at the levels, each resampled equally in arc length, to counts[k] points or to
        the fewest points no farther apart than `spacing` (at least 5). On a curved cap (end_on),
        resampled by spacing (the surface samples a stripe is measured against), a section keeps
        its sharp corners too: where it crosses the rim's crease, a chord's error is largest."""
        out = []
        for k, level in enumerate(np.atleast_1d(np.asarray(levels, float))):
            c = self.curve(float(level))
            if counts is not None:
                n = int(counts[k])
            else:
                length = float(np.linalg.norm(np.diff(c, axis=0), axis=1).sum()) if len(c) > 1 else 0.0
                n = max(5, int(np.ceil(length / max(spacing or self.spacing, 1e-300))) + 1)
            found = self._resampled(float(level), n)
            out.append(found if counts is not None or self._rim is None else _with_corners(found, c))
        return out

    @property
    def points(self) -> np.ndarray:
        """(33, 65, 3) sections resampled on a coarse grid (for reports and summaries)."""
        if self._grid is None:
            levels = np.linspace(*self.v_range, 33)
            self._grid = np.stack([self._resampled(float(v), 65).points if len(self.curve(float(v))) > 1
                                   else np.repeat(self.curve(float(v)), 65, axis=0) for v in levels])
        return self._grid

    @property
    def poles(self) -> np.ndarray:
        spread = np.linalg.norm(self.points - self.points.mean(axis=1, keepdims=True), axis=2).max(axis=1)
        return spread <= 1e-9 * max(self.size, 1e-300)

    # -- sections ------------------------------------------------------------------------------

    def _pick(self, level: float) -> Section | None:
        tr = self.track
        found = [s for s in self.slicer.sections(level) if s.component == tr.component]
        if not found:
            return None
        same = [s for s in found if s.closed == tr.closed] or found
        want = tr.expected_centroid(level)
        return min(same, key=lambda s: float(np.linalg.norm(s.points.mean(axis=0) - want)))

    def _pole(self, level: float) -> np.ndarray | None:
        """(1, 3) the point the run's section collapses to at this level, at an end with a pole; else None."""
        tr = self.track
        span = tr.hi - tr.lo
        if level <= tr.lo + 1e-12 * span and tr.lo_point is not None:
            return tr.lo_point[None, :].copy()
        if level >= tr.hi - 1e-12 * span and tr.hi_point is not None:
            return tr.hi_point[None, :].copy()
        return None

    def _curve(self, level: float) -> np.ndarray:
        tr = self.track
        span = tr.hi - tr.lo
        at_lo = level <= tr.lo + 1e-12 * span
        pole = self._pole(level)
        if pole is not None:
            return pole
        section = self._pick(level)
        nudge = 1e-9 * span
        while section is None and nudge < 1e-3 * span:
            # exactly at a vertex level or the run's end: look a hair inside the run
            inside = min(max(level, tr.lo + nudge), tr.hi - nudge)
            section = self._pick(inside if inside != level else level + (nudge if at_lo else -nudge))
            nudge *= 10
        if section is None:
            point = tr.expected_centroid(level)
            return point[None, :]
        return align_loop(section.points, section.closed, self.axis, self.e1, self.e2)
