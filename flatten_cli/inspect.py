"""`flatten info`: what was read, and what flattening it will take."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np

from .options import Options, Units
from .readers import GridInput, read_input
from .surface import GridSurface

__all__ = ["curvatures", "describe", "stripe_estimate"]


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


def describe(path: Path, options: Options | None = None) -> list[str]:
    """What `flatten info` prints; estimates at options.tolerance (-t 0.5% resolved here)."""
    from .pipeline import units_warning

    grid = read_input(path)
    options = options or Options()
    warning = units_warning(grid, options.units or Units(grid.units or "mm"), path)
    return _described(path, grid, options) + ([warning] if warning else [])


def _described(path: Path, grid: Any, options: Options) -> list[str]:
    if options.tolerance_relative is not None:
        from .pipeline import resolved_tolerance

        options = dataclasses.replace(options, tolerance=resolved_tolerance(grid, options), tolerance_relative=None)
    if not isinstance(grid, GridInput):  # meshes, cross-sections, STEP
        from .describe_inputs import describe_other

        return describe_other(path, grid, options)
    surface = GridSurface(grid.points, grid.u, grid.v)
    pts = grid.points.reshape(-1, 3)
    size = np.ptp(pts, axis=0)
    K, _, _ = curvatures(surface)
    # Edge rows and poles have one-sided differences: judge curvature on the interior.
    inner = K[1:-1, 1:-1] if min(K.shape) > 2 else K
    finite = inner[np.isfinite(inner)]
    k_lo, k_hi = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 0.0)
    typical = 1.0 / max(float(np.linalg.norm(size)), 1e-300) ** 2
    developable = max(abs(k_lo), abs(k_hi)) < 1e-3 * typical
    tol = options.tolerance
    estimates = {"v": stripe_estimate(grid.points, tol), "u": stripe_estimate(grid.points.transpose(1, 0, 2), tol)}
    units = grid.units or "not stated (mm assumed)"
    return [
        f"file: {path}",
        f"kind: {grid.kind}, {grid.nv} x {grid.nu} points (rows along v x columns along u)",
        f"units: {units}",
        f"bounding box: [{', '.join(f'{x:.6g}' for x in pts.min(0))}] .. [{', '.join(f'{x:.6g}' for x in pts.max(0))}]"
        f" (size {' x '.join(f'{x:.6g}' for x in size)})",
        f"closed in u: {'yes' if surface.closed_u else 'no'}, closed in v: {'yes' if surface.closed_v else 'no'},"
        f" poles: {int(surface.poles.sum())}",
        f"Gaussian curvature: {k_lo:.4g} .. {k_hi:.4g}",
        f"developable: {'yes' if developable else 'no'}",
        f"estimated stripes at tolerance {tol:g}: about {min(estimates.values())}"
        f" (along v: {estimates['v']}, along u: {estimates['u']})",
    ]
