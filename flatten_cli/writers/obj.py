"""NAME.stripes.obj: the approximating stripes in 3D with their flat image as ``vt``.

Layout: every ``v`` first (Pattern.points_3d, shared between pieces along common seams), then
per piece ``g <id>``, its ``vt`` lines (flat sheet coordinates, same units and position as the
DXF) and its triangles ``f v/vt v/vt v/vt`` (1-based). A piece's triangles share its ``vt``
indices, so each group is one connected triangulation whose boundary is the outline.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from ..model import Pattern
from ..options import Options
from .atomic import atomic_write_text

__all__ = ["write_obj", "format_rows"]

# 15 significant digits survive a decimal round trip and keep edge lengths to ~1e-15
_REAL = "%.15g"


def format_rows(template: str, values: np.ndarray) -> str:
    """Format every row of ``values`` (n, m) with ``template`` (one line, m fields) in one go.

    One %-operation over the whole array runs in C, not a Python loop per vertex.
    """
    values = np.asarray(values)
    if values.size == 0:
        return ""
    flat = values.reshape(len(values), -1)
    return (template * len(flat)) % tuple(flat.ravel().tolist())


def write_obj(pattern: Pattern, path: Path, options: Options | None = None) -> None:
    """Write the stripes of ``pattern`` as a Wavefront OBJ with one group per piece."""
    points = np.asarray(pattern.points_3d, dtype=float).reshape(-1, 3)
    out = io.StringIO()
    units = options.length_units.value if options is not None else "input units"
    out.write(f"# {pattern.name}: {len(pattern.pieces)} stripes, v = 3D, vt = flat sheet ({units})\n")
    out.write(format_rows(f"v {_REAL} {_REAL} {_REAL}\n", points))
    vt_base = 0
    for piece in pattern.pieces:
        flat = np.asarray(piece.flat, dtype=float).reshape(-1, 2)
        tri = np.asarray(piece.triangles, dtype=np.int64).reshape(-1, 3)
        v_idx = np.asarray(piece.vertex_ids, dtype=np.int64)[tri] + 1  # (t, 3) into points_3d
        vt_idx = tri + vt_base + 1  # (t, 3) into this piece's vt block
        corners = np.stack([v_idx, vt_idx], axis=-1).reshape(-1, 6)  # v/vt interleaved
        out.write(f"g {piece.id}\n")
        out.write(format_rows(f"vt {_REAL} {_REAL}\n", flat))
        out.write(format_rows("f %d/%d %d/%d %d/%d\n", corners))
        vt_base += len(flat)
    atomic_write_text(path, out.getvalue())
