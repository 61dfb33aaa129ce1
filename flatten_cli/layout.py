"""Placing flat pieces on the material: rigid turns and shelf (row) packing.

Pieces are only ever rotated and translated, never mirrored: leather, fabric and sail cloth
have a right side, and a mirrored piece would be cut from the wrong face.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import shapely
from shapely.geometry.polygon import orient

from .errors import LayoutError, OptionsError
from .model import FlatPiece

__all__ = [
    "DEFAULT_SHEET_WIDTH", "MITRE_LIMIT", "layout_rows", "upright_rotation", "rotate", "offset_outline",
    "valid_polygon",
]

DEFAULT_SHEET_WIDTH = 1000.0  # input units, when no --sheet-width is given
MITRE_LIMIT = 4.0  # sharp corners of a cut line are clipped beyond 4 x the seam allowance
_FIT_SLACK = 1e-9  # relative: a piece exactly as wide as the sheet still fits


def rotate(points: np.ndarray, angle: float) -> np.ndarray:
    """Turn points counter-clockwise about the origin.

    points : (n, 2) float
    angle  : radians
    returns (n, 2) float
    """
    c, s = math.cos(angle), math.sin(angle)
    # a proper rotation (det +1): never a reflection
    rot = np.array([[c, -s], [s, c]])
    return points @ rot.T


def upright_rotation(outline: np.ndarray) -> float:
    """Angle that turns a piece so its minimum-area bounding rectangle has its long side along x.

    outline : (k, 2) float  the piece's boundary loop
    returns the rotation angle in radians, in (-pi/2, pi/2], so the turn is the smallest one.
    """
    # the hull of the points is the hull of the polygon, and a MultiPoint needs no valid ring
    rect = shapely.minimum_rotated_rectangle(shapely.MultiPoint(outline))
    if isinstance(rect, shapely.Polygon):
        corners = np.asarray(rect.exterior.coords)[:3]
        sides = np.diff(corners, axis=0)  # (2, 2): two adjacent sides
        long_side = sides[np.argmax(np.hypot(sides[:, 0], sides[:, 1]))]
    elif isinstance(rect, shapely.LineString):  # collinear points: the line itself
        coords = np.asarray(rect.coords)
        long_side = coords[-1] - coords[0]
    else:  # a single point: nothing to turn
        return 0.0
    angle = -math.atan2(long_side[1], long_side[0])
    # a side and its reverse give the same rectangle: keep the smaller turn
    if angle <= -math.pi / 2:
        angle += math.pi
    elif angle > math.pi / 2:
        angle -= math.pi
    return angle


def valid_polygon(loop: np.ndarray) -> shapely.Polygon:
    """A valid polygon of a loop (k, 2); a self-touching loop is repaired to its largest part."""
    poly = shapely.Polygon(loop)
    if not poly.is_valid:
        fixed = shapely.make_valid(poly)
        parts = [g for g in getattr(fixed, "geoms", [fixed]) if isinstance(g, shapely.Polygon)]
        if parts:
            poly = max(parts, key=lambda g: g.area)
    return poly


def offset_outline(outline: np.ndarray, allowance: float) -> np.ndarray:
    """The cut line: the outline offset outward by the seam allowance, mitred corners.

    outline   : (k, 2) float  counter-clockwise boundary loop
    allowance : seam allowance, input units; 0 gives the outline itself
    returns (m, 2) float, counter-clockwise, without a repeated first point
    """
    if allowance <= 0 or len(outline) < 3:
        return np.asarray(outline, dtype=float)
    grown = valid_polygon(outline).buffer(allowance, join_style="mitre", mitre_limit=MITRE_LIMIT)
    if isinstance(grown, shapely.MultiPolygon):
        grown = max(grown.geoms, key=lambda g: g.area)
    # only the exterior is cut: an outward offset can close a narrow notch into a hole
    ring = np.asarray(orient(shapely.Polygon(grown.exterior), 1.0).exterior.coords)
    return ring[:-1]


def _footprint(piece: FlatPiece, flat: np.ndarray, allowance: float) -> np.ndarray:
    """Lower-left and upper-right corner (2, 2) of what the piece takes on the sheet.

    flat : (n, 2) float  the piece's vertices in their current (turned) frame
    With a seam allowance that is the box of the cut line, so cut lines keep the gap.
    """
    if len(flat) == 0:
        return np.zeros((2, 2))
    if allowance > 0 and len(piece.outline) >= 3:
        flat = offset_outline(flat[np.asarray(piece.outline, dtype=int)], allowance)
    return np.stack([flat.min(axis=0), flat.max(axis=0)])


def layout_rows(
    pieces: list[FlatPiece],
    gap: float,
    sheet_width: float | None,
    sheet_length: float | None,
    seam_allowance: float = 0.0,
) -> tuple[list[FlatPiece], np.ndarray]:
    """Turn every piece upright and place the pieces in shelves (rows) on the sheet.

    Each piece is turned rigidly so its minimum-area bounding rectangle lies along x, then the
    pieces, tallest first, go left to right into the first row with room (first-fit decreasing
    height), rows stacked bottom to top, with ``gap`` between pieces and along the border.
    A piece too long for the sheet width is tried turned by a quarter, long side along y.

    pieces       : each with ``flat`` (n, 2) in any frame
    gap          : clearance between pieces and to the sheet border, input units
    sheet_width  : width of the material (x), or None for max(1000, widest piece + 2 gaps)
    sheet_length : length available (y), or None for unlimited
    seam_allowance : how far the cut line lies outside the outline; the gap is kept between
                   cut lines (outlines are then gap + 2 x allowance apart)
    returns the moved pieces (new objects, in the input order) and the sheet size
    (width, used length) as a (2,) float array.

    Raises LayoutError when a piece is wider than the sheet in both orientations, or when the
    pieces need more than ``sheet_length``.
    """
    if not (math.isfinite(gap) and gap >= 0):
        raise OptionsError(f"the gap between pieces must be a number >= 0, got {gap}")
    for name, value in (("sheet width", sheet_width), ("sheet length", sheet_length)):
        if value is not None and not (math.isfinite(value) and value > 0):
            raise OptionsError(f"the {name} must be a number > 0, got {value}")
    if not (math.isfinite(seam_allowance) and seam_allowance >= 0):
        raise OptionsError(f"the seam allowance must be a number >= 0, got {seam_allowance}")

    flats = [np.asarray(piece.flat, dtype=float).reshape(-1, 2) for piece in pieces]
    angles = np.zeros(len(pieces))
    for k, (piece, flat) in enumerate(zip(pieces, flats, strict=True)):
        if len(flat):
            outline = flat[np.asarray(piece.outline, dtype=int)] if len(piece.outline) else flat
            angles[k] = upright_rotation(outline)
    turned = [rotate(flat, angle) for flat, angle in zip(flats, angles, strict=True)]
    boxes = np.array([_footprint(p, f, seam_allowance) for p, f in zip(pieces, turned, strict=True)])
    boxes = boxes.reshape(-1, 2, 2)
    sizes = boxes[:, 1] - boxes[:, 0]  # (pieces, 2): width, height

    if sheet_width is None:
        widest = float(sizes[:, 0].max()) if len(sizes) else 0.0
        width = max(DEFAULT_SHEET_WIDTH, widest + 2 * gap)
    else:
        width = float(sheet_width)
    room = width - 2 * gap  # usable width inside the border
    slack = _FIT_SLACK * max(width, 1.0)

    for k, (w, h) in enumerate(sizes):
        if w <= room + slack:
            continue
        if h <= room + slack:  # long side along y: a quarter turn counter-clockwise
            angles[k] += math.pi / 2
            turned[k] = rotate(flats[k], angles[k])
            boxes[k] = _footprint(pieces[k], turned[k], seam_allowance)
            sizes[k] = boxes[k, 1] - boxes[k, 0]
            continue
        raise LayoutError(
            f"piece {pieces[k].id} is {w:.6g} x {h:.6g} units and does not fit on a sheet "
            f"{width:.6g} wide (with a gap of {gap:g} at each border) in either orientation"
        )

    # first-fit decreasing height; heights equal up to rounding noise keep the input order
    unit = float(sizes.max()) if sizes.size else 1.0
    rounded = np.round(sizes[:, 1] / max(unit, 1e-300), 9)
    order = sorted(range(len(pieces)), key=lambda k: (-rounded[k], k))
    shelves: list[list[float]] = []  # [y of the shelf bottom, shelf height, next free x]
    origin = np.zeros((len(pieces), 2))
    for k in order:
        w, h = sizes[k]
        for shelf in shelves:
            if shelf[2] + w <= width - gap + slack:
                break
        else:
            y = shelves[-1][0] + shelves[-1][1] + gap if shelves else gap
            shelf = [y, h, gap]  # the first piece of a shelf is its tallest
            shelves.append(shelf)
        origin[k] = (shelf[2], shelf[0])
        shelf[2] += w + gap

    used = shelves[-1][0] + shelves[-1][1] + gap if shelves else 0.0
    if sheet_length is not None and used > sheet_length + _FIT_SLACK * max(sheet_length, 1.0):
        raise LayoutError(
            f"the {len(pieces)} pieces need a sheet {width:.6g} x {used:.6g} units, "
            f"longer than the sheet length {sheet_length:.6g}"
        )

    placed = []
    for k, piece in enumerate(pieces):
        shift = origin[k] - boxes[k, 0]
        placed.append(_moved(piece, angles[k], shift))
    return placed, np.array([width, used], dtype=float)


def _moved(piece: FlatPiece, angle: float, shift: np.ndarray) -> FlatPiece:
    """A copy of the piece turned by ``angle`` about the origin, then shifted by ``shift`` (2,).

    Match marks stored as flat segments in ``edges["notches"]`` (m, 2, 2) move with the piece.
    """
    flat = rotate(np.asarray(piece.flat, dtype=float).reshape(-1, 2), angle) + shift
    edges = piece.edges
    if isinstance(edges, dict) and edges.get("notches") is not None:
        notches = np.asarray(edges["notches"], dtype=float).reshape(-1, 2)
        edges = {**edges, "notches": (rotate(notches, angle) + shift).reshape(-1, 2, 2)}
    return dataclasses.replace(piece, flat=flat, edges=edges)
