"""Curvature of a grid surface by finite differences, and the stripe count it implies: the
estimates `flatten info` prints and Elber's method sizes its stripes by."""

from __future__ import annotations

import numpy as np

from .surface import GridSurface

__all__ = ["curvatures", "stripe_estimate"]


def curvatures(surface: GridSurface) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Gaussian curvature and the normal curvatures along u and v at the grid points,
    from finite differences of the grid: each (nv, nu)."""
    p = surface.points
    su = np.gradient(p, surface.u, axis=1)
    sv = np.gradient(p, surface.v, axis=0)
    suu = np.gradient(su, surface.u, axis=1)
    suv = np.gradient(su, surface.v, axis=0)
    svv = np.gradient(sv, surface.v, axis=0)
    n = np.cross(su, sv)
    norm = np.linalg.norm(n, axis=-1, keepdims=True)
    n = n / np.where(norm > 0, norm, 1.0)
    E, F, G = (np.einsum("...i,...i", a, b) for a, b in ((su, su), (su, sv), (sv, sv)))
    L, M, N = (np.einsum("...i,...i", a, n) for a in (suu, suv, svv))
    det = E * G - F * F
    with np.errstate(divide="ignore", invalid="ignore"):
        K = np.where(det > 0, (L * N - M * M) / det, np.nan)
        k_u = np.where(E > 0, L / E, np.nan)
        k_v = np.where(G > 0, N / G, np.nan)
    return K, k_u, k_v


def stripe_estimate(grid: np.ndarray, tol: float, k_v: np.ndarray | None = None) -> int:
    """Stripes across a (nv, nu, 3) grid, its directrices along its rows: a stripe of width w
    deviates by about k w^2 / 8, so the count is the integral of sqrt(k / (8 tol)) along v, with k
    at each level the largest normal curvature across the rows there (edge rows, with one-sided
    differences, take their neighbour's); k_v: those curvatures where the caller has them."""
    if min(grid.shape[:2]) < 3:
        return 1
    if k_v is None:
        _, _, k_v = curvatures(GridSurface(grid))
    k = np.nan_to_num(np.abs(k_v), nan=0.0)
    k[[0, -1]] = k[[1, -2]]
    k[:, [0, -1]] = k[:, [1, -2]]
    step = np.linalg.norm(np.diff(grid, axis=0), axis=-1)  # (nv - 1, nu)
    per_level = (np.sqrt(0.5 * (k[1:] + k[:-1]) / (8 * tol)) * step).max(axis=1)
    return max(1, int(np.ceil(per_level.sum())))
