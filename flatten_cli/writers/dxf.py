"""NAME.dxf: the flat pattern at true scale, one closed polyline per piece.

Layers: OUTLINE (the exact unrolled boundary), CUT (outline plus seam allowance), RULINGS (bend
lines), NOTCHES (match marks), LABELS (piece names). Units go into $INSUNITS/$MEASUREMENT, and
the header's dates and GUIDs are fixed so the same pattern always gives the same file.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import ezdxf
import numpy as np
from ezdxf.document import Drawing
from ezdxf.enums import TextEntityAlignment
from ezdxf.layouts import Modelspace

from ..errors import OptionsError
from ..model import Pattern
from ..options import UNIT_INSUNITS, Options, Units
from .atomic import atomic_output
from .drawing import cut_points, label_anchor, notch_segments, outline_points, ruling_segments

__all__ = ["LAYERS", "DXF_FLAVORS", "write_dxf", "build_dxf"]

# layer -> ACI colour; distinct so each kind of line can be told apart on screen
LAYERS = {"OUTLINE": 7, "CUT": 1, "RULINGS": 5, "NOTCHES": 3, "LABELS": 6}
DXF_FLAVORS = {"r2010": "R2010", "r12": "R12"}


@contextmanager
def _fixed_metadata() -> Iterator[None]:
    # ezdxf stamps "now" and random GUIDs into the header unless this switch is on
    before = ezdxf.options.write_fixed_meta_data_for_testing
    ezdxf.options.write_fixed_meta_data_for_testing = True
    try:
        yield
    finally:
        ezdxf.options.write_fixed_meta_data_for_testing = before


def _closed_polyline(msp: Modelspace, points: np.ndarray, layer: str) -> None:
    """A closed polyline through points (k, 2); R12 has no LWPOLYLINE, so POLYLINE there."""
    coords = [tuple(p) for p in np.asarray(points, dtype=float).tolist()]
    if msp.doc is not None and msp.doc.dxfversion <= ezdxf.const.DXF12:
        msp.add_polyline2d(coords, close=True, dxfattribs={"layer": layer})
    else:
        msp.add_lwpolyline(coords, format="xy", close=True, dxfattribs={"layer": layer})


def _lines(msp: Modelspace, segments: np.ndarray, layer: str) -> None:
    """One LINE per segment of segments (m, 2, 2)."""
    for start, end in np.asarray(segments, dtype=float).tolist():
        msp.add_line(tuple(start), tuple(end), dxfattribs={"layer": layer})


def build_dxf(pattern: Pattern, options: Options) -> Drawing:
    """The DXF document of a pattern (not yet written)."""
    flavor = str(getattr(options, "dxf_flavor", "r2010")).lower()
    if flavor not in DXF_FLAVORS:
        raise OptionsError(
            f"DXF flavour {flavor!r} is not supported; expected one of {', '.join(DXF_FLAVORS)}"
        )
    units = options.length_units
    # R12 has no $INSUNITS (ezdxf warns and drops it); the report states the units
    doc = ezdxf.new(dxfversion=DXF_FLAVORS[flavor], units=UNIT_INSUNITS[units])
    doc.header["$MEASUREMENT"] = 0 if units is Units.inch else 1
    for name, colour in LAYERS.items():
        doc.layers.add(name, color=colour)

    msp = doc.modelspace()
    for piece in pattern.pieces:
        outline = outline_points(piece)
        _closed_polyline(msp, outline, "OUTLINE")
        _closed_polyline(msp, cut_points(outline, options.seam_allowance), "CUT")
        _lines(msp, ruling_segments(piece), "RULINGS")
        _lines(msp, notch_segments(piece), "NOTCHES")
        centre, height = label_anchor(outline, units)
        text = msp.add_text(piece.id, height=height, dxfattribs={"layer": "LABELS"})
        text.set_placement(tuple(centre.tolist()), align=TextEntityAlignment.MIDDLE_CENTER)
    if len(pattern.pieces):
        # the sheet is the extent a viewer should zoom to; ezdxf copies the layout's extents
        # into the header only when they are not (0, 0, 0), so set both
        width, length = np.asarray(pattern.sheet, dtype=float).reshape(2).tolist()
        msp.reset_extents((0.0, 0.0, 0.0), (width, length, 0.0))
        doc.header["$EXTMIN"] = (0.0, 0.0, 0.0)
        doc.header["$EXTMAX"] = (width, length, 0.0)
    return doc


def write_dxf(pattern: Pattern, path: Path, options: Options | None = None) -> None:
    """Write the pattern's pieces to a DXF file (R2010 unless options say otherwise)."""
    # ezdxf stamps its marker at creation and at saving: both need the fixed metadata
    with _fixed_metadata():
        doc = build_dxf(pattern, options if options is not None else Options())
        with atomic_output(path) as tmp:
            doc.saveas(tmp)
