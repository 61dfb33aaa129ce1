"""Elber 1995: ruled stripes between iso-curves, split where the normal curvature peaks.

Every stripe is the plain ruled surface between two iso-curves: a ruling joins the same
parameter u on both (u' = u), with no search for developable rulings. A stripe outside the
tolerance is split at the largest local maximum of the normal curvature in v inside it (Elber's
rule: the surface bends most there, so a directrix there serves both halves), or at its middle
where the curvature has no peak inside (constant, or rising to one end). The stripes unroll with
the same exact construction as the divide-and-conquer core (pieces.stripe_pieces).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from ..curvature import curvatures
from ..options import Direction, Metric, Options
from ..stripes import Stripe, StripeBuilder
from ..surface import GridSurface
from . import MethodResult

__all__ = ["curvature_profile", "split_level", "elber_stripes", "flatten"]


def curvature_profile(surface: GridSurface) -> np.ndarray:
    """(nv,) the largest absolute normal curvature in the v direction along every grid row."""
    _, _, k_v = curvatures(surface)
    k = np.abs(np.nan_to_num(k_v, nan=0.0, posinf=0.0, neginf=0.0))
    return k.max(axis=1)


def split_level(vb: float, ve: float, levels: np.ndarray, profile: np.ndarray, flat: float) -> tuple[float, bool]:
    """Where Elber splits the stripe [vb, ve]: (level, True) at the largest interior local maximum of
    the curvature profile (rows at `levels`), else (the middle, False).

    Rows within a tenth of the width of either end do not count (a split there gains nothing),
    nor does a profile that varies by less than `flat` (relative) inside the stripe.
    """
    width = ve - vb
    inside = np.flatnonzero((levels > vb + 0.1 * width) & (levels < ve - 0.1 * width))
    middle = 0.5 * (vb + ve)
    if len(inside) < 3:
        return middle, False
    values = profile[inside]
    top = float(values.max())
    if top <= 0 or top - float(values.min()) <= flat * top:
        return middle, False
    i = inside[1:-1]
    peak = i[(profile[i] >= profile[i - 1]) & (profile[i] >= profile[i + 1]) & (profile[i] > profile[inside].min())]
    if len(peak) == 0:
        return middle, False
    return float(levels[peak[np.argmax(profile[peak])]]), True


def elber_stripes(surface: GridSurface, options: Options, margin: float,
                  cap: int | None = None) -> tuple[list[Stripe], dict[str, int]] | None:
    """Ruled stripes along v within tolerance; None when more than `cap` would be needed."""
    metric_max = options.metric == Metric.max
    builder = StripeBuilder(surface, options.tolerance, options.stripes, margin if metric_max else 0.0, ruled=True)
    profile = curvature_profile(surface)
    v0, v1 = surface.v_range
    min_width = (v1 - v0) * 1e-5
    counts = {"curvature_splits": 0, "midpoint_splits": 0}
    done: list[Stripe] = []
    todo = [(v0, v1)]
    while todo:
        vb, ve = todo.pop()
        stripe = builder.build(vb, ve)
        # u' = u is the method here, not a fallback for want of developable rulings
        stripe.rulings = dataclasses.replace(stripe.rulings, fallback=False)
        value = stripe.max_deviation if metric_max else stripe.mean_deviation
        if value <= builder.budget or ve - vb <= min_width:
            done.append(stripe)
            if cap is not None and len(done) > cap:
                return None
            if len(done) > options.stripes.max_stripes:
                from ..errors import OptionsError

                raise OptionsError(f"a tolerance of {options.tolerance:g} needs more than "
                                   f"{options.stripes.max_stripes} ruled stripes on this surface")
            continue
        level, at_peak = split_level(vb, ve, surface.v, profile, options.methods.elber_flat_curvature)
        counts["curvature_splits" if at_peak else "midpoint_splits"] += 1
        todo += [(level, ve), (vb, level)]
    return sorted(done, key=lambda s: s.v_range[0]), counts


def flatten(surface: GridSurface, options: Options, margin: float) -> MethodResult:
    """Elber's ruled stripes in the chosen direction (auto: the one needing fewer stripes)."""
    from ..striping import assemble_pieces  # the same pieces and shared vertices as the core

    candidates = {"v": lambda: surface, "u": surface.transposed}
    order = ["v", "u"] if options.direction == Direction.auto else [options.direction.value]
    best: tuple[list[Stripe], dict[str, int], str] | None = None
    for name in order:
        found = elber_stripes(candidates[name](), options, margin, cap=len(best[0]) if best else None)
        if found is None:
            continue
        stripes, counts = found
        if best is None or len(stripes) < len(best[0]) or (
            len(stripes) == len(best[0])
            and sum(s.max_deviation for s in stripes) < sum(s.max_deviation for s in best[0])
        ):
            best = (stripes, counts, name)
    assert best is not None
    stripes, counts, direction = best
    points_3d, pieces = assemble_pieces(stripes, options)
    details: dict[str, Any] = {"rulings": "u' = u (same parameter on both iso-curves)", **counts}
    return MethodResult(points_3d, pieces, direction, stripes=stripes, details=details)
