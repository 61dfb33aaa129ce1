"""Scanned cross-sections: aligned, resampled, smoothed within a fraction of the tolerance, and
interpolated as one GridSurface; planar end sections of closed bodies become caps of their own.

Smoothing: each section is fitted by a smoothing spline whose residual is the section's own
noise level (estimated from its second differences), then every column across the sections by
a smoothing spline chosen by generalised cross-validation; no point moves by more than
SMOOTH_FRACTION of the tolerance (larger moves are clipped back to that distance).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..errors import InputError
from ..options import Options
from ..readers.base import SectionsInput
from ..stripes import Stripe
from ..surface import GridSurface
from .directrices import align_loop, plane_basis, resample_polyline
from .regions import CapPiece, Part, planar_cap

__all__ = ["SMOOTH_FRACTION", "section_grid", "section_parts"]

SMOOTH_FRACTION = 0.2  # no point is moved by more than this share of the tolerance
PLANAR_FRACTION = 0.1  # an end section within this share of the tolerance of a plane is a planar cap


def _noise(points: np.ndarray, closed: bool) -> float:
    """Robust noise level of an ordered polyline from its second differences (k, 3)."""
    p = np.vstack([points[-1:], points, points[:1]]) if closed else points
    d2 = p[2:] - 2 * p[1:-1] + p[:-2]
    mad = np.median(np.abs(d2 - np.median(d2, axis=0)), axis=0)
    # a second difference of white noise has variance 6 sigma^2
    return float(np.linalg.norm(mad / 0.6745) / np.sqrt(6.0))


def _smooth_section(points: np.ndarray, closed: bool, count: int, limit: float) -> np.ndarray:
    """(count, 3) the section smoothed and resampled equally in arc length (a loop repeats its
    first point)."""
    from scipy.interpolate import splev, splprep

    raw, _ = resample_polyline(points, max(count, 2 * len(points)))
    sigma = _noise(points, closed)
    pts = raw[:-1] if closed else raw
    try:
        tck, _ = splprep(pts.T, s=len(pts) * sigma**2 * (len(pts) / len(points)), per=int(closed), quiet=2)
        t = np.linspace(0.0, 1.0, 4 * count)
        dense = np.array(splev(t, tck)).T
    except (ValueError, TypeError):
        dense = raw
    if closed:
        dense[-1] = dense[0]
    out, _ = resample_polyline(dense, count)
    reference, _ = resample_polyline(raw, count)
    return _clip(out, reference, limit)


def _clip(moved: np.ndarray, original: np.ndarray, limit: float) -> np.ndarray:
    d = moved - original
    n = np.linalg.norm(d, axis=-1, keepdims=True)
    return original + d * np.minimum(1.0, limit / np.maximum(n, 1e-300))


def section_grid(data: SectionsInput, options: Options) -> tuple[np.ndarray, bool, np.ndarray]:
    """(nv, nu, 3) grid of the aligned, smoothed sections, closed or not, and the stacking axis."""
    closed = set(data.closed)
    if len(closed) != 1:
        k = data.closed.index(not data.closed[0])
        raise InputError(data.path, f"section {data.labels[k]:g} is {'closed' if data.closed[k] else 'open'} but "
                                    f"section {data.labels[0]:g} is not; sections must be all closed or all open")
    is_closed = data.closed[0]
    cents = np.array([s.mean(axis=0) for s in data.sections])
    steps = np.diff(cents, axis=0)
    drift = steps.sum(axis=0)
    # the axis: the mean normal of the sections' planes, pointing from the first to the last
    normals = np.array([np.linalg.svd(s - s.mean(axis=0), full_matrices=False)[2][2] for s in data.sections])
    normals *= np.where(normals @ (drift if np.linalg.norm(drift) > 0 else normals[0]) < 0, -1.0, 1.0)[:, None]
    axis = normals.mean(axis=0) if is_closed else drift
    if np.linalg.norm(axis) <= 1e-9 * max(float(np.linalg.norm(np.ptp(cents, axis=0))), 1e-300):
        axis = normals[0]
    axis = axis / np.linalg.norm(axis)
    e1, e2 = plane_basis(axis, np.array(_seam(options.seam.value)))
    count = int(np.clip(max(len(s) for s in data.sections), 64, 2000))
    limit = SMOOTH_FRACTION * options.tolerance
    rows = []
    for s in data.sections:
        aligned = align_loop(s, is_closed, axis, e1, e2)
        rows.append(_smooth_section(aligned, is_closed, count, limit))
    grid = np.stack(rows)
    reference = grid.copy()
    if len(grid) >= 5:
        v = _chord(grid)
        try:
            smoothed = smoothing_splines(v, grid.reshape(len(grid), -1))
            grid = _clip(smoothed.reshape(grid.shape), reference, limit)
        except np.linalg.LinAlgError:
            pass
    if is_closed:
        grid[:, -1] = grid[:, 0]
    return grid, is_closed, axis


def _seam(name: str) -> tuple[float, float, float]:
    from .bodies import seam_vector

    x, y, z = seam_vector(name)
    return (float(x), float(y), float(z))


LAMBDA_STEPS = np.linspace(-3.0, 4.0, 141)  # log10 of the smoothing weights tried, over the mean spacing cubed


def smoothing_splines(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Each column of y (n, m) smoothed by the natural cubic smoothing spline over x (n,), its weight
    lambda chosen per column by generalised cross-validation: the values f (n, m) at x.

    f minimises sum (y - f)^2 + lambda * integral f''^2, that is f = (I + lambda K)^-1 y with the
    spline's penalty K = Q R^-1 Q^T (Reinsch). K is diagonalised once, so every column and every
    lambda on a log grid costs a few matrix products (scipy's make_smoothing_spline runs its
    cross-validation column by column in Python: 40 s for the shoe last's 37 x 6000).
    """
    n = len(x)
    h = np.diff(x)
    if n < 5 or not (h > 0).all():
        return y
    inner = np.arange(n - 2)
    q = np.zeros((n, n - 2))
    q[inner, inner] = 1.0 / h[:-1]
    q[inner + 1, inner] = -1.0 / h[:-1] - 1.0 / h[1:]
    q[inner + 2, inner] = 1.0 / h[1:]
    r = np.diag((h[:-1] + h[1:]) / 3.0) + np.diag(h[1:-1] / 6.0, 1) + np.diag(h[1:-1] / 6.0, -1)
    penalty = q @ np.linalg.solve(r, q.T)
    d, u = np.linalg.eigh(0.5 * (penalty + penalty.T))
    d = np.clip(d, 0.0, None)  # two zero eigenvalues: straight lines are not penalised
    z = u.T @ y  # (n, m)
    lam = 10.0 ** LAMBDA_STEPS * float(np.mean(h)) ** 3  # (L,)
    shrink = lam[:, None] * d[None, :] / (1.0 + lam[:, None] * d[None, :])  # (L, n): what I - S keeps
    residual = (shrink ** 2) @ (z ** 2)  # (L, m)
    gcv = n * residual / np.maximum(shrink.sum(axis=1), 1e-300)[:, None] ** 2
    best = np.argmin(gcv, axis=0)  # (m,)
    return u @ (z * (1.0 - shrink[best].T))


def _chord(grid: np.ndarray) -> np.ndarray:
    steps = np.linalg.norm(np.diff(grid, axis=0), axis=2).mean(axis=1)
    return np.concatenate([[0.0], np.cumsum(np.maximum(steps, 1e-12 * max(steps.sum(), 1e-300)))])


def _planar_residual(points: np.ndarray) -> float:
    c = points.mean(axis=0)
    _, _, vt = np.linalg.svd(points - c, full_matrices=False)
    return float(np.abs((points - c) @ vt[2]).max())


def _project_row(row: np.ndarray) -> np.ndarray:
    c = row.mean(axis=0)
    _, _, vt = np.linalg.svd(row - c, full_matrices=False)
    n = vt[2]
    return row - np.outer((row - c) @ n, n)


def section_parts(data: SectionsInput, options: Options) -> tuple[list[Part], dict[str, Any]]:
    grid, closed, axis = section_grid(data, options)
    ends = ["open", "open"]
    planar = [False, False]
    if closed:
        for side, k, raw in ((0, 0, data.sections[0]), (1, -1, data.sections[-1])):
            residual = _planar_residual(raw)
            if residual <= PLANAR_FRACTION * options.tolerance + 3 * _noise(raw, True):
                planar[side] = True
                grid[k] = _project_row(grid[k])  # the band ends exactly on the cap's plane
                ends[side] = "cap"
            else:
                ends[side] = "open (the end section is not planar: no data beyond it)"
    surface = GridSurface(grid)
    gap = surface.interpolation_gap()
    part = Part("B1", "band", surface, None, margin=gap,
                info={"sections": len(data.sections), "closed": closed, "ends": ends,
                      "smoothing_limit": SMOOTH_FRACTION * options.tolerance})
    for side in (0, 1):
        if planar[side]:
            raw = data.sections[0 if side == 0 else -1]
            residual = _planar_residual(raw)
            part.caps.append(("lo" if side == 0 else "hi", "C1" if side == 0 else "C2",
                              _cap_builder(surface, axis, side, residual)))
    parts = [part]
    division = {"axis": [float(x) for x in axis], "sections": len(data.sections), "closed": closed}
    return parts, division


def _cap_builder(surface: GridSurface, axis: np.ndarray, side: int, residual: float):
    def build(stripes: list[Stripe], end: str) -> CapPiece | None:
        v0, v1 = surface.v_range
        level = v0 if side == 0 else v1
        d = None
        for st in stripes:
            for c in (st.lower, st.upper):
                if c.closed and abs(c.level - level) <= 1e-12 * (v1 - v0):
                    d = c
        if d is None:
            d = surface.directrix(level, 400)
        if d.is_point:
            return None
        cap = planar_cap(d.points[:-1] if d.closed else d.points, (-1.0 if side == 0 else 1.0) * axis)
        cap.level = float(level)
        cap.max_deviation = float(residual)
        cap.mean_deviation = float(residual) / 3
        return cap

    return build
