"""NAME.svg: the pattern for laser and plotter software, sized so 1 user unit = 1 input unit.

``width``/``height`` carry the physical size in mm and the ``viewBox`` the sheet in input
units, so no 96-dpi pixel guess can rescale the parts. y is flipped (y_svg = height - y) so
the picture looks like the DXF with y up; the pieces themselves are not mirrored.
Colours follow the laser convention: red for what is cut (the cut line), blue for score and
marking lines (the stitch outline when there is a seam allowance, rulings, notches, the grain
line), black for text. Without an allowance the outline is the cut line, drawn once, in red.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import svgwrite

from ..model import Pattern
from ..options import UNIT_MM, Options
from .atomic import atomic_write_text
from .drawing import cut_points, grain_segments, notch_segments, outline_points, piece_labels, ruling_segments
from .obj import format_rows

__all__ = ["HAIRLINE_MM", "CUT_COLOUR", "LINE_COLOUR", "TEXT_COLOUR", "write_svg", "build_svg"]

HAIRLINE_MM = 0.01  # laser drivers treat strokes this thin as vector cuts, not engraving
CUT_COLOUR = "#ff0000"
LINE_COLOUR = "#0000ff"
TEXT_COLOUR = "#000000"
_REAL = "%.10g"


def _loop_path(points: np.ndarray) -> str:
    """Path data of a closed loop through points (k, 2), already in SVG coordinates."""
    return "M" + format_rows(f" {_REAL},{_REAL}", points) + " Z"


def _segments_path(segments: np.ndarray) -> str:
    """Path data of separate segments (m, 2, 2), already in SVG coordinates."""
    return format_rows(f"M{_REAL},{_REAL} L{_REAL},{_REAL} ", segments.reshape(-1, 4)).strip()


def build_svg(pattern: Pattern, options: Options) -> svgwrite.Drawing:
    """The SVG drawing of a pattern (not yet written)."""
    units = options.length_units
    mm_per_unit = UNIT_MM[units]
    width, height = (float(x) for x in np.asarray(pattern.sheet, dtype=float).reshape(2))
    stroke = HAIRLINE_MM / mm_per_unit  # in user units = input units
    flip = np.array([1.0, -1.0])
    lift = np.array([0.0, height])

    def to_svg(points: np.ndarray) -> np.ndarray:
        return np.asarray(points, dtype=float) * flip + lift  # y up, as in the DXF

    dwg = svgwrite.Drawing(
        size=(f"{width * mm_per_unit:.10g}mm", f"{height * mm_per_unit:.10g}mm"),
        viewBox=f"0 0 {width:.10g} {height:.10g}",
        profile="full",
        debug=False,
    )
    dwg.set_desc(desc=f"{pattern.name}: {len(pattern.pieces)} pieces, 1 user unit = 1 {units.value}")
    line = {"fill": "none", "stroke_width": f"{stroke:.6g}", "stroke_linejoin": "round"}
    for piece in pattern.pieces:
        group = dwg.g(id=piece.id)
        outline = outline_points(piece)
        if options.seam_allowance > 0:
            cut = cut_points(piece, options.seam_allowance)
            group.add(dwg.path(d=_loop_path(to_svg(cut)), stroke=CUT_COLOUR, class_="cut", **line))
            group.add(dwg.path(d=_loop_path(to_svg(outline)), stroke=LINE_COLOUR, class_="outline", **line))
        else:  # the outline is the cut line: one path, not two on top of each other
            group.add(dwg.path(d=_loop_path(to_svg(outline)), stroke=CUT_COLOUR, class_="outline", **line))
        marks = (("rulings", ruling_segments(piece)), ("notches", notch_segments(piece)),
                 ("grain", grain_segments(piece)))
        for kind, segments in marks:
            if len(segments):
                d = _segments_path(to_svg(segments.reshape(-1, 2)).reshape(-1, 2, 2))
                group.add(dwg.path(d=d, stroke=LINE_COLOUR, class_=kind, **line))
        for label in piece_labels(piece, units):
            x, y = to_svg(np.asarray(label.at, dtype=float)[None, :])[0]
            text = dwg.text(
                label.text,
                insert=(f"{x:.10g}", f"{y:.10g}"),
                fill=TEXT_COLOUR,
                font_size=f"{label.height:.6g}",
                font_family="sans-serif",
                text_anchor="middle",
                dominant_baseline="central",
                class_=f"label {label.kind}",
            )
            degrees = math.degrees(label.angle) % 360.0
            if abs(degrees) > 1e-9 and abs(degrees - 360.0) > 1e-9:
                # y is flipped, so a counter-clockwise turn on the sheet is clockwise here
                text["transform"] = f"rotate({-degrees:.6g} {x:.10g} {y:.10g})"
            group.add(text)
        dwg.add(group)
    return dwg


def write_svg(pattern: Pattern, path: Path, options: Options | None = None) -> None:
    """Write the pattern's pieces to an SVG file sized in mm."""
    dwg = build_svg(pattern, options if options is not None else Options())
    atomic_write_text(path, '<?xml version="1.0" encoding="utf-8" ?>\n' + dwg.tostring() + "\n")
