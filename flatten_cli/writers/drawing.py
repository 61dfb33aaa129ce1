"""What DXF and SVG both draw for a piece: its outline, cut line, marks and labels.

The pattern stage (flatten_cli/pattern.py) stores the cut line, notches, grain line and labels
in ``piece.edges``; these helpers hand them to the writers. For a piece that did not go through
that stage (a test, a script) they fall back to the plain drawing primitives: the outline offset
by the allowance, the piece id at the widest place, and no marks.
"""

from __future__ import annotations

import numpy as np

from ..layout import MITRE_LIMIT, offset_outline
from ..model import FlatPiece, Label
from ..options import Units
from ..pattern import MAX_LABEL_MM, label_anchor

__all__ = [
    "MITRE_LIMIT",
    "MAX_LABEL_MM",
    "outline_points",
    "cut_points",
    "label_anchor",
    "piece_labels",
    "ruling_segments",
    "notch_segments",
    "grain_segments",
]


def _stored(piece: FlatPiece, key: str):
    return piece.edges.get(key) if isinstance(piece.edges, dict) else None


def outline_points(piece: FlatPiece) -> np.ndarray:
    """The piece's boundary loop on the sheet, (k, 2) float, without a repeated first point."""
    return np.asarray(piece.flat, dtype=float)[np.asarray(piece.outline, dtype=int)]


def cut_points(piece: FlatPiece, allowance: float) -> np.ndarray:
    """The cut line (m, 2): the stored one, else the outline offset outward by the allowance."""
    cut = _stored(piece, "cut")
    if cut is not None and len(cut) >= 3:
        return np.asarray(cut, dtype=float)
    return offset_outline(outline_points(piece), allowance)


def piece_labels(piece: FlatPiece, units: Units) -> list[Label]:
    """The texts of a piece: the stored labels, else its id at the widest place."""
    labels = _stored(piece, "labels")
    if labels:
        return list(labels)
    centre, height = label_anchor(outline_points(piece), units)
    return [Label(piece.id, (float(centre[0]), float(centre[1])), 0.0, height, "id")]


def ruling_segments(piece: FlatPiece) -> np.ndarray:
    """The piece's rulings (bend lines) on the sheet, (r, 2, 2) float: [ruling][end][x, y]."""
    rulings = np.asarray(piece.rulings, dtype=int).reshape(-1, 2)
    return np.asarray(piece.flat, dtype=float)[rulings]


def _segments(piece: FlatPiece, key: str) -> np.ndarray:
    found = _stored(piece, key)
    if found is None:
        return np.zeros((0, 2, 2))
    return np.asarray(found, dtype=float).reshape(-1, 2, 2)


def notch_segments(piece: FlatPiece) -> np.ndarray:
    """Match marks of a piece, (m, 2, 2) float, from ``piece.edges["notches"]`` when present."""
    return _segments(piece, "notches")


def grain_segments(piece: FlatPiece) -> np.ndarray:
    """The grain line (a double-headed arrow) of a piece, (g, 2, 2) float, when present."""
    return _segments(piece, "grain")
