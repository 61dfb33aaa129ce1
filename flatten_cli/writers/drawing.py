"""What DXF and SVG both draw for a piece: its outline, cut line, label place and marks.

These helpers only derive drawing primitives from the piece (an offset of the outline, a point
to put the name); they compute no pattern geometry.
"""

from __future__ import annotations

import math

import numpy as np
import shapely
from shapely.geometry.polygon import orient
from shapely.ops import polylabel

from ..model import FlatPiece
from ..options import UNIT_MM, Units

__all__ = [
    "MITRE_LIMIT",
    "MAX_LABEL_MM",
    "outline_points",
    "cut_points",
    "label_anchor",
    "ruling_segments",
    "notch_segments",
]

MITRE_LIMIT = 4.0  # sharp corners of the cut line are clipped beyond 4 x the seam allowance
MAX_LABEL_MM = 10.0  # labels are never taller than this, whatever the piece size
LABEL_FRACTION = 0.25  # of the diameter of the largest circle inside the piece


def outline_points(piece: FlatPiece) -> np.ndarray:
    """The piece's boundary loop on the sheet, (k, 2) float, without a repeated first point."""
    return np.asarray(piece.flat, dtype=float)[np.asarray(piece.outline, dtype=int)]


def _polygon(points: np.ndarray) -> shapely.Polygon:
    """A valid polygon of a loop (k, 2); a self-touching loop is repaired to its largest part."""
    poly = shapely.Polygon(points)
    if not poly.is_valid:
        fixed = shapely.make_valid(poly)
        parts = [g for g in getattr(fixed, "geoms", [fixed]) if isinstance(g, shapely.Polygon)]
        if parts:
            poly = max(parts, key=lambda g: g.area)
    return poly


def cut_points(outline: np.ndarray, allowance: float) -> np.ndarray:
    """The cut line: the outline offset outward by the seam allowance.

    outline   : (k, 2) float  counter-clockwise boundary loop
    allowance : seam allowance, input units; 0 gives the outline itself
    returns (m, 2) float, counter-clockwise, without a repeated first point
    """
    if allowance <= 0 or len(outline) < 3:
        return np.asarray(outline, dtype=float)
    grown = _polygon(outline).buffer(allowance, join_style="mitre", mitre_limit=MITRE_LIMIT)
    if isinstance(grown, shapely.MultiPolygon):
        grown = max(grown.geoms, key=lambda g: g.area)
    # only the exterior is cut: an outward offset can close a narrow notch into a hole
    ring = np.asarray(orient(shapely.Polygon(grown.exterior), 1.0).exterior.coords)
    return ring[:-1]


def label_anchor(outline: np.ndarray, units: Units) -> tuple[np.ndarray, float]:
    """Where to write a piece's name and how tall, so the text sits inside the piece.

    outline : (k, 2) float  boundary loop
    returns the text centre (2,) float and the text height in input units:
    min(10 mm, 0.25 x the diameter of the largest inscribed circle).
    """
    poly = _polygon(outline)
    if poly.is_empty or poly.area <= 0:
        centre = np.asarray(outline, dtype=float).mean(axis=0)
        return centre, MAX_LABEL_MM / UNIT_MM[units] * 0.1
    size = math.sqrt(poly.area)
    try:
        point = polylabel(poly, tolerance=max(size * 1e-3, 1e-12))
    except Exception:  # polylabel rejects some degenerate rings; any interior point will do
        point = poly.point_on_surface()
    radius = poly.exterior.distance(point)
    height = min(MAX_LABEL_MM / UNIT_MM[units], LABEL_FRACTION * 2 * radius)
    return np.array([point.x, point.y]), float(height)


def ruling_segments(piece: FlatPiece) -> np.ndarray:
    """The piece's rulings (bend lines) on the sheet, (r, 2, 2) float: [ruling][end][x, y]."""
    rulings = np.asarray(piece.rulings, dtype=int).reshape(-1, 2)
    return np.asarray(piece.flat, dtype=float)[rulings]


def notch_segments(piece: FlatPiece) -> np.ndarray:
    """Match marks of a piece, (m, 2, 2) float, from ``piece.edges["notches"]`` when present.

    The pattern stage may store notches as flat segments (m, 2, 2) on the sheet; without
    them the NOTCHES layer stays empty.
    """
    notches = piece.edges.get("notches") if isinstance(piece.edges, dict) else None
    if notches is None:
        return np.zeros((0, 2, 2))
    return np.asarray(notches, dtype=float).reshape(-1, 2, 2)
