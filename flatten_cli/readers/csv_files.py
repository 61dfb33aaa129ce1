"""CSV tables: grids as rows `i,j,x,y,z` (i = row along v, j = column along u, rows in any order),
and scanned cross-sections as rows `section,x,y,z` (points in order within a section).

The header decides the kind of table.
"""

from __future__ import annotations

import os
import re

import numpy as np

from ..errors import InputError
from .base import GridInput, SectionsInput, read_bytes, unicode_as_utf8, validate_grid

__all__ = ["read_csv", "GRID_HEADER", "SECTION_HEADER", "CURVE_HEADER"]

GRID_HEADER: tuple[str, ...] = ("i", "j", "x", "y", "z")
SECTION_HEADER: tuple[str, ...] = ("section", "x", "y", "z")
CURVE_HEADER: tuple[str, ...] = ("curve", "x", "y", "z")  # style lines (--cuts, cuts/curves.py), not a surface

# Indices above this are surely a mistake, and keep i * nu + j far from int64 overflow.
_MAX_INDEX = 2**31 - 1
_TRAILING_BLANKS = re.compile(r"[ \t]+$", re.MULTILINE)


def read_csv(path: str | os.PathLike[str]) -> GridInput | SectionsInput:
    """Read a CSV table; a grid for the header `i,j,x,y,z`.

    Every (i, j) of the rectangle 0 <= i < nv, 0 <= j < nu must be present exactly once.
    Errors name the line (1-based, the header included) and the column.
    """
    lines = _lines(path, unicode_as_utf8(path, read_bytes(path), "CSV"))
    # The header is the first non-empty line (only a few leading blank lines are ever looped over).
    h = next((k for k, line in enumerate(lines) if line), None)
    if h is None:
        raise InputError(path, "file holds only blank lines; expected the header i,j,x,y,z")
    columns = tuple(c.strip().lower() for c in lines[h].split(","))
    if columns == GRID_HEADER:
        return _read_grid_rows(path, lines, h + 1)
    if columns == SECTION_HEADER:
        return _read_section_rows(path, lines, h + 1)
    if columns == CURVE_HEADER:
        raise InputError(path, "holds style lines (header curve,x,y,z), not a surface: give it with --cuts")
    found = ",".join(c[:20] for c in columns[:8]) + (",..." if len(columns) > 8 else "")
    hint = " (no header line?)" if _all_numbers(columns) else ""
    raise InputError(path, f"line {h + 1}: expected the header i,j,x,y,z, found the columns {found}{hint} "
                           "(cross-sections take the header section,x,y,z)")


def _lines(path: str | os.PathLike[str], data: bytes) -> list[str]:
    """The file's lines, line k + 1 at index k, with trailing blanks removed (so blank lines are '')."""
    try:
        text = data.decode("utf-8-sig")  # -sig: drop the byte-order mark spreadsheets write
    except UnicodeDecodeError as exc:
        bad = data[exc.start]
        line = data.count(b"\n", 0, exc.start) + 1
        raise InputError(
            path, f"line {line}: not UTF-8 text (byte 0x{bad:02x} at offset {exc.start}); expected CSV"
        ) from None
    text = text.replace("\r\n", "\n").replace("\r", "\n")
    return _TRAILING_BLANKS.sub("", text).split("\n")


def _all_numbers(fields: tuple[str, ...]) -> bool:
    try:
        for f in fields:
            float(f)
    except ValueError:
        return False
    return True


def _parse(rows: list[str]) -> np.ndarray:
    """(n, k) float64 table; numpy skips the empty strings. Raises ValueError on any bad field."""
    return np.loadtxt(rows, delimiter=",", comments=None, dtype=np.float64, ndmin=2)


def _parses(rows: list[str]) -> bool:
    try:
        _parse(rows)
    except ValueError:
        return False
    return True


def _bad_line(path: str | os.PathLike[str], body: list[str], first: int, start: int,
              header: tuple[str, ...] = GRID_HEADER) -> InputError:
    """The error for the first line of `body` that numpy refused (slow path, only after a failure).

    body  : the lines after the header, '' for blank ones
    first : index in body of the first data line, known to have 5 fields
    start : line number of body[0]
    """
    # Bisect on the length of the prefix that still parses: a failing prefix stays failing.
    lo, hi = first, len(body)
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if _parses(body[:mid]):
            lo = mid
        else:
            hi = mid
    k = hi - 1
    line_no = start + k
    fields = body[k].split(",")
    if len(fields) != len(header):
        return InputError(
            path,
            f"line {line_no}: expected {len(header)} comma-separated fields {','.join(header)}, "
            f"got {len(fields)}",
        )
    for name, field in zip(header, fields, strict=True):
        if not field.strip():
            return InputError(path, f"line {line_no}, column {name}: empty field, expected a number")
        if not _parses([field]):
            shown = field.strip()
            shown = shown if len(shown) <= 40 else shown[:37] + "..."
            return InputError(path, f"line {line_no}, column {name}: {shown!r} is not a number")
    return InputError(path, f"line {line_no}: cannot be read as the numbers {','.join(header)}")


def _read_grid_rows(path: str | os.PathLike[str], lines: list[str], start: int) -> GridInput:
    """Assemble the (nv, nu, 3) grid from the data lines lines[start:]."""
    body = lines[start:]
    # Line number of each table row: numpy skips exactly the empty lines.
    lengths = np.fromiter(map(len, body), dtype=np.int64, count=len(body))
    data_at = np.flatnonzero(lengths > 0)
    if data_at.size == 0:
        raise InputError(path, "no data rows after the header i,j,x,y,z")
    line_of = data_at + start + 1  # 1-based line number of table row r
    first = int(data_at[0])
    n_fields = body[first].count(",") + 1
    if n_fields != len(GRID_HEADER):
        raise InputError(
            path,
            f"line {line_of[0]}: expected {len(GRID_HEADER)} comma-separated fields i,j,x,y,z, "
            f"got {n_fields}",
        )
    try:
        table = _parse(body)
    except ValueError:
        raise _bad_line(path, body, first, start + 1) from None
    if table.shape != (data_at.size, len(GRID_HEADER)):  # numpy skipped other lines than we did
        raise InputError(path, "cannot be read as a table of the numbers i,j,x,y,z")

    ij, xyz = table[:, :2], table[:, 2:]
    bad = ~np.isfinite(ij) | (ij != np.round(ij)) | (ij < 0) | (ij > _MAX_INDEX)
    if bad.any():
        r = int(np.flatnonzero(bad.any(axis=1))[0])
        raise InputError(
            path,
            f"line {line_of[r]}: i and j must be whole numbers from 0 to {_MAX_INDEX}, "
            f"got i = {ij[r, 0]:g}, j = {ij[r, 1]:g}",
        )
    bad = ~np.isfinite(xyz)
    if bad.any():
        r, c = (int(k) for k in np.argwhere(bad)[0])
        raise InputError(path, f"line {line_of[r]}, column {'xyz'[c]}: {xyz[r, c]} is not a finite number")

    i = ij[:, 0].astype(np.int64)
    j = ij[:, 1].astype(np.int64)
    if i.min() != 0 or j.min() != 0:
        raise InputError(
            path,
            f"grid indices must start at 0, but the smallest i is {i.min()} and the smallest j is {j.min()}",
        )
    nv, nu = int(i.max()) + 1, int(j.max()) + 1
    cell = i * nu + j
    order = np.argsort(cell, kind="stable")
    sorted_cell = cell[order]
    dup = np.flatnonzero(sorted_cell[1:] == sorted_cell[:-1])
    if dup.size:
        a, b = order[dup[0]], order[dup[0] + 1]  # stable sort: a comes first in the file
        raise InputError(
            path,
            f"duplicate cell (i, j) = ({i[a]}, {j[a]}) on lines {line_of[a]} and {line_of[b]}; "
            "every (i, j) must appear exactly once",
        )
    n_cells = nv * nu
    if sorted_cell.size != n_cells:
        # Gaps between consecutive present cells give the missing ones without a (nv, nu) mask.
        bounds = np.concatenate(([-1], sorted_cell, [n_cells]))
        gap_at = np.flatnonzero(np.diff(bounds) > 1)[:5]
        missing: list[str] = []
        for g in gap_at:
            for c in range(int(bounds[g]) + 1, min(int(bounds[g + 1]), int(bounds[g]) + 6)):
                missing.append(f"({c // nu}, {c % nu})")
        shown = ", ".join(missing[:5])
        count = n_cells - sorted_cell.size
        raise InputError(
            path,
            f"grid has holes: (i, j) missing {shown}{', ...' if count > 5 else ''} ({count} of the "
            f"{nv} x {nu} = {n_cells} cells); every (i, j) with 0 <= i <= {nv - 1}, 0 <= j <= {nu - 1} "
            "must be present",
        )
    points = np.empty((n_cells, 3), dtype=np.float64)
    points[cell] = xyz
    return validate_grid(path, points.reshape(nv, nu, 3))


def _read_table(path: str | os.PathLike[str], lines: list[str], start: int,
                header: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
    """(rows, k) float64 table of the data lines lines[start:] and the 1-based line of each row."""
    body = lines[start:]
    lengths = np.fromiter(map(len, body), dtype=np.int64, count=len(body))
    data_at = np.flatnonzero(lengths > 0)
    names = ",".join(header)
    if data_at.size == 0:
        raise InputError(path, f"no data rows after the header {names}")
    line_of = data_at + start + 1
    first = int(data_at[0])
    n_fields = body[first].count(",") + 1
    if n_fields != len(header):
        raise InputError(path, f"line {line_of[0]}: expected {len(header)} comma-separated fields {names}, "
                               f"got {n_fields}")
    try:
        table = _parse(body)
    except ValueError:
        raise _bad_line(path, body, first, start + 1, header) from None
    if table.shape != (data_at.size, len(header)):
        raise InputError(path, f"cannot be read as a table of the numbers {names}")
    bad = ~np.isfinite(table)
    if bad.any():
        r, c = (int(k) for k in np.argwhere(bad)[0])
        raise InputError(path, f"line {line_of[r]}, column {header[c]}: {table[r, c]} is not a finite number")
    return table, line_of


def _read_section_rows(path: str | os.PathLike[str], lines: list[str], start: int) -> SectionsInput:
    """Cross-sections from rows `section,x,y,z`: rows of one section in order along it; sections
    sorted by their `section` value (rows of one section need not be adjacent, but keep their order)."""
    table, line_of = _read_table(path, lines, start, SECTION_HEADER)
    label = table[:, 0]
    order = np.argsort(label, kind="stable")
    label_sorted = label[order]
    cut = np.flatnonzero(np.diff(label_sorted) != 0) + 1
    groups = np.split(order, cut)
    if len(groups) < 2:
        raise InputError(path, f"only one section (section = {label_sorted[0]:g}, {len(order)} points); "
                               "expected two or more cross-sections")
    sections: list[np.ndarray] = []
    closed: list[bool] = []
    for g in groups:
        pts = table[g, 1:]
        # repeated consecutive points carry nothing: drop them
        keep = np.concatenate([[True], np.any(np.diff(pts, axis=0) != 0, axis=1)])
        pts = pts[keep]
        if len(pts) < 3:
            raise InputError(path, f"section {label[g[0]]:g} (line {line_of[g[0]]}) has {len(pts)} distinct "
                                   "points; a section needs at least 3")
        steps = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        gap = float(np.linalg.norm(pts[-1] - pts[0]))
        size = float(np.linalg.norm(np.ptp(pts, axis=0)))
        is_closed = len(pts) >= 4 and gap <= max(1.5 * float(np.median(steps)), 1e-9 * size)
        if is_closed and gap <= 1e-9 * max(size, 1e-300):
            pts = pts[:-1]  # the repeated first point: the loop closes by itself
        if len(pts) < 3:
            raise InputError(path, f"section {label[g[0]]:g} (line {line_of[g[0]]}) has fewer than 3 points")
        sections.append(pts)
        closed.append(bool(is_closed))
    labels = label_sorted[np.concatenate([[0], cut])]
    allpts = np.vstack(sections)
    if np.all(allpts.min(axis=0) == allpts.max(axis=0)):
        raise InputError(path, f"all {len(allpts)} points are identical; not a surface")
    return SectionsInput(path=str(path), kind="sections", sections=tuple(sections), labels=labels,
                         closed=tuple(closed), units=None)
