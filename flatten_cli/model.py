"""The data that flows between stages: flat pieces, the pattern, and the per-piece report.

reader -> Surface -> stripes -> FlatPiece -> layout -> Pattern -> writers.
Writers only draw what they are given; nothing here computes geometry.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["PieceStats", "FlatPiece", "Pattern", "SurfaceInfo", "Label"]


@dataclass(frozen=True)
class PieceStats:
    """Figures of one flat piece, as they appear in the report."""

    v_range: tuple[float, float]
    max_deviation: float  # largest distance between stripe and surface, both ways
    mean_deviation: float  # mean distance of the surface samples to the stripe (the paper's Eq. 4)
    area_3d: float
    area_flat: float
    max_edge_strain: float  # largest relative difference between a 3D edge and its flat image
    developability: float  # largest sine between the tangent planes at the ends of a ruling
    diagonal_strain: float  # largest strain of a quadrangle's other diagonal (how non-developable)
    within_tolerance: bool
    rulings: int
    ruled_fallback: bool = False  # True where no near-developable ruling existed (u' = u)
    # elastic pieces (--max-strain): max, p95, area_change (and along_grain, across_grain)
    strain: dict[str, float] | None = None


@dataclass(frozen=True)
class Label:
    """A text on the sheet: ``at`` (2,) its centre, ``angle`` the baseline direction in radians
    (counter-clockwise from x), ``height`` the text height, input units; ``kind`` is "id",
    "name" or "neighbour"."""

    text: str
    at: tuple[float, float]
    angle: float
    height: float
    kind: str = "id"


@dataclass
class FlatPiece:
    """One piece of the pattern: a triangulated stripe in 3D and its exact image in the plane.

    vertex_ids : (n,) int    index of each piece vertex into Pattern.points_3d (shared between
                             pieces along common directrices, so a seam is the same 3D points)
    flat       : (n, 2) float  position on the sheet (after layout), input units
    triangles  : (t, 3) int  into the piece's vertices, counter-clockwise in the plane
    outline    : (k,) int    the boundary loop, counter-clockwise, into the piece's vertices
    rulings    : (r, 2) int  ruling edges (the bend lines), into the piece's vertices
    """

    id: str
    vertex_ids: np.ndarray
    flat: np.ndarray
    triangles: np.ndarray
    outline: np.ndarray
    rulings: np.ndarray
    stats: PieceStats
    # what the pattern stage adds for cutting, in the same frame as ``flat`` (the layout moves it):
    # "cut" (m, 2) the cut line; "notches" and "grain" (q, 2, 2) segments; "labels" list[Label];
    # "neighbours" list[str] the ids of the pieces it shares an edge with
    edges: dict[str, Any] = field(default_factory=dict)


@dataclass
class SurfaceInfo:
    kind: str  # grid | mesh | sections | step
    area: float
    bbox: np.ndarray  # (2, 3) float
    closed_u: bool
    closed_v: bool = False
    extra: dict[str, Any] = field(default_factory=dict)


@dataclass
class Pattern:
    """Everything the writers need.

    points_3d : (N, 3) float  every 3D vertex of every piece
    sheet     : (2,) float    width and length of the material used, input units
    """

    name: str
    input_path: str
    points_3d: np.ndarray
    pieces: list[FlatPiece]
    sheet: np.ndarray
    report: dict[str, Any]
    style_lines: list[np.ndarray] = field(default_factory=list)  # (k, 3) each: the --cuts curves as laid
