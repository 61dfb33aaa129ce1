"""Placing flat pieces on the material: rigid turns and shelf (row) packing.

Pieces are only ever rotated and translated, never mirrored: leather, fabric and sail cloth
have a right side, and a mirrored piece would be cut from the wrong face.
"""

from __future__ import annotations

import dataclasses
import math
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import shapely
from shapely.geometry.polygon import orient

from .errors import LayoutError, OptionsError
from .model import FlatPiece, Label
from .options import UNIT_MM, Layout, NestSettings, Options, Units

__all__ = [
    "DEFAULT_SHEET_WIDTH", "MITRE_LIMIT", "layout_rows", "layout_nest", "layout_pieces", "upright_rotation",
    "rotate", "offset_outline", "valid_polygon",
]

DEFAULT_SHEET_WIDTH = 1000.0  # input units, when no --sheet-width is given
MITRE_LIMIT = 4.0  # sharp corners of a cut line are clipped beyond 4 x the seam allowance
_FIT_SLACK = 1e-9  # relative: a piece exactly as wide as the sheet still fits
WIDE_PIECE = 0.9  # nesting: a piece wider than this share of the roll at its narrowest keeps that turn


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
    return _bounding_rectangle(outline)[0]


def _bounding_rectangle(points: np.ndarray) -> tuple[float, float]:
    """The minimum-area bounding rectangle of points (n, 2): the smallest turn (radians, in
    (-pi/2, pi/2]) that lays its long side along x, and its short side."""
    # the hull of the points is the hull of the polygon, and a MultiPoint needs no valid ring
    rect = shapely.minimum_rotated_rectangle(shapely.MultiPoint(points))
    if isinstance(rect, shapely.Polygon):
        corners = np.asarray(rect.exterior.coords)[:3]
        sides = np.diff(corners, axis=0)  # (2, 2): two adjacent sides
        lengths = np.hypot(sides[:, 0], sides[:, 1])
        long_side, short = sides[np.argmax(lengths)], float(lengths.min())
    elif isinstance(rect, shapely.LineString):  # collinear points: the line itself
        coords = np.asarray(rect.coords)
        long_side, short = coords[-1] - coords[0], 0.0
    else:  # a single point: nothing to turn
        return 0.0, 0.0
    angle = -math.atan2(long_side[1], long_side[0])
    # a side and its reverse give the same rectangle: keep the smaller turn
    if angle <= -math.pi / 2:
        angle += math.pi
    elif angle > math.pi / 2:
        angle -= math.pi
    return angle, short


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
    _check_numbers(gap, sheet_width, sheet_length, seam_allowance)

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


def _check_numbers(gap: float, sheet_width: float | None, sheet_length: float | None, seam_allowance: float) -> None:
    if not (math.isfinite(gap) and gap >= 0):
        raise OptionsError(f"the gap between pieces must be a number >= 0, got {gap}")
    for name, value in (("sheet width", sheet_width), ("sheet length", sheet_length)):
        if value is not None and not (math.isfinite(value) and value > 0):
            raise OptionsError(f"the {name} must be a number > 0, got {value}")
    if not (math.isfinite(seam_allowance) and seam_allowance >= 0):
        raise OptionsError(f"the seam allowance must be a number >= 0, got {seam_allowance}")


def _cut_loop(piece: FlatPiece, allowance: float) -> np.ndarray:
    """The piece's cut line (m, 2) in its own frame: the stored one, else the outline offset."""
    cut = piece.edges.get("cut") if isinstance(piece.edges, dict) else None
    if cut is not None and len(cut) >= 3:
        return np.asarray(cut, dtype=float)
    flat = np.asarray(piece.flat, dtype=float).reshape(-1, 2)
    outline = flat[np.asarray(piece.outline, dtype=int)] if len(piece.outline) else flat
    return offset_outline(outline, allowance)


def layout_nest(
    pieces: list[FlatPiece],
    gap: float,
    sheet_width: float | None,
    sheet_length: float | None,
    seam_allowance: float = 0.0,
    grain: bool = False,
    settings: NestSettings | None = None,
    units: Units = Units.mm,
) -> tuple[list[FlatPiece], np.ndarray]:
    """Nest the pieces on a roll ``sheet_width`` wide with spyrrow (sparrow strip packing).

    The cut lines are packed, ``gap`` apart from each other and from the sheet border, so that the
    used length of the roll is as short as the search finds. Pieces turn freely; with ``grain``
    each piece keeps its ``edges["grain_angle"]`` along the roll (y), either way round. Fixed
    seeds and an evaluation budget (``settings``) make the result the same on every run.
    Returns the moved pieces (input order) and the sheet (width, used length) as (2,) float.

    Raises LayoutError when a piece is wider than the sheet in every allowed orientation, or the
    pieces need more than ``sheet_length``; OptionsError when spyrrow is not installed.
    """
    _check_numbers(gap, sheet_width, sheet_length, seam_allowance)
    settings = settings or NestSettings()
    try:
        import spyrrow
    except ImportError:
        raise OptionsError(
            "nesting (--layout nest, flatten nest) needs the spyrrow package: pip install 'flatten_cli[nest]'"
        ) from None
    if not pieces:
        return [], np.array([float(sheet_width or DEFAULT_SHEET_WIDTH), 0.0])

    # Each piece enters the solver turned by ``pre`` (its grain along the solver's x = the roll).
    loops = [_cut_loop(p, seam_allowance) for p in pieces]
    pre = np.zeros(len(pieces))
    if grain:
        for k, piece in enumerate(pieces):
            angle = piece.edges.get("grain_angle") if isinstance(piece.edges, dict) else None
            pre[k] = -float(angle) if angle is not None else 0.0
    shapes = [rotate(loop, a) for loop, a in zip(loops, pre, strict=True)]
    # how wide each piece is across the roll at its narrowest allowed orientation
    if grain:
        across = np.array([np.ptp(shape[:, 1]) for shape in shapes])
        upright = pre
    else:
        rectangles = np.array([_bounding_rectangle(shape) for shape in shapes])
        upright, across = rectangles[:, 0], rectangles[:, 1]
    width = float(sheet_width) if sheet_width is not None else max(DEFAULT_SHEET_WIDTH, float(across.max()) + 2 * gap)
    room = width - 2 * gap
    slack = _FIT_SLACK * max(width, 1.0)
    for bad in np.flatnonzero(across > room + slack):
        raise LayoutError(
            f"piece {pieces[bad].id} is {across[bad]:.6g} units across at its narrowest"
            + (" with the grain along the roll" if grain else "")
            + f" and does not fit on a sheet {width:.6g} wide (with a gap of {gap:g} at each border)"
        )

    # The solver sees each cut line grown by half the gap (two grown shapes that only touch leave the gap
    # between the cut lines) and simplified: fewer edges make each evaluation several times cheaper. It is
    # grown by the simplification too, so the simplified boundary still keeps half the gap everywhere.
    simplify = max(settings.simplify_mm / UNIT_MM[Units(units)], 0.0)
    # grown shapes keep half the gap from the border themselves: the strip is narrower by the other half
    strip = max(room + gap, 1e-9)
    # A piece nearly as wide as the roll fits at few angles, which the solver's sampled turns miss: it
    # enters turned to its narrowest (along the roll) and may only turn half way round; with its exact
    # outline where the simplified one would not fit.
    tight = ~np.full(len(pieces), grain) & (across > WIDE_PIECE * room)
    for k in map(int, np.flatnonzero(tight)):
        pre[k] = upright[k]
        shapes[k] = rotate(loops[k], pre[k])
    items = []
    for k, (piece, shape) in enumerate(zip(pieces, shapes, strict=True)):
        grown = _grown(valid_polygon(shape), gap / 2, simplify)
        if (grain or tight[k]) and np.ptp(np.asarray(grown.exterior.coords)[:, 1]) > strip:
            grown = _grown(valid_polygon(shape), gap / 2, 0.0)
        ring = np.asarray(orient(grown, 1.0).exterior.coords)[:-1]
        items.append(spyrrow.Item(piece.id, [(float(x), float(y)) for x, y in ring.tolist()], demand=1,
                                  allowed_orientations=[0.0, 180.0] if grain or tight[k] else None))
    instance = spyrrow.StripPackingInstance("pattern", strip_height=strip, items=items)

    exploring = max(1, round(settings.exploration_share * settings.time_limit_s))
    budget = settings.budget(len(pieces))

    def config(seed: int):
        # the budget splits between the phases as their times do
        return spyrrow.StripPackingConfig(
            seed=seed, max_evaluations=budget, total_computation_time=None, exploration_time=exploring,
            compression_time=max(1, settings.time_limit_s - exploring), num_workers=settings.workers,
        )

    # Seeded searches, each reproducible on its own (so the result does not depend on how many run at
    # once), each with a fixed number of threads: two threads on one search packed tighter than two
    # searches of one thread side by side. Then the best few may be shortened further.
    def shortened(seed: int, start):
        try:
            return instance.solve(config(seed), initial_solution=start)
        except ValueError:  # spyrrow re-checks the start on its own simplified shapes and may refuse a feasible one
            return start

    seeds = [settings.seed + k for k in range(max(1, settings.starts))]
    with ThreadPoolExecutor(max(1, min(settings.parallel, len(seeds)))) as pool:
        try:
            found = list(pool.map(lambda seed: instance.solve(config(seed)), seeds))
            for round_ in range(settings.refine if len(found) > 1 else 0):
                best = sorted(found, key=lambda s: s.width)[:max(1, settings.refined)]
                restarts = [(settings.seed + 100 * (round_ + 1) + k, b) for k, b in enumerate(best)]
                found = best + list(pool.map(lambda sb: shortened(*sb), restarts))
        except RuntimeError as exc:  # spyrrow's own refusal, e.g. a piece it cannot place at all
            raise LayoutError(f"the nesting found no layout ({exc}): a piece about as wide as the sheet leaves "
                              "the solver no room; a slightly wider --sheet-width or a smaller --gap helps") from None
    solution = min(found, key=lambda s: s.width)
    placed_by_id = {item.id: item for item in solution.placed_items}
    length = float(solution.width) + gap
    if sheet_length is not None and length > sheet_length + _FIT_SLACK * max(sheet_length, 1.0):
        raise LayoutError(
            f"the {len(pieces)} pieces need a sheet {width:.6g} x {length:.6g} units, "
            f"longer than the sheet length {sheet_length:.6g}"
        )
    # The solver's strip runs along its x with the fixed height across; on our sheet the roll runs
    # along y. A quarter turn (x, y) -> (-y, x), never a mirror, then the border gap.
    corner = np.array([gap / 2 + strip, gap / 2])
    placed = []
    for k, piece in enumerate(pieces):
        item = placed_by_id[piece.id]
        turn = math.radians(float(item.rotation))
        shift = rotate(np.asarray(item.translation, dtype=float)[None], math.pi / 2)[0] + corner
        placed.append(_moved(piece, pre[k] + turn + math.pi / 2, shift))
    return placed, np.array([width, length], dtype=float)


def _grown(polygon: shapely.Polygon, by: float, simplify: float) -> shapely.Polygon:
    """The polygon grown by ``by + simplify`` (mitred) and simplified by ``simplify``: it still holds
    every point within ``by`` of the polygon, with far fewer edges."""
    if by + simplify <= 0:
        return polygon
    grown = polygon.buffer(by + simplify, join_style="mitre", mitre_limit=2.0)
    if isinstance(grown, shapely.MultiPolygon):
        grown = max(grown.geoms, key=lambda g: g.area)
    grown = shapely.Polygon(grown.exterior)
    return grown.simplify(simplify) if simplify > 0 else grown


def layout_pieces(pieces: list[FlatPiece], options: Options) -> tuple[list[FlatPiece], np.ndarray]:
    """Place the pieces as ``options.layout`` says (rows or nest)."""
    if Layout(options.layout) is Layout.nest:
        return layout_nest(pieces, options.gap, options.sheet_width, options.sheet_length,
                           seam_allowance=options.seam_allowance, grain=options.grain is not None,
                           settings=options.nest, units=options.length_units)
    return layout_rows(pieces, options.gap, options.sheet_width, options.sheet_length,
                       seam_allowance=options.seam_allowance)


def _moved(piece: FlatPiece, angle: float, shift: np.ndarray) -> FlatPiece:
    """A copy of the piece turned by ``angle`` about the origin, then shifted by ``shift`` (2,).

    What the pattern stage stored in ``edges`` moves with the piece: the cut line "cut" (m, 2),
    the segments "notches" and "grain" (q, 2, 2), the "labels" and the "grain_angle".
    """
    flat = rotate(np.asarray(piece.flat, dtype=float).reshape(-1, 2), angle) + shift
    edges = dict(piece.edges) if isinstance(piece.edges, dict) else {}
    for key in ("notches", "grain"):
        if edges.get(key) is not None:
            segments = np.asarray(edges[key], dtype=float).reshape(-1, 2)
            edges[key] = (rotate(segments, angle) + shift).reshape(-1, 2, 2)
    if edges.get("cut") is not None:
        edges["cut"] = rotate(np.asarray(edges["cut"], dtype=float).reshape(-1, 2), angle) + shift
    if edges.get("labels"):
        edges["labels"] = [_moved_label(label, angle, shift) for label in edges["labels"]]
    if edges.get("grain_angle") is not None:
        edges["grain_angle"] = float(edges["grain_angle"]) + angle
    return dataclasses.replace(piece, flat=flat, edges=edges)


def _moved_label(label: Label, angle: float, shift: np.ndarray) -> Label:
    at = rotate(np.asarray(label.at, dtype=float)[None], angle)[0] + shift
    return dataclasses.replace(label, at=(float(at[0]), float(at[1])), angle=label.angle + angle)
