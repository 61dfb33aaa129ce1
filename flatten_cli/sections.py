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

import numpy as np

from .slicing import MeshSlicer, Section
from .surface import Directrix, polyline_required_count

__all__ = ["Track", "SectionSurface", "plane_basis", "align_loop", "resample_polyline"]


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
        found = self._curves.get(level)
        if found is None:
            found = self._curve(level)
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
        params = normalised arc length from the seam."""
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
        the fewest points no farther apart than `spacing` (at least 5)."""
        out = []
        for k, level in enumerate(np.atleast_1d(np.asarray(levels, float))):
            c = self.curve(float(level))
            if counts is not None:
                n = int(counts[k])
            else:
                length = float(np.linalg.norm(np.diff(c, axis=0), axis=1).sum()) if len(c) > 1 else 0.0
                n = max(5, int(np.ceil(length / max(spacing or self.spacing, 1e-300))) + 1)
            out.append(self.directrix(float(level), n))
        return out

    @property
    def points(self) -> np.ndarray:
        """(33, 65, 3) sections resampled on a coarse grid (for reports and summaries)."""
        if self._grid is None:
            levels = np.linspace(*self.v_range, 33)
            self._grid = np.stack([self.directrix(float(v), 65).points if len(self.curve(float(v))) > 1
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

    def _curve(self, level: float) -> np.ndarray:
        tr = self.track
        span = tr.hi - tr.lo
        at_lo, at_hi = level <= tr.lo + 1e-12 * span, level >= tr.hi - 1e-12 * span
        if at_lo and tr.lo_point is not None:
            return tr.lo_point[None, :].copy()
        if at_hi and tr.hi_point is not None:
            return tr.hi_point[None, :].copy()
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
