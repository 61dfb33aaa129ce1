"""What DXF and SVG both draw for a piece: its outline, cut line, label place and marks.

These helpers only derive drawing primitives from the piece (an offset of the outline, a point
to put the name); they compute no pattern geometry.
"""

from __future__ import annotations

import math

import numpy as np
from shapely.ops import polylabel

from ..layout import MITRE_LIMIT, offset_outline, valid_polygon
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

MAX_LABEL_MM = 10.0  # labels are never taller than this, whatever the piece size
LABEL_FRACTION = 0.25  # of the diameter of the largest circle inside the piece


def outline_points(piece: FlatPiece) -> np.ndarray:
    """The piece's boundary loop on the sheet, (k, 2) float, without a repeated first point."""
    return np.asarray(piece.flat, dtype=float)[np.asarray(piece.outline, dtype=int)]


cut_points = offset_outline  # the cut line is the outline offset by the seam allowance


def label_anchor(outline: np.ndarray, units: Units) -> tuple[np.ndarray, float]:
    """Where to write a piece's name and how tall, so the text sits inside the piece.

    outline : (k, 2) float  boundary loop
    returns the text centre (2,) float and the text height in input units:
    min(10 mm, 0.25 x the diameter of the largest inscribed circle).
    """
    poly = valid_polygon(outline)
    if poly.is_empty or poly.area <= 0:
        centre = np.asarray(outline, dtype=float).mean(axis=0)
        return centre, MAX_LABEL_MM / UNIT_MM[units] * 0.1
    size = math.sqrt(poly.area)
    try:
        point = polylabel(poly, tolerance=max(size * 2e-2, 1e-12))  # a label needs no more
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
