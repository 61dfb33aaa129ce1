"""Style lines (`--cuts FILE`): the designer's own seam curves, read (curves.py) and laid onto
the pieces' triangles as edges (insert.py); the pieces are then cut along them (clip.py), or, for
a mesh divided into facets, grown between them (regions.py)."""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["cut_along"]


def cut_along(points_3d: np.ndarray, pieces: list, options: Any
              ) -> tuple[np.ndarray, list, dict[str, Any], list[np.ndarray]]:
    """The pattern's pieces cut along the style lines of options.cuts: (3D points, pieces, the
    report's "cuts" block, the lines as laid). A curve off the surface is an InputError naming it."""
    from .clip import clip_pieces
    from .curves import read_cuts
    from .regions import check_reach

    curves = read_cuts(list(options.cuts))
    triangles = np.vstack([np.asarray(points_3d)[p.vertex_ids][p.triangles] for p in pieces])
    check_reach(curves, triangles, options.cut_distance * options.tolerance, options.length_units.value)
    elastic = (options.max_strain, options.max_ease, options.grain) if options.max_strain > 0 else None
    clipped = clip_pieces(points_3d, pieces, curves, options.tolerance, elastic)
    return clipped.points_3d, clipped.pieces, clipped.block, clipped.lines
