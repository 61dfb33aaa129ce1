"""The Surface model: a smooth interpolant of a grid, from which iso-curves are taken at any
parameter value, sampled by arc length.

Grid convention: points[i, j] with i along v (rows) and j along u (columns). Directrices are
iso-v curves s(u, v0); stripes are stacked along v.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .spline import CubicCurve, cubic_spline

__all__ = ["Directrix", "GridSurface", "polyline_required_count"]

# Closed directions and poles are detected at this fraction of the bounding-box diagonal.
COINCIDENT = 1e-9


@dataclass(eq=False)
class Directrix:
    """An iso-curve sampled by arc length.

    points : (n, 3) float  for a closed curve the last point repeats the first; a curve that
                           collapsed to a point (a pole) has n == 1
    params : (n,) float    the surface parameter u of each point
    """

    level: float
    points: np.ndarray
    params: np.ndarray
    closed: bool

    @property
    def is_point(self) -> bool:
        return len(self.points) == 1

    @property
    def length(self) -> float:
        return float(np.linalg.norm(np.diff(self.points, axis=0), axis=1).sum())

    def tangents(self) -> np.ndarray:
        """(n, 3) unit tangents by central differences (periodic on a closed curve)."""
        p = self.points
        if len(p) < 2:
            return np.zeros_like(p)
        if self.closed:
            ring = p[:-1]
            t = np.roll(ring, -1, axis=0) - np.roll(ring, 1, axis=0)
            t = np.vstack([t, t[:1]])
        else:
            t = np.empty_like(p)
            t[1:-1] = p[2:] - p[:-2]
            t[0] = p[1] - p[0]
            t[-1] = p[-1] - p[-2]
        n = np.linalg.norm(t, axis=1, keepdims=True)
        return t / np.where(n > 0, n, 1.0)


def _spline(x: np.ndarray, y: np.ndarray, periodic: bool) -> CubicCurve:
    """The C2 cubic through the points y (n, ...) at x along axis 0: periodic where closed."""
    return cubic_spline(x, y, periodic=periodic and len(x) > 2)


def _chord_parameters(points: np.ndarray, axis: int) -> np.ndarray:
    """Average chord-length parameter along one grid axis, normalised to [0, 1]."""
    steps = np.linalg.norm(np.diff(points, axis=axis), axis=2).mean(axis=1 - axis)
    if steps.sum() <= 0:
        return np.linspace(0.0, 1.0, points.shape[axis])
    t = np.concatenate([[0.0], np.cumsum(np.maximum(steps, 1e-12 * steps.sum()))])
    return t / t[-1]


def polyline_required_count(pts: np.ndarray, chord_error: float, size: float) -> int:
    """Fewest points, equally spaced in arc length, that resample the dense polyline pts (d, 3)
    with a chord error under chord_error (size: the surface's scale, to ignore repeated points)."""
    seg = np.diff(pts, axis=0)
    length = np.linalg.norm(seg, axis=1)
    good = length > 1e-12 * max(size, 1e-300)
    if good.sum() < 3:
        return 2
    unit = seg[good] / length[good, None]
    turn = np.arccos(np.clip(np.einsum("ij,ij->i", unit[1:], unit[:-1]), -1.0, 1.0))
    kappa = turn / (0.5 * (length[good][1:] + length[good][:-1]))
    kappa_max = float(np.percentile(kappa, 99.5)) if len(kappa) > 200 else float(kappa.max())
    # chord error of an arc of curvature k over spacing h is about k h^2 / 8
    return int(np.ceil(float(length.sum()) * np.sqrt(kappa_max / (8.0 * chord_error)))) + 1


class GridSurface:
    """A bicubic interpolant of a (nv, nu, 3) grid, periodic in a closed direction.

    points : (nv, nu, 3) float
    u      : (nu,) float, v : (nv,) float  strictly increasing parameters (chord length if None)
    """

    def __init__(self, points: np.ndarray, u: np.ndarray | None = None, v: np.ndarray | None = None):
        points = np.asarray(points, float)
        self.points = points
        nv, nu, _ = points.shape
        self.size = float(np.linalg.norm(np.ptp(points.reshape(-1, 3), axis=0))) if points.size else 0.0
        eps = COINCIDENT * max(self.size, 1e-300)
        self.closed_u = nu > 3 and bool(np.all(np.linalg.norm(points[:, 0] - points[:, -1], axis=1) <= eps))
        self.closed_v = nv > 3 and bool(np.all(np.linalg.norm(points[0] - points[-1], axis=1) <= eps))
        spread = np.linalg.norm(points - points.mean(axis=1, keepdims=True), axis=2).max(axis=1)
        self.poles = spread <= eps  # (nv,) rows collapsed to a point
        self.u = np.asarray(u, float) if u is not None else _chord_parameters(points, axis=1)
        self.v = np.asarray(v, float) if v is not None else _chord_parameters(points, axis=0)
        pts = points.copy()
        if self.closed_u:
            pts[:, -1] = pts[:, 0]
        if self.closed_v:
            pts[-1] = pts[0]
        self._pts = pts
        self._along_v = _spline(self.v, pts.reshape(nv, nu * 3), self.closed_v)

    def interpolation_gap(self) -> float:
        """Largest distance between the spline and the grid's own triangulation (each cell split
        a-b-d / a-d-c), at the cell centres and edge midpoints: how much the smooth surface and
        the piecewise-flat grid can disagree, which a deviation budget must leave room for."""
        from .distance import closest_points_on_triangles

        nv, nu, _ = self.points.shape
        um, vm = 0.5 * (self.u[:-1] + self.u[1:]), 0.5 * (self.v[:-1] + self.v[1:])
        p = self._pts
        a, b, c, d = p[:-1, :-1], p[:-1, 1:], p[1:, :-1], p[1:, 1:]
        worst = 0.0
        for start in range(0, nv - 1, 64):
            rows = slice(start, min(start + 64, nv - 1))
            centre = np.asarray(_spline(self.u, self.rows(vm[rows]).transpose(1, 0, 2), self.closed_u)(um))
            centre = centre.transpose(1, 0, 2)
            flat = [x[rows].reshape(-1, 3) for x in (a, b, c, d)]
            q = centre.reshape(-1, 3)
            d1 = np.linalg.norm(q - closest_points_on_triangles(q, flat[0], flat[1], flat[3]), axis=1)
            d2 = np.linalg.norm(q - closest_points_on_triangles(q, flat[0], flat[3], flat[2]), axis=1)
            worst = max(worst, float(np.minimum(d1, d2).max()))
        # midpoints of the grid lines along u (the directrices between rows lie on the spline)
        for start in range(0, nv, 256):
            block = p[start : start + 256]
            mid = np.asarray(_spline(self.u, block.transpose(1, 0, 2), self.closed_u)(um)).transpose(1, 0, 2)
            chord = 0.5 * (block[:, :-1] + block[:, 1:])
            worst = max(worst, float(np.linalg.norm(mid - chord, axis=-1).max()))
        return worst

    @property
    def v_range(self) -> tuple[float, float]:
        return float(self.v[0]), float(self.v[-1])

    def transposed(self) -> GridSurface:
        """The same surface with the roles of u and v exchanged."""
        return GridSurface(self.points.transpose(1, 0, 2), self.v, self.u)

    def rows(self, levels: np.ndarray) -> np.ndarray:
        """(k, nu, 3) grid-column points of the iso-curves at the given v levels."""
        levels = np.atleast_1d(np.asarray(levels, float))
        nu = self.points.shape[1]
        return np.asarray(self._along_v(levels)).reshape(len(levels), nu, 3)

    def _rows_exact(self, levels: np.ndarray) -> np.ndarray:
        """(k, nu, 3) rows at the levels; a level on a grid row gives that row's own points."""
        rows = self.rows(levels)
        span = self.v[-1] - self.v[0]
        at = np.searchsorted(self.v, levels).clip(0, len(self.v) - 1)
        hit = np.abs(self.v[at] - levels) <= 1e-12 * span
        rows[hit] = self._pts[at[hit]]
        return rows

    def _dense(self, levels: np.ndarray, per_interval: int = 6):
        """One spline through all the rows at once: (spline, params (d,), points (d, k, 3))."""
        rows = self._rows_exact(np.atleast_1d(np.asarray(levels, float)))
        spline = _spline(self.u, rows.transpose(1, 0, 2), self.closed_u)
        nu = len(self.u)
        count = int(min(max(per_interval * (nu - 1) + 1, 64), 20001))
        t = np.linspace(self.u[0], self.u[-1], count)
        pts = np.asarray(spline(t))
        if self.closed_u:
            pts[-1] = pts[0]
        return spline, t, pts

    def dense_curve(self, level: float, per_interval: int = 6) -> tuple[np.ndarray, np.ndarray]:
        """The iso-curve at v = level, evaluated densely: (params (d,), points (d, 3))."""
        _, t, pts = self._dense(np.array([level]), per_interval)
        return t, pts[:, 0]

    def curves(self, levels: np.ndarray, counts: np.ndarray | None = None,
               spacing: float | None = None) -> list[Directrix]:
        """Iso-curves at the levels, each resampled equally in arc length, to counts[k] points or
        to the fewest points no farther apart than `spacing` (at least 5)."""
        levels = np.atleast_1d(np.asarray(levels, float))
        spline, t, pts = self._dense(levels)
        seg = np.linalg.norm(np.diff(pts, axis=0), axis=2)  # (d-1, k)
        s = np.vstack([np.zeros((1, len(levels))), np.cumsum(seg, axis=0)])
        out = []
        for k, level in enumerate(levels):
            length = s[-1, k]
            if length <= COINCIDENT * 1e3 * max(self.size, 1e-300):
                out.append(Directrix(float(level), pts[:1, k].copy(), t[:1].copy(), closed=False))
                continue
            n = int(counts[k]) if counts is not None else max(5, int(np.ceil(length / spacing)) + 1)
            params = np.interp(np.linspace(0.0, length, n), s[:, k], t)
            # The level's own piece of the batch spline: its coefficients, no new solve.
            one = spline.piece((k,))
            curve = np.asarray(one(params))
            if self.closed_u:
                curve[-1] = curve[0]
            out.append(Directrix(float(level), curve, params, closed=self.closed_u))
        return out

    def required_count(self, levels: np.ndarray, chord_error: float) -> int:
        """Fewest points, equally spaced in arc length, that keep the chord error of every
        iso-curve at the given levels under chord_error."""
        need = 2
        _, _, dense = self._dense(np.asarray(levels, float))
        for k in range(dense.shape[1]):
            need = max(need, polyline_required_count(dense[:, k], chord_error, self.size))
        return need

    def directrix(self, level: float, count: int) -> Directrix:
        """The iso-curve at v = level resampled to `count` points equally spaced in arc length."""
        return self.curves(np.array([level]), counts=np.array([count]))[0]
