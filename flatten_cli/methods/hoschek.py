"""Hoschek 1998: a surface of revolution as k gores of isosceles trapezoids.

The axis is fitted to the grid (circles fitted to the iso-curves give a first guess, a least
squares fit of all points to parallel circles refines it). Every parallel circle is replaced by a
regular k-gon, vertices aligned from parallel to parallel, so every zone between two parallels is
a frustum of a k-sided pyramid: k planar isosceles trapezoids with parallel sides 2 r_i sin(pi/k)
and height sqrt((z2 - z1)^2 + (r2 - r1)^2 cos^2(pi/k)). The k meridian strips (gores) unroll
exactly as chains of trapezoids stacked along their common axis of symmetry.

k comes from the tolerance: the polygon error r (1 - cos(pi/k)) plus the meridian chord error
must stay within it, k >= pi / arccos(1 - eps / r_max); the result is then measured, and k grows
if the measured deviation says so.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.optimize import least_squares

from ..errors import OptionsError
from ..model import FlatPiece
from ..options import Metric, Options
from ..surface import GridSurface
from . import MethodResult
from .common import (
    boundary_loop,
    faces_outward,
    grid_triangles,
    piece_stats,
    sample_weights,
    signed_areas,
    surface_samples,
    triangles_to_surface,
)

__all__ = ["Revolution", "fit_revolution", "gore_count", "flatten"]

FIT_POINTS = 20_000  # grid points used by the least-squares axis fit, at most
SAMPLES = 100_000  # surface samples for the deviation, at most
TWO_PI = 2.0 * math.pi


def gore_count(r_max: float, error: float, span: float = TWO_PI) -> int:
    """Fewest gores whose polygon error r_max (1 - cos(span / 2k)) is at most `error`.

    For a full revolution, k >= pi / arccos(1 - error / r_max): r = 100, error = 1 gives 23.
    """
    if r_max <= 0:
        return 1
    if error >= r_max:
        return max(1, math.ceil(span / math.pi))  # any polygon through the circle is within error
    return max(1, math.ceil(span / (2.0 * math.acos(1.0 - error / r_max)) - 1e-12))


@dataclass(frozen=True)
class Revolution:
    """A surface of revolution fitted to a grid whose rows are its parallels.

    point, axis  : (3,) float  a point of the axis and its unit direction; (e1, e2, axis) is a
                   right-handed frame
    radius       : (nv,) float  mean distance of each row from the axis
    height       : (nv,) float  mean axial coordinate of each row
    residual     : largest distance of a grid point from its row's circle about the axis
    theta0, span : angle of the first column and the angle the rows cover, signed in the
                   direction of increasing u (span = +-2 pi on closed rows)
    """

    point: np.ndarray
    axis: np.ndarray
    e1: np.ndarray
    e2: np.ndarray
    radius: np.ndarray
    height: np.ndarray
    residual: float
    theta0: float
    span: float

    def cylindrical(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(radius, angle, height) of points (..., 3) about the axis."""
        q = p - self.point
        z = q @ self.axis
        x, y = q @ self.e1, q @ self.e2
        return np.hypot(x, y), np.arctan2(y, x), z


def _frame(axis: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    a = axis / np.linalg.norm(axis)
    helper = np.array([1.0, 0.0, 0.0]) if abs(a[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = helper - (helper @ a) * a
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(a, e1), a


def _first_guess(rows: np.ndarray, size: float) -> tuple[np.ndarray, np.ndarray]:
    """Axis point and direction from circles fitted to the rows (r, m, 3): the rows' plane
    normals give the direction, the circle centres the point."""
    centroid = rows.mean(axis=1)
    q = rows - centroid[:, None, :]
    spread = np.linalg.norm(q, axis=2).max(axis=1)
    good = spread > 1e-9 * max(size, 1e-300)
    if good.sum() == 0:
        return centroid.mean(axis=0), np.array([0.0, 0.0, 1.0])
    cov = np.einsum("rmk,rml->rkl", q[good], q[good])
    _, vec = np.linalg.eigh(cov)
    normals = vec[:, :, 0]  # (g, 3) smallest spread: the plane normal of each row
    _, vec_all = np.linalg.eigh(np.einsum("gk,gl->kl", normals, normals))
    axis = vec_all[:, -1]
    e1, e2, _ = _frame(axis)
    # Kasa circle fit in the plane across the axis: x^2 + y^2 = 2 cx x + 2 cy y + k
    x, y = rows[good] @ e1, rows[good] @ e2
    design = np.stack([2 * x, 2 * y, np.ones_like(x)], axis=-1)  # (g, m, 3)
    normal_matrix = np.einsum("gmi,gmj->gij", design, design)
    rhs = np.einsum("gmi,gm->gi", design, x * x + y * y)
    ridge = 1e-12 * np.trace(normal_matrix, axis1=1, axis2=2)[:, None, None] * np.eye(3)
    solution = np.linalg.solve(normal_matrix + ridge, rhs[..., None])[..., 0]
    centres = solution[:, :1] * e1 + solution[:, 1:2] * e2  # (g, 3), in the plane through 0
    return centres.mean(axis=0), axis


def _row_residuals(rows: np.ndarray, point: np.ndarray, axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Radial and axial offsets (r, m) of the points of every row from the row's mean circle."""
    q = rows - point
    z = q @ axis
    rho = np.linalg.norm(q - z[..., None] * axis, axis=-1)
    return rho - rho.mean(axis=1, keepdims=True), z - z.mean(axis=1, keepdims=True)


def fit_revolution(points: np.ndarray, closed_u: bool) -> Revolution:
    """The surface of revolution closest to the grid (nv, nu, 3) whose rows are parallels."""
    rows_all = points[:, :-1] if closed_u else points
    size = float(np.linalg.norm(np.ptp(points.reshape(-1, 3), axis=0)))
    nv, m, _ = rows_all.shape
    step_v = max(1, int(math.ceil(math.sqrt(nv * m / FIT_POINTS))))
    step_u = step_v
    rows = rows_all[::step_v, ::step_u]
    point0, axis0 = _first_guess(rows, size)
    f1, f2, _ = _frame(axis0)
    scale = max(size, 1e-300)

    def unpack(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        axis = axis0 + x[0] * f1 + x[1] * f2
        return point0 + scale * (x[2] * f1 + x[3] * f2), axis / np.linalg.norm(axis)

    def residuals(x: np.ndarray) -> np.ndarray:
        dr, dz = _row_residuals(rows, *unpack(x))
        return np.concatenate([dr.ravel(), dz.ravel()]) / scale

    fit = least_squares(residuals, np.zeros(4), method="lm", xtol=1e-14, ftol=1e-14, gtol=1e-14)
    point, axis = unpack(fit.x)
    e1, e2, axis = _frame(axis)
    q = rows_all - point
    z = q @ axis
    x, y = q @ e1, q @ e2
    rho = np.hypot(x, y)
    radius, height = rho.mean(axis=1), z.mean(axis=1)
    offset = np.hypot(rho - radius[:, None], z - height[:, None])
    pole = np.linalg.norm(rows_all - rows_all.mean(axis=1, keepdims=True), axis=2).max(axis=1) <= 1e-9 * scale
    # a row collapsed to a point is a circle about the axis only if it lies on the axis
    residual = float(max(offset.max(), radius[pole].max() if pole.any() else 0.0))
    radius = np.where(pole, 0.0, radius)
    # angles covered: a reference row (the widest), unwrapped in the direction of increasing u
    ref = int(np.argmax(radius))
    theta = np.unwrap(np.arctan2(y[ref], x[ref]))
    theta0 = float(theta[0])
    if closed_u:
        span = TWO_PI if theta[-1] >= theta[0] else -TWO_PI
    else:
        span = float(theta[-1] - theta[0])
    return Revolution(point, axis, e1, e2, radius, height, residual, theta0, span)


@dataclass(frozen=True)
class _Meridian:
    """The parallels chosen on the meridian, and the meridian itself densely sampled.

    levels, radius, height : (n,) float  v of each parallel, its radius and axial position
    dense                  : (t, 3) float  v, radius, height of the dense meridian
    chord_error            : largest measured distance between the meridian and its chords
    """

    levels: np.ndarray
    radius: np.ndarray
    height: np.ndarray
    dense: np.ndarray
    chord_error: float


def _meridian_levels(surface: GridSurface, rev: Revolution, chord: float) -> _Meridian:
    """Parallels for the meridian chords. Their spacing follows the meridian's curvature,
    h = sqrt(8 chord / kappa), and is refined until the measured chord error is within chord."""
    v = surface.v
    closed = surface.closed_v
    profile = np.column_stack([rev.radius, rev.height])
    if closed:
        profile[-1] = profile[0]
    spline = CubicSpline(v, profile, axis=0, bc_type="periodic" if closed else "not-a-knot")
    t = np.linspace(v[0], v[-1], 40 * (len(v) - 1) + 1)
    d1, d2 = spline(t, 1), spline(t, 2)
    speed = np.hypot(d1[:, 0], d1[:, 1])
    kappa = np.abs(d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]) / np.maximum(speed, 1e-300) ** 3
    density = np.sqrt(kappa / (8.0 * chord)) * speed  # segments per unit of v
    cumulative = np.concatenate([[0.0], np.cumsum(0.5 * (density[1:] + density[:-1]) * np.diff(t))])
    count = max(1, math.ceil(cumulative[-1]))
    dense = spline(t)
    while True:
        levels = np.interp(np.linspace(0.0, cumulative[-1], count + 1), cumulative, t) if cumulative[-1] > 0 \
            else np.array([v[0], v[-1]])
        levels[0], levels[-1] = v[0], v[-1]
        ends = spline(levels)
        # measured chord error: every dense meridian point against the chord of its zone
        zone = np.clip(np.searchsorted(levels, t, side="right") - 1, 0, len(levels) - 2)
        a, b = ends[zone], ends[zone + 1]
        ab = b - a
        s = np.clip(np.einsum("ij,ij->i", dense - a, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300), 0, 1)
        error = float(np.linalg.norm(dense - (a + s[:, None] * ab), axis=1).max())
        if error <= chord or count > 100_000:
            break
        count = math.ceil(count * 1.1) + 1
    radius, height = ends[:, 0], ends[:, 1]
    tiny = 1e-9 * max(float(np.abs(profile).max()), 1e-300)
    radius = np.where(radius <= tiny, 0.0, radius)
    return _Meridian(levels, radius, height, np.column_stack([t, dense]), error)


@dataclass
class _Gores:
    """The gores: shared 3D vertices, and one flat chain of trapezoids used by every gore.

    vertex_ids : (k, n_flat) int  3D vertex of each flat vertex, per gore
    flat       : (n_flat, 2) float  the unrolled gore, along +y, symmetric about x = 0
    triangles  : (t, 3) int  counter-clockwise; zone_tri (zones, 2) int says which triangle
                 of the gore lies in which zone between parallels (-1: none, next to a pole)
    """

    points_3d: np.ndarray
    vertex_ids: np.ndarray
    flat: np.ndarray
    triangles: np.ndarray
    zone_tri: np.ndarray
    diagonals: np.ndarray
    rulings: np.ndarray

    def triangles_3d(self) -> np.ndarray:
        """(k * t, 3, 3) the triangles of all gores, gore after gore."""
        return self.points_3d[self.vertex_ids[:, self.triangles]].reshape(-1, 3, 3)


def _build_gores(rev: Revolution, radius: np.ndarray, height: np.ndarray, k: int, closed_v: bool,
                 mirror: bool) -> _Gores:
    """The k gores: 3D vertices on the fitted axis frame, and the gore unrolled along +y."""
    n = len(radius)
    closed_u = abs(abs(rev.span) - TWO_PI) < 1e-9
    alpha = abs(rev.span) / (2 * k)  # half the angle of a gore
    theta = rev.theta0 + rev.span * np.arange(k + 1) / k
    pole = radius == 0.0
    distinct = n - 1 if closed_v else n
    columns = k if closed_u else k + 1
    per_row = np.where(pole[:distinct], 1, columns)
    start = np.concatenate([[0], np.cumsum(per_row)])
    # 3D vertex id of parallel i, polygon corner j (a pole is one vertex, a closed ring wraps)
    ids = start[:distinct, None] + np.where(pole[:distinct, None], 0, np.arange(k + 1)[None, :] % columns)
    if closed_v:
        ids = np.vstack([ids, ids[:1]])
    corner = np.column_stack([np.cos(theta), np.sin(theta)])  # (k+1, 2)
    pts = (rev.point + height[:distinct, None, None] * rev.axis
           + radius[:distinct, None, None] * (corner[None, :, :1] * rev.e1 + corner[None, :, 1:] * rev.e2))
    points_3d = pts[np.arange(k + 1)[None, :] < per_row[:, None]]
    # the flat gore: half-widths r sin(alpha), heights between parallels
    half = radius * math.sin(alpha)
    rise = np.hypot(np.diff(height), np.diff(radius) * math.cos(alpha))
    y = np.concatenate([[0.0], np.cumsum(rise)])
    # flat vertices: per parallel a left and a right one, or one at a pole
    count = np.where(pole, 1, 2)
    first = np.concatenate([[0], np.cumsum(count)])
    left, right = first[:-1], first[:-1] + count - 1
    flat = np.empty((first[-1], 2))
    flat[left] = np.column_stack([-half, y])
    flat[right] = np.column_stack([half, y])
    lo, hi = np.arange(n - 1), np.arange(1, n)
    # zone i: (L_i, R_i, R_i+1) unless parallel i is a pole, (L_i, R_i+1, L_i+1) unless i+1 is
    pair = np.stack([np.column_stack([left[lo], right[lo], right[hi]]),
                     np.column_stack([left[lo], right[hi], left[hi]])], axis=1)  # (zones, 2, 3)
    valid = np.column_stack([~pole[lo], ~pole[hi]]) & ~(pole[lo] & pole[hi])[:, None]
    triangles = pair[valid]
    zone_tri = np.full(valid.shape, -1, dtype=np.int64)
    zone_tri[valid] = np.arange(len(triangles))
    both = ~pole[lo] & ~pole[hi]
    diagonals = np.column_stack([right[lo], left[hi]])[both]
    inner = np.arange(1, n - 1)
    rulings = np.column_stack([left[inner], right[inner]])[~pole[inner]]
    side_l, side_r = (1, 0) if mirror else (0, 1)
    gores = np.arange(k)[:, None]
    vertex_ids = np.empty((k, len(flat)), dtype=np.int64)
    vertex_ids[:, left] = ids.T[gores + side_l, np.arange(n)[None, :]]
    vertex_ids[:, right] = ids.T[gores + side_r, np.arange(n)[None, :]]
    return _Gores(points_3d, vertex_ids, flat, triangles, zone_tri, diagonals, rulings)


def _samples_to_gores(rev: Revolution, gores: _Gores, meridian: tuple[np.ndarray, np.ndarray, np.ndarray],
                      levels: np.ndarray, closed_v: bool, samples: np.ndarray,
                      owner: np.ndarray) -> np.ndarray:
    """Exact distance of every sample (s, 3) to the gores, measured against the triangles of its
    own gore and zone and of the nearer neighbour of each (8 candidates, not all triangles).

    meridian : dense (t,), radius (t,), height (t,) of the fitted meridian, to find the zone
    owner    : (s,) int  the gore of each sample, by its angle
    """
    from scipy.spatial import cKDTree

    from ..distance import closest_points_on_triangles

    k = len(gores.vertex_ids)
    zones = len(levels) - 1
    t, r_m, z_m = meridian
    r_s, angle, z_s = rev.cylindrical(samples)
    _, near = cKDTree(np.column_stack([r_m, z_m])).query(np.column_stack([r_s, z_s]))
    param = t[near]
    zone = np.clip(np.searchsorted(levels, param, side="right") - 1, 0, zones - 1)
    frac_z = (param - levels[zone]) / np.maximum(levels[zone + 1] - levels[zone], 1e-300)
    step_z = np.where(frac_z < 0.5, -1, 1)
    rel = (angle - rev.theta0) * np.sign(rev.span) / (abs(rev.span) / k)
    closed_u = abs(abs(rev.span) - TWO_PI) < 1e-9
    frac_g = np.mod(rel, k) - owner if closed_u else rel - owner
    step_g = np.where(frac_g < 0.5, -1, 1)
    tri_3d = gores.triangles_3d()
    per_gore = len(gores.triangles)
    best = np.full(len(samples), np.inf)
    for dg in (0, 1):
        g = owner + dg * step_g
        g = np.mod(g, k) if closed_u else np.clip(g, 0, k - 1)
        for dz in (0, 1):
            zz = zone + dz * step_z
            zz = np.mod(zz, zones) if closed_v else np.clip(zz, 0, zones - 1)
            for side in (0, 1):
                local = gores.zone_tri[zz, side]
                ok = np.flatnonzero(local >= 0)
                tri = tri_3d[g[ok] * per_gore + local[ok]]
                q = closest_points_on_triangles(samples[ok], tri[:, 0], tri[:, 1], tri[:, 2])
                best[ok] = np.minimum(best[ok], np.linalg.norm(samples[ok] - q, axis=1))
    return best


def _assign_gores(rev: Revolution, points: np.ndarray, k: int) -> np.ndarray:
    """Index of the gore each point (s, 3) lies in, by its angle about the axis."""
    _, angle, _ = rev.cylindrical(points)
    rel = (angle - rev.theta0) * np.sign(rev.span)
    rel = np.mod(rel, TWO_PI) if abs(abs(rev.span) - TWO_PI) < 1e-9 else rel
    return np.clip(np.floor(rel / (abs(rev.span) / k)).astype(np.int64), 0, k - 1)


def flatten(surface: GridSurface, options: Options, margin: float) -> MethodResult:
    """Hoschek's gores of a surface of revolution; anything else is refused (OptionsError)."""
    settings = options.methods
    tol = options.tolerance
    fits = []
    for transposed in (False, True):
        surf = surface.transposed() if transposed else surface
        fits.append((fit_revolution(surf.points, surf.closed_u), surf, transposed))
    rev, surf, transposed = min(fits, key=lambda f: f[0].residual)
    allowed = settings.hoschek_max_residual * tol
    units = options.length_units.value
    if not np.isfinite(rev.residual) or rev.residual > allowed:
        raise OptionsError(
            f"not a surface of revolution: the best-fit axis leaves its iso-curves up to {rev.residual:.3g} {units} "
            f"from circles about it ({rev.residual / max(surface.size, 1e-300):.2%} of its size); Hoschek's method "
            f"allows {allowed:.3g} {units} ({settings.hoschek_max_residual:g} x the tolerance). Use --method dc"
        )
    budget = tol - margin - rev.residual
    if budget <= 0:
        budget = tol
    meridian = _meridian_levels(surf, rev, settings.hoschek_meridian_fraction * budget)
    # the widest circle of the surface, whether or not a parallel falls on it
    r_max = float(max(meridian.radius.max(), rev.radius.max()))
    span = abs(rev.span)
    k_bound = gore_count(r_max, budget, span)  # the k-gon alone, no meridian error
    k = k_formula = gore_count(r_max, budget - meridian.chord_error, span)
    sample_grid = surface_samples(surf, budget=SAMPLES)
    samples, weight = sample_grid.reshape(-1, 3), sample_weights(sample_grid)
    surface_tri = grid_triangles(sample_grid)
    dense = (meridian.dense[:, 0], meridian.dense[:, 1], meridian.dense[:, 2])
    mirror = False
    while True:  # k grows while the measured deviation is over the budget
        gores = _build_gores(rev, meridian.radius, meridian.height, k, surf.closed_v, mirror)
        if not mirror and not faces_outward(surf, gores.triangles_3d()[: len(gores.triangles)]):
            mirror = True
            gores = _build_gores(rev, meridian.radius, meridian.height, k, surf.closed_v, mirror)
        owner_sample = _assign_gores(rev, samples, k)
        to_gores = _samples_to_gores(rev, gores, dense, meridian.levels, surf.closed_v, samples, owner_sample)
        to_surface = triangles_to_surface(gores.triangles_3d(), surface_tri)
        measured = max(float(to_gores.max()), float(to_surface.max()))
        value = measured if options.metric == Metric.max else float(np.average(to_gores, weights=weight))
        if value <= tol - margin or k >= 2 * k_formula + 8:
            break
        k += 1
    owner_tri = np.repeat(np.arange(k), len(gores.triangles))
    gore_max = np.zeros(k)
    np.maximum.at(gore_max, owner_tri, to_surface)
    np.maximum.at(gore_max, owner_sample, to_gores)
    gore_mean = np.bincount(owner_sample, weights=to_gores * weight, minlength=k) / np.maximum(
        np.bincount(owner_sample, weights=weight, minlength=k), 1e-300)
    width = max(2, len(str(k)))
    u_of = _parameter_of_angle(rev, surf)
    flat, tri = gores.flat, gores.triangles
    assert np.all(signed_areas(flat, tri) > 0)
    outline = boundary_loop(tri, len(flat))
    pieces = []
    for g in range(k):
        vid = gores.vertex_ids[g]
        dev = float(gore_max[g]) if options.metric == Metric.max else float(gore_mean[g])
        stats = piece_stats(gores.points_3d[vid], flat, tri, (u_of(g / k), u_of((g + 1) / k)), float(gore_max[g]),
                            float(gore_mean[g]), dev <= tol, gores.diagonals, len(gores.rulings))
        pieces.append(FlatPiece(f"G{g + 1:0{width}d}", vid, flat.copy(), tri, outline, gores.rulings, stats))
    details: dict[str, Any] = {
        "gores": k,
        "k_bound": k_bound,
        "k_formula": k_formula,
        "parallels": int(len(meridian.levels)),
        "polygon_error": float(r_max * (1 - math.cos(span / (2 * k)))),
        "meridian_chord_error": meridian.chord_error,
        "r_max": r_max,
        "axis_point": rev.point.tolist(),
        "axis_direction": rev.axis.tolist(),
        "fit_residual": rev.residual,
        "span_degrees": math.degrees(span),
        "measured_max_deviation": measured,
        "parallels_along": "v" if transposed else "u",
    }
    return MethodResult(gores.points_3d, pieces, "v" if transposed else "u", details=details)


def _parameter_of_angle(rev: Revolution, surf: GridSurface):
    """u parameter of a fraction of the covered angle, along the widest parallel."""
    ref = int(np.argmax(rev.radius))
    row = surf.points[ref]
    _, angle, _ = rev.cylindrical(row)
    rel = np.unwrap(angle) - angle[0]
    rel = rel * np.sign(rev.span) / max(abs(rev.span), 1e-300)
    order = np.argsort(rel)

    def u_of(fraction: float) -> float:
        return float(np.interp(fraction, rel[order], surf.u[order]))

    return u_of
