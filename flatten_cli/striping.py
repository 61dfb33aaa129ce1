"""A grid surface to its stripes and their flat pieces: the core every input kind ends in
(grids directly; meshes, sections and STEP faces once per region)."""

from __future__ import annotations

import numpy as np

from .model import FlatPiece
from .options import Direction, Metric, Options, Prefer
from .pieces import StripPiece, stripe_pieces
from .stripes import Stripe, approximate
from .surface import Directrix, GridSurface

__all__ = ["assemble_pieces", "flatten_surface", "roll_estimate"]


def flatten_surface(surface: GridSurface, options: Options, margin: float = 0.0, cap: int | None = None
                    ) -> tuple[list[Stripe], str] | None:
    """Stripes over the surface in the chosen direction; with auto, the direction that needs
    fewer stripes (then less total deviation), or with --prefer material the one whose pieces
    need less roll (roll_estimate). Returns (stripes, "u" | "v"), or None where every direction
    needs more than `cap` stripes.
    margin: deviation kept in reserve for the grid's own interpolation error."""
    candidates = {"v": lambda: surface, "u": surface.transposed}
    order = ["v", "u"] if options.direction == Direction.auto else [options.direction.value]
    by_material = options.prefer == Prefer.material and len(order) == 2
    best: tuple[list[Stripe], str] | None = None
    best_roll = np.inf
    for name in order:
        if not by_material:
            cap = len(best[0]) if best else cap
        stripes = approximate(candidates[name](), options.tolerance, options.metric, options.split,
                              options.stripes, cap=cap, margin=margin)
        if stripes is None:
            continue
        if by_material:
            roll = roll_estimate(stripes, options)
            if roll < best_roll:
                best, best_roll = (stripes, name), roll
        elif best is None or len(stripes) < len(best[0]) or (
            len(stripes) == len(best[0])
            and sum(s.max_deviation for s in stripes) < sum(s.max_deviation for s in best[0])
        ):
            best = (stripes, name)
    assert best is not None or cap is not None
    return best


def roll_estimate(stripes: list[Stripe], options: Options) -> float:
    """The sheet area the stripes' pieces would take: each piece's flat convex hull grown by the
    seam allowance and half the gap (area A + P r + pi r^2). Nesting rarely fills a piece's
    inside: the parallels of a sphere unroll to arcs of annuli whose hollows stay empty."""
    from scipy.spatial import ConvexHull

    grown = options.seam_allowance + 0.5 * options.gap
    total = 0.0
    for stripe in stripes:
        for piece in stripe_pieces(stripe, options.tolerance, options.metric == Metric.max):
            hull = ConvexHull(piece.flat)
            ring = piece.flat[hull.vertices]
            perimeter = float(np.linalg.norm(np.roll(ring, -1, axis=0) - ring, axis=1).sum())
            total += float(hull.volume) + perimeter * grown + np.pi * grown * grown
    return total


def _piece_ids(pieces_per_stripe: list[list[StripPiece]]) -> list[str]:
    width = max(2, len(str(len(pieces_per_stripe))))
    ids = []
    for n, group in enumerate(pieces_per_stripe, start=1):
        base = f"S{n:0{width}d}"
        ids += [base] if len(group) == 1 else [base + chr(ord("a") + k) for k in range(len(group))]
    return ids


def assemble_pieces(stripes: list[Stripe], options: Options) -> tuple[np.ndarray, list[FlatPiece]]:
    """Flat pieces with vertex ids into one 3D vertex table, shared along common directrices."""
    groups = [stripe_pieces(s, options.tolerance, options.metric == Metric.max) for s in stripes]
    offsets: dict[int, int] = {}
    tables: list[np.ndarray] = []
    total = 0

    def offset(d: Directrix) -> int:
        nonlocal total
        if id(d) not in offsets:
            offsets[id(d)] = total
            tables.append(d.points[:-1] if d.closed else d.points)
            total += len(tables[-1])
        return offsets[id(d)]

    pieces = []
    for piece_id, sp in zip(_piece_ids(groups), [p for g in groups for p in g], strict=True):
        ends = (sp.stripe.lower, sp.stripe.upper)
        ids = np.empty(len(sp.source), dtype=np.int64)
        for side, d in enumerate(ends):
            sel = sp.source[:, 0] == side
            idx = sp.source[sel, 1]
            if d.closed:
                idx = idx % (len(d.points) - 1)  # the closing sample is the first one
            ids[sel] = offset(d) + idx
        pieces.append(FlatPiece(piece_id, ids, sp.flat, sp.triangles, sp.outline, sp.rulings, sp.stats))
    return np.vstack(tables), pieces
