"""NAME.svg: the pattern for laser and plotter software, sized so 1 user unit = 1 input unit.

``width``/``height`` carry the physical size in mm and the ``viewBox`` the sheet in input
units, so no 96-dpi pixel guess can rescale the parts. y is flipped (y_svg = height - y) so
the picture looks like the DXF with y up; the pieces themselves are not mirrored.
Colours follow the laser convention: red cut lines, blue secondary lines, black text.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import svgwrite

from ..model import Pattern
from ..options import UNIT_MM, Options
from .atomic import atomic_write_text
from .drawing import cut_points, label_anchor, notch_segments, outline_points, ruling_segments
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
        group.add(dwg.path(d=_loop_path(to_svg(outline)), stroke=CUT_COLOUR, class_="outline", **line))
        if options.seam_allowance > 0:
            cut = cut_points(outline, options.seam_allowance)
            group.add(dwg.path(d=_loop_path(to_svg(cut)), stroke=CUT_COLOUR, class_="cut", **line))
        for kind, segments in (("rulings", ruling_segments(piece)), ("notches", notch_segments(piece))):
            if len(segments):
                d = _segments_path(to_svg(segments.reshape(-1, 2)).reshape(-1, 2, 2))
                group.add(dwg.path(d=d, stroke=LINE_COLOUR, class_=kind, **line))
        centre, size = label_anchor(outline, units)
        x, y = to_svg(centre[None, :])[0]
        group.add(
            dwg.text(
                piece.id,
                insert=(f"{x:.10g}", f"{y:.10g}"),
                fill=TEXT_COLOUR,
                font_size=f"{size:.6g}",
                font_family="sans-serif",
                text_anchor="middle",
                dominant_baseline="central",
                class_="label",
            )
        )
        dwg.add(group)
    return dwg


def write_svg(pattern: Pattern, path: Path, options: Options | None = None) -> None:
    """Write the pattern's pieces to an SVG file sized in mm."""
    dwg = build_svg(pattern, options if options is not None else Options())
    atomic_write_text(path, '<?xml version="1.0" encoding="utf-8" ?>\n' + dwg.tostring() + "\n")
