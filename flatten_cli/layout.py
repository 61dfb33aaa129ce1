"""Placing flat pieces on the material: rigid turns and shelf (row) packing.

Pieces are only ever rotated and translated, never mirrored: leather, fabric and sail cloth
have a right side, and a mirrored piece would be cut from the wrong face.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import shapely

from .errors import LayoutError, OptionsError
from .model import FlatPiece

__all__ = ["DEFAULT_SHEET_WIDTH", "layout_rows", "upright_rotation", "rotate"]

DEFAULT_SHEET_WIDTH = 1000.0  # input units, when no --sheet-width is given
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


def _extent(points: np.ndarray) -> np.ndarray:
    """Width and height of the axis-aligned box of points (n, 2); returns (2,) float."""
    return points.max(axis=0) - points.min(axis=0)


def layout_rows(
    pieces: list[FlatPiece],
    gap: float,
    sheet_width: float | None,
    sheet_length: float | None,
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

    flats = [np.asarray(piece.flat, dtype=float).reshape(-1, 2) for piece in pieces]
    angles = np.zeros(len(pieces))
    for k, (piece, flat) in enumerate(zip(pieces, flats, strict=True)):
        if len(flat):
            outline = flat[np.asarray(piece.outline, dtype=int)] if len(piece.outline) else flat
            angles[k] = upright_rotation(outline)
    turned = [rotate(flat, angle) for flat, angle in zip(flats, angles, strict=True)]
    sizes = np.array([_extent(f) if len(f) else (0.0, 0.0) for f in turned]).reshape(-1, 2)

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
            sizes[k] = (h, w)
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
        shift = origin[k] - turned[k].min(axis=0) if len(turned[k]) else origin[k]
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
