"""`flatten info`: what was read, and what flattening it will take."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np

from .curvature import curvatures, stripe_estimate
from .options import Options, Units
from .readers import GridInput, read_input
from .surface import GridSurface

__all__ = ["describe"]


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
