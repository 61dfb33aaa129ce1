"""Cubic interpolating splines through a grid's rows and columns (C2, not-a-knot or periodic ends).

The same splines as scipy.interpolate.CubicSpline (tests compare them to rounding), written here
because importing scipy.interpolate takes about 0.34 s (scipy.special and scipy.optimize come with
it): a fifth of a whole `flatten run` of a 401 x 201 grid.
"""

from __future__ import annotations

import numpy as np

__all__ = ["CubicCurve", "cubic_spline"]


class CubicCurve:
    """A piecewise cubic: on [x[i], x[i+1]] the value is sum_k c[k, i] (t - x[i]) ** (3 - k).

    x : (n,) float increasing;  c : (4, n - 1, ...) float.  Outside [x[0], x[-1]] the end pieces
    go on, or with ``periodic`` the parameter wraps round.
    """

    def __init__(self, c: np.ndarray, x: np.ndarray, periodic: bool = False):
        self.c = c
        self.x = x
        self.periodic = periodic

    def __call__(self, t: np.ndarray | float) -> np.ndarray:
        """(len(t), ...) the values at t (a scalar t gives (...))."""
        scalar = np.ndim(t) == 0
        t = np.atleast_1d(np.asarray(t, dtype=float))
        x = self.x
        if self.periodic:
            t = x[0] + np.mod(t - x[0], x[-1] - x[0])
        i = np.clip(np.searchsorted(x, t, side="right") - 1, 0, len(x) - 2)
        dt = (t - x[i]).reshape((-1,) + (1,) * (self.c.ndim - 2))
        c = self.c[:, i]
        out = ((c[0] * dt + c[1]) * dt + c[2]) * dt + c[3]
        return out[0] if scalar else out

    def piece(self, index: tuple) -> CubicCurve:
        """The curve of one component: c[:, :, *index]."""
        return CubicCurve(self.c[(slice(None), slice(None), *index)], self.x, self.periodic)


def cubic_spline(x: np.ndarray, y: np.ndarray, periodic: bool = False) -> CubicCurve:
    """The C2 cubic through (x[i], y[i]) along axis 0 of y (n, ...): not-a-knot ends, or periodic
    (y[-1] must equal y[0]); two points give the line, three with not-a-knot ends the parabola."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    n = len(x)
    if n < 2:
        raise ValueError("a spline needs at least two points")
    d = np.diff(x)
    dx = d.reshape((-1,) + (1,) * (y.ndim - 1))
    slope = np.diff(y, axis=0) / dx
    if n == 2 or (n == 3 and not periodic):
        s = _low_order_slopes(x, d, slope)
    elif periodic:
        s = _periodic_slopes(d, dx, slope)
    else:
        s = _not_a_knot_slopes(d, dx, slope)
    t = (s[:-1] + s[1:] - 2.0 * slope) / dx
    c = np.empty((4, n - 1) + y.shape[1:])
    c[0] = t / dx
    c[1] = (slope - s[:-1]) / dx - t
    c[2] = s[:-1]
    c[3] = y[:-1]
    return CubicCurve(c, x, periodic)


def _low_order_slopes(x: np.ndarray, d: np.ndarray, slope: np.ndarray) -> np.ndarray:
    """Knot slopes of the line (two points) or the parabola (three); d the knots' intervals."""
    if len(x) == 2:
        return np.concatenate([slope, slope])
    curvature = (slope[1] - slope[0]) / (x[2] - x[0])  # the second divided difference
    return np.stack([slope[0] - curvature * d[0], slope[0] + curvature * d[0], slope[1] + curvature * d[1]])


DENSE_KNOTS = 1024  # up to this many knots the system's inverse is formed once per knot vector and kept ...
DENSE_WORK = 16_384  # ... and used where knots x columns are at most this; beyond, elimination is cheaper
_inverses: dict[tuple[bytes, bool], np.ndarray] = {}


def _solve(lower: np.ndarray, diag: np.ndarray, upper: np.ndarray, rhs: np.ndarray, cyclic: bool) -> np.ndarray:
    """Solve the (cyclic) tridiagonal system, all columns of rhs (m, ...) at once: row i is
    lower[i] x[i-1] + diag[i] x[i] + upper[i] x[i+1] (cyclic: x[-1] is x[m-1], x[m] is x[0]).

    A grid's splines along one direction share their knots, so for a few columns the inverse is
    formed once and each solve is one matrix product; for many (a whole grid's rows at once), the
    Thomas algorithm (cyclic: with a Sherman-Morrison correction).
    """
    m = len(diag)
    columns = rhs.size // max(m, 1)
    # a product costs m * m * columns, an elimination m Python steps over the columns
    if m <= DENSE_KNOTS and m * columns <= DENSE_WORK:
        key = (np.stack([lower, diag, upper]).tobytes(), cyclic)
        inverse = _inverses.get(key)
        if inverse is None:
            a = np.diag(diag) + np.diag(lower[1:], -1) + np.diag(upper[:-1], 1)
            if cyclic:
                a[0, -1] += lower[0]
                a[-1, 0] += upper[-1]
            inverse = np.linalg.inv(a)
            if len(_inverses) >= 8:
                _inverses.pop(next(iter(_inverses)))
            _inverses[key] = inverse
        return (inverse @ rhs.reshape(m, -1)).reshape(rhs.shape)
    if not cyclic:
        return _thomas(lower, diag, upper, rhs)
    gamma = -diag[0]
    top, bottom = lower[0], upper[-1]  # x[m-1] in row 0, x[0] in row m-1
    changed = diag.copy()
    changed[0] -= gamma
    changed[-1] -= top * bottom / gamma
    u = np.zeros((m,) + (1,) * (rhs.ndim - 1))
    u[0], u[-1] = gamma, bottom
    y = _thomas(lower, changed, upper, rhs)
    z = _thomas(lower, changed, upper, u)
    factor = (y[0] + top * y[-1] / gamma) / (1.0 + z[0] + top * z[-1] / gamma)
    return y - factor * z


def _thomas(lower: np.ndarray, diag: np.ndarray, upper: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """The tridiagonal solve without pivoting (the spline's rows are diagonally dominant but for the
    not-a-knot ends, which elimination in order takes as well): coefficients (m,), rhs (m, ...)."""
    m = len(diag)
    ratio = [0.0] * m
    scale = [0.0] * m
    lo, di, up = lower.tolist(), diag.tolist(), upper.tolist()
    ratio[0], scale[0] = up[0] / di[0], 1.0 / di[0]
    for i in range(1, m):  # the factors: plain floats
        scale[i] = 1.0 / (di[i] - lo[i] * ratio[i - 1])
        ratio[i] = up[i] * scale[i]
    out = np.array(rhs, dtype=float)
    out[0] *= scale[0]
    for i in range(1, m):  # sequential by nature; each step is vectorised over the columns
        out[i] -= lo[i] * out[i - 1]
        out[i] *= scale[i]
    for i in range(m - 2, -1, -1):
        out[i] -= ratio[i] * out[i + 1]
    return out


def _not_a_knot_slopes(d: np.ndarray, dx: np.ndarray, slope: np.ndarray) -> np.ndarray:
    """Knot slopes (n, ...) of the not-a-knot spline (n >= 4): the third derivative is continuous
    across the second and the last but one knot."""
    n = len(d) + 1
    lower, diag, upper = np.zeros(n), np.zeros(n), np.zeros(n)
    rhs = np.zeros((n,) + slope.shape[1:])
    lower[1:-1] = d[1:]
    diag[1:-1] = 2.0 * (d[:-1] + d[1:])
    upper[1:-1] = d[:-1]
    rhs[1:-1] = 3.0 * (dx[1:] * slope[:-1] + dx[:-1] * slope[1:])
    d0, d1 = d[0], d[1]
    diag[0], upper[0] = d1, d0 + d1
    rhs[0] = ((d0 + 2.0 * (d0 + d1)) * d1 * slope[0] + d0 ** 2 * slope[1]) / (d0 + d1)
    e0, e1 = d[-1], d[-2]
    diag[-1], lower[-1] = e1, e0 + e1
    rhs[-1] = (e0 ** 2 * slope[-2] + (2.0 * (e0 + e1) + e0) * e1 * slope[-1]) / (e0 + e1)
    return _solve(lower, diag, upper, rhs, cyclic=False)


def _periodic_slopes(d: np.ndarray, dx: np.ndarray, slope: np.ndarray) -> np.ndarray:
    """Knot slopes (n, ...) of the periodic spline: a cyclic tridiagonal system over the n - 1
    distinct knots (knot n - 1 is knot 0)."""
    m = len(d)
    prev, prev_dx = np.roll(d, 1), np.roll(dx, 1, axis=0)  # the interval before each knot
    rhs = 3.0 * (dx * np.roll(slope, 1, axis=0) + prev_dx * slope)
    # row i: d[i] s[i-1] + 2 (d[i-1] + d[i]) s[i] + d[i-1] s[i+1]
    if m == 2:  # two knots, each the other's both neighbours
        a = np.array([[2.0 * (prev[0] + d[0]), d[0] + prev[0]], [d[1] + prev[1], 2.0 * (prev[1] + d[1])]])
        s = (np.linalg.inv(a) @ rhs.reshape(2, -1)).reshape(rhs.shape)
    else:
        s = _solve(d.copy(), 2.0 * (prev + d), prev.copy(), rhs, cyclic=True)
    return np.concatenate([s, s[:1]])
