"""The regions a division produces, before any is flattened: a Part is a surface to cover with
stripes (a run of sections, a grid, a STEP face) with its planar caps; a PartsResult is the pattern
all of them made together."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..model import FlatPiece
from ..options import Direction
from ..stripes import Stripe

__all__ = ["CapPiece", "Part", "PartsResult", "planar_cap", "triangulate_polygon"]


@dataclass
class CapPiece:
    """A planar piece: 3D points (k, 3) on its plane, flat (k, 2) the same points in the plane's own
    coordinates (an exact isometry), triangles (t, 3), outline (k,) the boundary loop."""

    points: np.ndarray
    flat: np.ndarray
    triangles: np.ndarray
    outline: np.ndarray
    max_deviation: float = 0.0
    mean_deviation: float = 0.0
    level: float = 0.0


@dataclass
class Part:
    """One piece of the division: a surface to cover with stripes, and/or planar caps."""

    name: str
    kind: str  # band | face | cap
    surface: Any = None  # GridSurface | SectionSurface
    direction: Direction | None = None  # fixed direction (sections are the directrices), or None
    margin: float = 0.0
    caps: list[tuple[str, str, Any]] = field(default_factory=list)  # (end "lo"/"hi", name, builder)
    info: dict[str, Any] = field(default_factory=dict)
    # (band, end "lo"/"hi"): this part is a curved cap sewn to that band's last directrix; it is
    # flattened after the band (caps.py)
    rim_of: tuple[Part, str] | None = None


@dataclass
class PartsResult:
    points_3d: np.ndarray
    pieces: list[FlatPiece]
    stripes: list[Stripe]
    surface: Any
    direction: str
    gap: float
    patch: Callable[[dict[str, Any]], None]
    complete: bool = True  # every piece within tolerance and nothing left uncovered
    cuts: dict[str, Any] | None = None  # the report's "cuts" block where the pieces grew between style lines
    style_lines: list[np.ndarray] = field(default_factory=list)  # those lines as laid, for pictures
    junctions: int = 0  # where a mesh's sections split or join: seams sewn across a section plane


def triangulate_polygon(xy: np.ndarray) -> np.ndarray:
    """(t, 3) triangles of a simple polygon (k, 2) by constrained Delaunay, as vertex indices."""
    import shapely
    from scipy.spatial import cKDTree

    poly = shapely.Polygon(xy)
    if not poly.is_valid:
        poly = shapely.make_valid(poly)
        poly = max(getattr(poly, "geoms", [poly]), key=lambda g: getattr(g, "area", 0.0))
    tris = shapely.constrained_delaunay_triangles(poly)
    coords = np.array([np.asarray(t.exterior.coords)[:3] for t in tris.geoms])  # (t, 3, 2)
    if len(coords) == 0:
        return np.zeros((0, 3), dtype=np.int64)
    _, idx = cKDTree(xy).query(coords.reshape(-1, 2))
    tri = idx.reshape(-1, 3)
    tri = tri[(tri[:, 0] != tri[:, 1]) & (tri[:, 1] != tri[:, 2]) & (tri[:, 0] != tri[:, 2])]
    return tri


def planar_cap(loop: np.ndarray, normal: np.ndarray) -> CapPiece:
    """The flat piece closing a planar loop.

    loop   : (k, 3) float  the boundary, in order, not repeating its first point
    normal : (3,) the side the piece is seen from (outward), so the flat image is not mirrored
    The points are projected onto their best plane first, so the piece is exactly flat and
    its flat image keeps every 3D edge length.
    """
    centre = loop.mean(axis=0)
    _, _, vt = np.linalg.svd(loop - centre, full_matrices=False)
    n = vt[2] if np.dot(vt[2], normal) >= 0 else -vt[2]
    e1 = vt[0]
    e2 = np.cross(n, e1)
    rel = loop - centre
    xy = np.column_stack([rel @ e1, rel @ e2])
    points = centre + xy[:, :1] * e1 + xy[:, 1:] * e2
    x, y = xy[:, 0], xy[:, 1]
    area = 0.5 * float((x * np.roll(y, -1) - np.roll(x, -1) * y).sum())
    outline = np.arange(len(loop)) if area > 0 else np.arange(len(loop))[::-1].copy()
    tri = triangulate_polygon(xy)
    # counter-clockwise in the plane
    a, b, c = xy[tri[:, 0]], xy[tri[:, 1]], xy[tri[:, 2]]
    signed = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    tri = np.where((signed < 0)[:, None], tri[:, [0, 2, 1]], tri)
    return CapPiece(points, xy, tri, outline)
