"""NAME.dxf: the flat pattern at true scale, one closed polyline per piece.

Three flavours (``--dxf-flavor``):

- ``r2010`` (default): LWPOLYLINE on named layers OUTLINE (the exact unrolled boundary, the
  stitch line), CUT (outline plus seam allowance), RULINGS (bend lines), NOTCHES (match marks),
  GRAIN (grain / reference line) and LABELS (piece id, input name, neighbours' ids).
- ``r12``: the same layers as R12 POLYLINE entities, for laser and CNC software (no splines, no
  LWPOLYLINE). R12 has no ``$INSUNITS``: the report states the units.
- ``astm``: ASTM D6673 / AAMA style for garment and leather software: R12, numbered layers
  (1 boundary = cut line, 4 notches, 7 grain line, 8 internal lines = rulings, 14 sew line =
  outline, 15 annotation), one BLOCK per piece inserted once, the piece name as text, 7-bit ASCII.

The header's dates and GUIDs are fixed and handles are given out in drawing order, so the same
pattern always gives the same bytes.
"""

from __future__ import annotations

import io
import math
import threading
from collections import OrderedDict
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import ezdxf
import numpy as np
from ezdxf.document import Drawing
from ezdxf.enums import TextEntityAlignment
from ezdxf.layouts import BaseLayout

from ..errors import OptionsError
from ..model import FlatPiece, Label, Pattern
from ..options import UNIT_INSUNITS, UNIT_MM, DxfFlavor, Options, Units
from .atomic import atomic_output
from .drawing import cut_points, grain_segments, notch_segments, outline_points, piece_labels, ruling_segments

__all__ = ["LAYERS", "ASTM_LAYERS", "DXF_FLAVORS", "write_dxf", "dxf_text"]

# layer -> ACI colour; distinct so each kind of line can be told apart on screen
LAYERS = {"OUTLINE": 7, "CUT": 1, "RULINGS": 5, "NOTCHES": 3, "LABELS": 6, "GRAIN": 4}
# what each kind of line is called in the ASTM D6673 / AAMA numbering
ASTM_LAYERS = {"CUT": "1", "NOTCHES": "4", "GRAIN": "7", "RULINGS": "8", "OUTLINE": "14", "LABELS": "15"}
DXF_FLAVORS = {"r2010": "R2010", "r12": "R12", "astm": "R12"}


# The switch below is process-wide; threads (a Dask worker with several threads) take turns.
_METADATA_LOCK = threading.Lock()


@contextmanager
def _fixed_metadata() -> Iterator[None]:
    # ezdxf stamps "now" and random GUIDs into the header unless this switch is on
    with _METADATA_LOCK:
        before = ezdxf.options.write_fixed_meta_data_for_testing
        ezdxf.options.write_fixed_meta_data_for_testing = True
        try:
            yield
        finally:
            ezdxf.options.write_fixed_meta_data_for_testing = before


def _ascii(text: str) -> str:
    return text.encode("ascii", "replace").decode("ascii")


class _Sink:
    """Draws the kinds of line of a piece into one layout, on the flavour's layer names."""

    def __init__(self, space: BaseLayout, r12: bool, layers: dict[str, str], ascii_only: bool):
        self.space, self.r12, self.layers, self.ascii_only = space, r12, layers, ascii_only

    def loop(self, points: np.ndarray, kind: str) -> None:
        """A closed polyline through points (k, 2); R12 has no LWPOLYLINE, so POLYLINE there."""
        coords = [(x, y) for x, y in np.asarray(points, dtype=float).tolist()]
        attribs = {"layer": self.layers[kind]}
        if self.r12:
            self.space.add_polyline2d(coords, close=True, dxfattribs=attribs)
        else:
            self.space.add_lwpolyline(coords, format="xy", close=True, dxfattribs=attribs)

    def lines(self, segments: np.ndarray, kind: str) -> None:
        """One LINE per segment of segments (m, 2, 2)."""
        for (x0, y0), (x1, y1) in np.asarray(segments, dtype=float).tolist():
            self.space.add_line((x0, y0), (x1, y1), dxfattribs={"layer": self.layers[kind]})

    def text(self, label: Label, kind: str = "LABELS") -> None:
        text = _ascii(label.text) if self.ascii_only else label.text
        attribs: dict[str, Any] = {"layer": self.layers[kind], "rotation": math.degrees(label.angle) % 360.0}
        entity = self.space.add_text(text, height=label.height, dxfattribs=attribs)
        entity.set_placement(label.at, align=TextEntityAlignment.MIDDLE_CENTER)


_LWPOLYLINE = "  0\nLWPOLYLINE\n  5\n%s\n330\n%s\n100\nAcDbEntity\n  8\n%s\n100\nAcDbPolyline\n 90\n%d\n 70\n1\n"
_VERTEX = " 10\n%r\n 20\n%r\n"
_LINE = ("  0\nLINE\n  5\n%s\n330\n%s\n100\nAcDbEntity\n  8\n%s\n100\nAcDbLine\n"
         " 10\n%r\n 20\n%r\n 30\n0.0\n 11\n%r\n 21\n%r\n 31\n0.0\n")


class _TextSink(_Sink):
    """The R2010 sink for the bulk geometry: LWPOLYLINE and LINE entities are formatted straight
    into DXF text, tag for tag what ezdxf writes for them, with handles from the document's own
    generator; texts still go through ezdxf. Building and exporting tens of thousands of vertices
    one ezdxf object at a time took most of a run's writing time."""

    def __init__(self, doc: Drawing, layers: dict[str, str]):
        super().__init__(doc.modelspace(), False, layers, ascii_only=False)
        self.handles = doc.entitydb.handles
        self.owner = doc.modelspace().layout_key
        self.chunks: list[str] = []

    def _next_handles(self, count: int) -> list[str]:
        start = int(str(self.handles), 16)
        self.handles.reset(f"{start + count:X}")
        return list(map("{:X}".format, range(start, start + count)))

    def loop(self, points: np.ndarray, kind: str) -> None:
        xy = np.asarray(points, dtype=float).reshape(-1, 2)
        (handle,) = self._next_handles(1)
        self.chunks.append(_LWPOLYLINE % (handle, self.owner, self.layers[kind], len(xy)))
        self.chunks.append((_VERTEX * len(xy)) % tuple(xy.ravel().tolist()))

    def lines(self, segments: np.ndarray, kind: str) -> None:
        ends = np.asarray(segments, dtype=float).reshape(-1, 4)
        if not len(ends):
            return
        rows = np.empty((len(ends), 7), dtype=object)
        rows[:, 0] = self._next_handles(len(ends))
        rows[:, 1] = self.owner
        rows[:, 2] = self.layers[kind]
        rows[:, 3:] = ends.tolist()
        self.chunks.append((_LINE * len(ends)) % tuple(rows.ravel().tolist()))

    def spliced(self, doc: Drawing) -> str:
        """The document's DXF text with this sink's entities at the end of the ENTITIES section."""
        stream = io.StringIO()
        doc.write(stream)
        text = stream.getvalue()
        end = text.index("  0\nENDSEC\n", text.index("  0\nSECTION\n  2\nENTITIES\n"))
        return "".join([text[:end], *self.chunks, text[end:]])


def _draw_piece(sink: _Sink, piece: FlatPiece, options: Options, units: Units) -> None:
    outline = outline_points(piece)
    sink.loop(cut_points(piece, options.seam_allowance), "CUT")
    sink.loop(outline, "OUTLINE")
    sink.lines(ruling_segments(piece), "RULINGS")
    sink.lines(notch_segments(piece), "NOTCHES")
    sink.lines(grain_segments(piece), "GRAIN")
    for label in piece_labels(piece, units):
        sink.text(label)


def _flavor(options: Options) -> DxfFlavor:
    value = getattr(options, "dxf_flavor", DxfFlavor.r2010)
    text = str(getattr(value, "value", value)).lower()
    try:
        return DxfFlavor(text)
    except ValueError:
        raise OptionsError(
            f"DXF flavour {text!r} is not supported; expected one of {', '.join(DXF_FLAVORS)}"
        ) from None


def dxf_text(pattern: Pattern, options: Options) -> tuple[str, str]:
    """The DXF file of a pattern: (text, encoding)."""
    flavor = _flavor(options)
    units = options.length_units
    # R12 has no $INSUNITS (ezdxf warns and drops it); the report states the units
    doc = ezdxf.new(dxfversion=DXF_FLAVORS[flavor.value], units=UNIT_INSUNITS[units])
    doc.header["$MEASUREMENT"] = 0 if units is Units.inch else 1
    astm = flavor is DxfFlavor.astm
    names = ASTM_LAYERS if astm else {kind: kind for kind in LAYERS}
    for kind, colour in LAYERS.items():
        doc.layers.add(names[kind], color=colour)

    msp = doc.modelspace()
    r12 = flavor is not DxfFlavor.r2010
    fast = None if r12 else _TextSink(doc, names)
    for piece in pattern.pieces:
        if astm:
            # one block per piece, in sheet coordinates, inserted once at the origin
            block = doc.blocks.new(name=_block_name(piece.id))
            sink = _Sink(block, r12, names, ascii_only=True)
            _draw_piece(sink, piece, options, units)
            # the piece information AAMA readers look for, small, on the boundary layer
            first = piece_labels(piece, units)[0]
            size = min(first.height, 1.0 / UNIT_MM[units])
            x, y = first.at
            texts = (f"Piece Name: {piece.id}", f"Style Name: {pattern.name}", "Quantity: 1")
            for k, text in enumerate(texts):
                block.add_text(_ascii(text), height=size, dxfattribs={"layer": names["CUT"]}).set_placement(
                    (x, y - first.height - 1.5 * size * (k + 1)), align=TextEntityAlignment.MIDDLE_CENTER)
            msp.add_blockref(block.name, (0.0, 0.0), dxfattribs={"layer": names["CUT"]})
        else:
            _draw_piece(fast if fast is not None else _Sink(msp, r12, names, ascii_only=False), piece, options, units)
    if len(pattern.pieces):
        # the sheet is the extent a viewer should zoom to; ezdxf copies the layout's extents
        # into the header only when they are not (0, 0, 0), so set both
        width, length = np.asarray(pattern.sheet, dtype=float).reshape(2).tolist()
        msp.reset_extents((0.0, 0.0, 0.0), (width, length, 0.0))
        doc.header["$EXTMIN"] = (0.0, 0.0, 0.0)
        doc.header["$EXTMAX"] = (width, length, 0.0)
    # ezdxf adds a CLASS per entity type in use in the order of a set, which changes with the
    # hash seed of each process: register them here, sorted, so the file does not
    doc.classes.add_required_classes(doc.dxfversion)
    doc.classes.classes = OrderedDict(sorted(doc.classes.classes.items()))
    if fast is not None:
        return fast.spliced(doc), doc.output_encoding
    stream = io.StringIO()
    doc.write(stream)
    return stream.getvalue(), doc.output_encoding


def _block_name(piece_id: str) -> str:
    """A block name R12 readers accept: letters, digits, _ and -; at most 31 characters."""
    name = "".join(c if c.isascii() and (c.isalnum() or c in "_-") else "_" for c in piece_id)
    return ("P_" + name)[:31]


def write_dxf(pattern: Pattern, path: Path, options: Options | None = None) -> None:
    """Write the pattern's pieces to a DXF file (R2010 unless options say otherwise)."""
    # ezdxf stamps its marker at creation and at saving: both need the fixed metadata
    with _fixed_metadata():
        text, encoding = dxf_text(pattern, options if options is not None else Options())
    with atomic_output(path) as tmp:
        # ezdxf's own replacement writes what the encoding lacks as \U+XXXX
        Path(tmp).write_text(text, encoding=encoding, errors="dxfreplace")
