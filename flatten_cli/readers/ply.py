"""Stanford PLY (`format ascii 1.0`, `binary_little_endian 1.0`, `binary_big_endian 1.0`) decoded
with NumPy, without VTK: a damaged PLY can only raise InputError, never crash the process.

Every count the header declares is checked against the bytes (or ascii values) really present
before anything is allocated. Records of an element are read as NumPy structured arrays; an
element with list properties is read in runs of records whose list lengths are equal (one run
for an all-triangle mesh), so no Python loop goes over vertices or faces. Where the lengths keep
changing (triangles and quads mixed face by face), a small C walk (_ply_records.c) finds where
every face starts, and the faces are gathered by their list lengths.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError
from .base import MeshInput, read_bytes, validate_mesh

try:  # compiled at install (pyproject.toml: ext-modules); optional
    from ._ply_records import walk as _walk_records
except ImportError:  # pragma: no cover - depends on the build
    _walk_records = None  # type: ignore[assignment]

__all__ = ["read_ply"]

_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1",
    "short": "i2", "int16": "i2", "ushort": "u2", "uint16": "u2",
    "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}  # fmt: skip
_FORMATS = {"ascii": "", "binary_little_endian": "<", "binary_big_endian": ">"}
_MAX_TOKEN = 64  # longest ascii value accepted (a double needs about 25 characters)
_FIRST_WINDOW = 256  # records compared at once when looking for the end of a run
_RUNS_BEFORE_WALK = 16  # runs of equal list lengths after which the faces left are walked in C



def _stretch(remaining: int, capacity: int, same: Callable[[int, int], np.ndarray]) -> int:
    """How many of the next records (at most `remaining`, of which `capacity` fit in what is left)
    have the same list lengths as the first; same(first, count) compares a window of records,
    and the windows double so a uniform element is read in a few vectorised steps."""
    n, window = 0, _FIRST_WINDOW
    while n < remaining:
        fit = min(remaining - n, capacity - n, window)
        if fit <= 0:
            break
        bad = np.flatnonzero(~same(n, fit))
        if bad.size:
            return n + int(bad[0])
        n += fit
        window *= 2
    return n

@dataclass(frozen=True)
class _Prop:
    name: str
    type: str  # numpy code of a scalar, or of the list items
    count_type: str | None = None  # numpy code of the list length; None for a scalar

    @property
    def is_list(self) -> bool:
        return self.count_type is not None


@dataclass
class _Element:
    name: str
    count: int
    props: list[_Prop]


@dataclass
class _Run:
    """Consecutive records with the same list lengths: values[j] is property j, (n,) for a
    scalar and (n, k) for a list of length k."""

    n: int
    values: list[np.ndarray]
    records: np.ndarray | None = None  # the record numbers, where the run is not consecutive


def read_ply(path: str | os.PathLike[str]) -> MeshInput:
    """Vertices (x, y, z of `element vertex`) and the polygons of `element face`
    (`vertex_indices` or `vertex_index`), fanned into triangles; other elements and properties
    are read past."""
    p = Path(path)
    data = read_bytes(p)
    fmt, elements, body_at = _header(p, data)
    if fmt:
        runs = _binary_body(p, data, body_at, elements, fmt)
    else:
        runs = _ascii_body(p, data[body_at:], elements)
    names = [e.name for e in elements]
    if "vertex" not in names:
        raise InputError(p, "PLY file without a vertex element; expected 'element vertex N'")
    vi = names.index("vertex")
    verts = _vertices(p, elements[vi], runs[vi])
    if "face" not in names:
        raise InputError(p, f"PLY file without a face element; {len(verts)} vertices alone are not a surface")
    fi = names.index("face")
    faces = _triangles(p, elements[fi], runs[fi], len(verts))
    return validate_mesh(p, verts, faces)


# ----------------------------------------------------------------------------- header


def _header(path: Path, data: bytes) -> tuple[str, list[_Element], int]:
    """(byte order "<" / ">" or "" for ascii, elements, offset of the body)."""
    if not (data.startswith(b"ply\n") or data.startswith(b"ply\r\n")):
        raise InputError(path, "not a PLY file (it does not start with a 'ply' line)")
    at = data.find(b"\nend_header")
    if at < 0:
        raise InputError(path, "PLY header without 'end_header' (truncated?)")
    stop = data.find(b"\n", at + 1)
    if stop < 0 or data[at + len(b"\nend_header") : stop].strip():
        raise InputError(path, "PLY 'end_header' must be a line of its own followed by a newline")
    # keywords are ASCII; comments may be in any 8-bit encoding
    lines = data[:at].decode("latin-1").splitlines()
    fmt: str | None = None
    elements: list[_Element] = []
    for number, line in enumerate(lines[1:], start=2):
        w = line.split()
        shown = line.strip()[:60]
        if not w or w[0] in ("comment", "obj_info"):
            continue
        if w[0] == "format":
            if fmt is not None or elements or len(w) != 3 or w[1] not in _FORMATS or w[2] not in ("1.0", "1"):
                raise InputError(path, f"PLY header line {number} {shown!r}: expected 'format ascii 1.0', "
                                       "'format binary_little_endian 1.0' or 'format binary_big_endian 1.0' "
                                       "once, before the elements")
            fmt = _FORMATS[w[1]]
        elif w[0] == "element":
            if len(w) != 3 or not w[2].isdigit() or not w[2].isascii():
                raise InputError(path, f"PLY header line {number} {shown!r}: expected 'element NAME COUNT'")
            elements.append(_Element(w[1], int(w[2]), []))
        elif w[0] == "property":
            if not elements:
                raise InputError(path, f"PLY header line {number}: a property before any element")
            if len(w) == 3 and w[1] in _TYPES:
                elements[-1].props.append(_Prop(w[2], _TYPES[w[1]]))
            elif len(w) == 5 and w[1] == "list" and w[2] in _TYPES and w[3] in _TYPES:
                if _TYPES[w[2]][0] not in "iu":
                    raise InputError(path, f"PLY header line {number} {shown!r}: a list length must have "
                                           "an integer type")
                elements[-1].props.append(_Prop(w[4], _TYPES[w[3]], _TYPES[w[2]]))
            else:
                raise InputError(path, f"PLY header line {number} {shown!r}: expected 'property TYPE NAME' or "
                                       "'property list COUNT_TYPE ITEM_TYPE NAME' with PLY types (char, uchar, "
                                       "short, ushort, int, uint, float, double, int8 ... float64)")
        # other lines are read past as comments: old Blender exports write one without the keyword
    if fmt is None:
        raise InputError(path, "PLY header without a 'format' line")
    for e in elements:
        if not e.props and e.count:
            raise InputError(path, f"PLY element '{e.name}' declares {e.count} records without properties")
    return fmt, elements, stop + 1


# ----------------------------------------------------------------------------- binary body


def _binary_body(path: Path, data: bytes, at: int, elements: list[_Element], order: str) -> list[list[_Run]]:
    out = []
    for e in elements:
        runs, at = _binary_element(path, data, at, e, order)
        out.append(runs)
    rest = data[at:]
    if rest.strip(b"\r\n"):
        last = elements[-1].name if elements else ""
        raise InputError(path, f"{len(rest)} bytes follow the last PLY element '{last}'; the header declares "
                               "less than the file holds (damaged?)")
    return out


def _binary_element(path: Path, data: bytes, at: int, e: _Element, order: str) -> tuple[list[_Run], int]:
    left = len(data) - at
    least = sum(np.dtype(pr.count_type or pr.type).itemsize for pr in e.props)  # lists of length 0
    if e.count * least > left:
        raise InputError(path, f"PLY element '{e.name}' declares {e.count} records of at least {least} bytes "
                               f"({e.count * least} bytes) but only {left} bytes follow: truncated or damaged")
    runs: list[_Run] = []
    done = 0
    while done < e.count:
        if len(runs) >= _RUNS_BEFORE_WALK and _walk_records is not None and e.name == "face":
            walked, at = _walked_runs(path, data, False, at, e, done, order)
            return runs + walked, at
        # the list lengths of the next record fix the layout of the run it starts
        fields: list[tuple[str, str] | tuple[str, str, tuple[int]]] = []
        lengths: list[tuple[int, int]] = []  # (property, length) of each list
        pos = at
        for j, pr in enumerate(e.props):
            if pr.count_type is None:
                fields.append((f"p{j}", order + pr.type))
                pos += np.dtype(pr.type).itemsize
                continue
            size = np.dtype(pr.count_type).itemsize
            if pos + size > len(data):
                raise InputError(path, f"PLY element '{e.name}' record {done + 1} is cut short (truncated)")
            k = int(np.frombuffer(data, dtype=order + pr.count_type, count=1, offset=pos)[0])
            if k < 0:
                raise InputError(path, f"PLY element '{e.name}' record {done + 1}: list '{pr.name}' has "
                                       f"a negative length {k}")
            fields.append((f"n{j}", order + pr.count_type))
            if k:
                fields.append((f"p{j}", order + pr.type, (k,)))
            lengths.append((j, k))
            pos += size + k * np.dtype(pr.type).itemsize
        dtype = np.dtype(fields)  # type: ignore[call-overload]
        if at + dtype.itemsize > len(data):
            raise InputError(path, f"PLY element '{e.name}' record {done + 1} is cut short (truncated)")
        def same_lengths(first: int, fit: int, dtype: np.dtype = dtype, at: int = at,
                         lengths: list = lengths) -> np.ndarray:
            rec = np.frombuffer(data, dtype=dtype, count=fit, offset=at + first * dtype.itemsize)
            return np.logical_and.reduce([rec[f"n{j}"] == k for j, k in lengths])

        # without lists all records fit: checked above
        n = _stretch(e.count - done, (len(data) - at) // dtype.itemsize, same_lengths) if lengths else e.count - done
        rec = np.frombuffer(data, dtype=dtype, count=n, offset=at)
        values = []
        for j, pr in enumerate(e.props):
            name = f"p{j}"
            if pr.is_list and name not in (dtype.names or ()):
                values.append(np.zeros((n, 0), dtype=pr.type))
            else:
                values.append(rec[name])
        runs.append(_Run(n, values))
        done += n
        at += n * dtype.itemsize
    return runs, at


# ----------------------------------------------------------------------------- ascii body


def _ascii_body(path: Path, body: bytes, elements: list[_Element]) -> list[list[_Run]]:
    words = body.split()
    total = len(words)
    least = sum(e.count * len(e.props) for e in elements)
    if least > total:
        # name the first element that runs out
        seen = 0
        for e in elements:
            seen += e.count * len(e.props)
            if seen > total:
                raise InputError(path, f"PLY element '{e.name}' declares {e.count} records of at least "
                                       f"{len(e.props)} values, but the file holds only {total} values in all: "
                                       "truncated or damaged")
    if words and max(map(len, words)) > _MAX_TOKEN:
        raise InputError(path, f"PLY ascii body holds a value longer than {_MAX_TOKEN} characters; expected numbers")
    try:
        with np.errstate(all="ignore"):
            values = np.array(words, dtype=np.bytes_).astype(np.float64)
    except (ValueError, OverflowError):
        for k, word in enumerate(words):
            try:
                float(word)
            except ValueError:
                shown = word[:30].decode("utf-8", "replace")
                raise InputError(path, f"PLY ascii value {k + 1} {shown!r} is not a number") from None
        raise InputError(path, "PLY ascii body cannot be read as numbers") from None
    del words
    out = []
    at = 0
    for e in elements:
        runs, at = _ascii_element(path, values, at, e)
        out.append(runs)
    if at != len(values):
        raise InputError(path, f"{len(values) - at} values follow the last PLY element; the header declares "
                               "less than the file holds (damaged?)")
    return out


def _ascii_element(path: Path, values: np.ndarray, at: int, e: _Element) -> tuple[list[_Run], int]:
    runs: list[_Run] = []
    done = 0
    while done < e.count:
        if len(runs) >= _RUNS_BEFORE_WALK and _walk_records is not None and e.name == "face":
            walked, at = _walked_runs(path, values, True, at, e, done, "")
            return runs + walked, at
        # offsets within one record of each property's values, fixed by the next record's lengths
        spans: list[tuple[int, int]] = []  # (start, length) of property j
        lengths: list[tuple[int, int]] = []  # (offset of the length value, length)
        pos = 0
        for pr in e.props:
            if pr.count_type is None:
                spans.append((pos, 1))
                pos += 1
                continue
            if at + pos >= len(values):
                raise InputError(path, f"PLY element '{e.name}' record {done + 1} is cut short (truncated)")
            k = values[at + pos]
            if not (np.isfinite(k) and k >= 0 and k == np.floor(k)):
                raise InputError(path, f"PLY element '{e.name}' record {done + 1}: list '{pr.name}' length "
                                       f"{k} is not a whole number >= 0")
            if k > len(values):
                raise InputError(path, f"PLY element '{e.name}' record {done + 1}: list '{pr.name}' length "
                                       f"{int(k)} is more than the file holds")
            lengths.append((pos, int(k)))
            spans.append((pos + 1, int(k)))
            pos += 1 + int(k)
        width = pos
        if at + width > len(values):
            raise InputError(path, f"PLY element '{e.name}' record {done + 1} is cut short (truncated)")
        n = 0
        if not lengths:
            n = e.count - done
            if at + n * width > len(values):
                raise InputError(path, f"PLY element '{e.name}' declares {e.count} records but the file is "
                                       "cut short (truncated)")
        if lengths:
            def same_counts(first: int, fit: int, at: int = at, width: int = width,
                            lengths: list = lengths) -> np.ndarray:
                rec = values[at + first * width : at + (first + fit) * width].reshape(fit, width)
                return np.logical_and.reduce([rec[:, off] == k for off, k in lengths])

            n = _stretch(e.count - done, (len(values) - at) // width, same_counts)
        rec = values[at : at + n * width].reshape(n, width)
        vals = []
        for pr, (start, k) in zip(e.props, spans, strict=True):
            vals.append(rec[:, start] if pr.count_type is None else rec[:, start : start + k])
        runs.append(_Run(n, vals))
        done += n
        at += n * width
    return runs, at


# ----------------------------------------------------------------------------- faces of many layouts


def _walked_runs(path: Path, body: bytes | np.ndarray, ascii: bool, at: int, e: _Element, done: int,
                 order: str) -> tuple[list[_Run], int]:
    """The records done.. of e, found by the C walk and gathered into one run per combination of
    list lengths (each run remembers its record numbers). Returns (runs, where the element ends)."""
    assert _walk_records is not None
    n = e.count - done
    layout = b"".join(bytes([0 if pr.count_type is None else 1, 1 if ascii else np.dtype(pr.type).itemsize,
                             0 if pr.count_type is None else ord(np.dtype(pr.count_type).char)])
                      for pr in e.props)
    starts = np.empty(n + 1, dtype=np.int64)
    lengths = np.empty((n, sum(pr.is_list for pr in e.props)), dtype=np.int64)
    walked, status = _walk_records(body, ascii, at, n, layout, order == ">", starts, lengths)
    if status == 1:
        raise InputError(path, f"PLY element '{e.name}' record {done + walked + 1} is cut short (truncated)")
    if status == 2:
        raise InputError(path, f"PLY element '{e.name}' record {done + walked + 1}: a list length is not a whole "
                               "number >= 0 that the file can hold")
    raw = np.frombuffer(body, dtype=np.uint8) if not ascii else np.asarray(body)
    combos, which = np.unique(lengths, axis=0, return_inverse=True)
    runs = []
    for g, combo in enumerate(combos):  # one pass per combination of lengths (a few), not per face
        records = np.flatnonzero(which.ravel() == g)
        offset = starts[records]
        values, k_list = [], 0
        for pr in e.props:
            if pr.count_type is not None:
                offset = offset + (1 if ascii else np.dtype(pr.count_type).itemsize)
            k = 1 if pr.count_type is None else int(combo[k_list])
            k_list += pr.count_type is not None
            size = 1 if ascii else np.dtype(pr.type).itemsize
            where = offset[:, None] + size * np.arange(k)  # (m, k) first unit of each value
            if ascii:
                got = raw[where]
            else:
                got = np.ascontiguousarray(raw[where[..., None] + np.arange(size)]).view(order + pr.type)[..., 0]
            values.append(got[:, 0] if pr.count_type is None else got)
            offset = offset + size * k
        runs.append(_Run(len(records), values, done + records))
    return runs, int(starts[-1])


# ----------------------------------------------------------------------------- mesh


def _vertices(path: Path, e: _Element, runs: list[_Run]) -> np.ndarray:
    names = [pr.name for pr in e.props]
    cols = []
    for axis in "xyz":
        if axis not in names:
            raise InputError(path, f"PLY vertex element without a '{axis}' property; expected x, y and z")
        j = names.index(axis)
        if e.props[j].is_list:
            raise InputError(path, f"PLY vertex property '{axis}' is a list; expected a number")
        parts = [r.values[j] for r in runs]
        with np.errstate(all="ignore"):  # a signalling NaN warns on the cast; refused just below
            cols.append(np.concatenate(parts).astype(np.float64) if parts else np.zeros(0))
    verts = np.column_stack(cols) if cols[0].size else np.zeros((0, 3))
    bad = np.flatnonzero(~np.isfinite(verts).all(axis=1))
    if bad.size:
        k = int(bad[0])
        raise InputError(path, f"PLY vertex {k} is not finite ({', '.join(str(x) for x in verts[k])}); every "
                               "coordinate must be a finite number")
    return verts


def _triangles(path: Path, e: _Element, runs: list[_Run], n_verts: int) -> np.ndarray:
    names = [pr.name for pr in e.props]
    key = "vertex_indices" if "vertex_indices" in names else "vertex_index"
    if key not in names or not e.props[names.index(key)].is_list:
        raise InputError(path, "PLY face element without a list property 'vertex_indices' (or 'vertex_index')")
    j = names.index(key)
    tris = []
    first = 0
    for r in runs:
        idx = r.values[j]
        k = idx.shape[1]
        if k < 3:
            face = int(r.records[0]) if r.records is not None else first
            raise InputError(path, f"PLY face {face} has {k} vertices; a face needs at least 3")
        with np.errstate(all="ignore"):
            whole = np.isfinite(idx) & (idx == np.floor(idx)) if idx.dtype.kind == "f" else np.ones(idx.shape, bool)
            inside = whole & (idx >= 0) & (idx < n_verts)
        bad = np.flatnonzero(~inside.all(axis=1))
        if bad.size:
            row = int(bad[0])
            value = idx[row][~inside[row]][0]
            face = int(r.records[row]) if r.records is not None else first + row
            raise InputError(path, f"PLY face {face} refers to vertex {value}, but the file has vertices "
                                   f"0 to {n_verts - 1}")
        idx = idx.astype(np.int64)
        step = np.arange(1, k - 1)
        fan = np.stack([np.broadcast_to(idx[:, :1], (r.n, k - 2)), idx[:, step], idx[:, step + 1]], axis=2)
        tris.append(fan.reshape(-1, 3))
        first += r.n
    return np.concatenate(tris) if tris else np.zeros((0, 3), np.int64)
