"""Triangle meshes: `.obj`, `.off` and `.stl` decoded here with NumPy (vectorised over the bytes, no loop
per line), `.ply` in `ply.py` (NumPy too, no VTK), `.vtp` with pyvista after a size check.
Polygons are fanned into triangles; every reader ends in `validate_mesh`, so all formats fail
the same way.
"""

from __future__ import annotations

import os
import re
import struct
from pathlib import Path

import numpy as np

from ..errors import InputError
from .base import MeshInput, one_line, read_bytes, unicode_as_utf8, validate_mesh
from .ply import read_ply

__all__ = ["read_obj", "read_off", "read_stl", "read_ply", "read_vtp", "tokens"]

_SPACE = np.zeros(256, dtype=bool)
_SPACE[[9, 11, 12, 13, 32]] = True  # tab, vt, ff, cr, space (newline handled apart)


class _Tokens:
    """Whitespace-separated tokens of a text, found with NumPy.

    start, end : (k,) int  byte offsets of each token;  line : (k,) int  0-based line of each token
    rank       : (k,) int  position of the token within its line (0 = the keyword)
    """

    def __init__(self, data: bytes):
        self.data = data
        b = np.frombuffer(data, dtype=np.uint8)
        self.bytes = b
        newline = b == 10
        gap = _SPACE[b] | newline
        edge = np.diff(np.concatenate([[0], (~gap).astype(np.int8), [0]]))
        self.start = np.flatnonzero(edge == 1)
        self.end = np.flatnonzero(edge == -1)
        line_of_byte = np.cumsum(newline) - newline  # a newline belongs to the line it ends
        self.line = line_of_byte[self.start] if len(self.start) else np.zeros(0, np.int64)
        first = np.ones(len(self.start), dtype=bool)
        first[1:] = self.line[1:] != self.line[:-1]
        idx = np.arange(len(self.start))
        self.rank = idx - np.maximum.accumulate(np.where(first, idx, 0))
        self.first = first

    def text_of(self, sel: np.ndarray, cut_at_slash: bool = False) -> bytes:
        """The selected tokens joined by single spaces (with cut_at_slash, each only up to its first '/')."""
        b = self.bytes
        keep = np.zeros(len(b) + 1, dtype=np.int32)
        np.add.at(keep, self.start[sel], 1)
        np.add.at(keep, self.end[sel], -1)
        mask = np.cumsum(keep[:-1]) > 0
        if cut_at_slash:
            # bytes after a '/' within a token are dropped: the last slash since the token start
            pos = np.arange(len(b))
            tok_start = np.zeros(len(b), dtype=np.int64)
            tok_start[self.start] = self.start
            tok_start = np.maximum.accumulate(tok_start)
            slash = np.where(b == 47, pos, -1)
            slash = np.maximum.accumulate(slash)
            mask &= ~(slash >= tok_start)
        out = np.where(mask, b, 32).astype(np.uint8)
        return out.tobytes()


def tokens(data: bytes) -> _Tokens:
    return _Tokens(data)


def _line_number_of(data: bytes, offset: int) -> int:
    return data.count(b"\n", 0, offset) + 1


def _numbers(path: Path, tok: _Tokens, sel: np.ndarray, kind: type, what: str, cut: bool = False) -> np.ndarray:
    """The selected tokens as numbers; InputError naming the line of the first one that is not."""
    text = tok.text_of(sel, cut_at_slash=cut)
    parts = text.split()
    try:
        arr = np.array(parts, dtype=np.bytes_).astype(np.float64 if kind is float else np.int64)
        if len(arr) != len(sel):
            raise ValueError("token count")
        return arr
    except (ValueError, OverflowError):
        pass
    # slow path, only after a failure: find the first token that is not a number
    for k in sel:
        raw = tok.data[tok.start[k] : tok.end[k]]
        word = raw.split(b"/")[0] if cut else raw
        try:
            kind(word.decode("ascii")) if word else kind("")
        except (ValueError, UnicodeDecodeError, OverflowError):
            shown = raw[:40].decode("utf-8", "replace")
            raise InputError(path, f"line {tok.line[k] + 1}: {shown!r} is not {what}") from None
    raise InputError(path, f"cannot be read as {what}s")


def read_obj(path: str | os.PathLike[str]) -> MeshInput:
    """Wavefront OBJ: `v x y z [w]` vertices and `f a b c ...` polygons, with `v/vt/vn`, `v//vn`
    and negative (relative) indices; groups, objects, materials, texture and normal lines and
    `#` comments are read past. Polygons are fanned into triangles."""
    p = Path(path)
    # names and comments may be in any 8-bit encoding (old exporters write Latin-1); numbers are ASCII
    data = unicode_as_utf8(p, read_bytes(p), "a Wavefront OBJ")
    if b"\0" in data[:4096]:
        raise InputError(p, "not a text file (it holds NUL bytes); expected a Wavefront OBJ")
    tok = _Tokens(data)
    n = len(tok.start)
    if n == 0:
        raise InputError(p, "holds only blank lines; expected OBJ vertices (v) and faces (f)")
    b = tok.bytes
    length = tok.end - tok.start
    head = b[tok.start]
    # comments: a token starting with '#' hides the rest of its line
    hash_tok = head == 35
    line_has_hash = np.zeros(int(tok.line[-1]) + 2, dtype=np.int64) + np.iinfo(np.int64).max
    np.minimum.at(line_has_hash, tok.line[hash_tok], tok.rank[hash_tok])
    live = tok.rank < line_has_hash[tok.line]
    kw = np.where(tok.first, head, 0).astype(np.int64)
    kw_len = np.where(tok.first, length, 0)
    # keyword of each token's line
    line_kw = np.zeros(len(line_has_hash), dtype=np.int64)
    line_kw_len = np.zeros(len(line_has_hash), dtype=np.int64)
    line_kw[tok.line[tok.first]] = kw[tok.first]
    line_kw_len[tok.line[tok.first]] = kw_len[tok.first]
    is_v_line = (line_kw == ord("v")) & (line_kw_len == 1) & (line_has_hash > 0)
    is_f_line = (line_kw == ord("f")) & (line_kw_len == 1) & (line_has_hash > 0)
    v_tok = is_v_line[tok.line] & live & (tok.rank > 0)
    f_tok = is_f_line[tok.line] & live & (tok.rank > 0)
    known = {b"v", b"vt", b"vn", b"vp", b"f", b"g", b"o", b"s", b"l", b"p", b"usemtl", b"mtllib", b"#",
             b"cstype", b"deg", b"curv", b"curv2", b"surf", b"parm", b"trim", b"hole", b"end", b"bmat",
             b"step", b"lod", b"maplib", b"usemap", b"shadow_obj", b"trace_obj", b"ctech", b"stech", b"bevel",
             b"c_interp", b"d_interp", b"mg", b"con", b"sp", b"call", b"csh"}
    firsts = np.flatnonzero(tok.first & live & (kw_len <= 10))
    # unknown keywords: check the distinct keyword spellings (few), not every line
    kw_bytes = np.zeros((len(firsts), 10), dtype=np.uint8)
    for c in range(10):
        inside = c < length[firsts]
        kw_bytes[inside, c] = b[tok.start[firsts[inside]] + c]
    uniq, where_first = np.unique(kw_bytes, axis=0, return_index=True)
    for row, k in zip(uniq, where_first, strict=True):
        word = row[row > 0].tobytes()
        if word not in known and not word.startswith(b"#"):
            t = firsts[k]
            shown = tok.data[tok.start[t] : tok.end[t]][:30].decode("utf-8", "replace")
            raise InputError(p, f"line {tok.line[t] + 1}: unknown OBJ statement {shown!r}; expected v, f, "
                                "vt, vn, g, o, s, usemtl or a # comment")
    v_lines = np.flatnonzero(is_v_line)
    if len(v_lines) == 0:
        raise InputError(p, "no vertices (lines 'v x y z'); not a Wavefront OBJ mesh")
    per_v = np.bincount(tok.line[v_tok], minlength=len(is_v_line))[v_lines]
    short = np.flatnonzero(per_v < 3)
    if short.size:
        raise InputError(p, f"line {v_lines[short[0]] + 1}: a vertex needs 3 coordinates x y z, "
                            f"got {per_v[short[0]]}")
    v_sel = np.flatnonzero(v_tok)
    coords = _numbers(p, tok, v_sel, float, "a number")
    keep = tok.rank[v_sel] <= 3  # x y z, not w or colours
    verts = coords[keep].reshape(-1, 3)
    bad = np.flatnonzero(~np.isfinite(verts).all(axis=1))
    if bad.size:
        line = v_lines[bad[0]] + 1
        shown = ", ".join(str(x) for x in verts[bad[0]])
        raise InputError(p, f"line {line}: vertex {bad[0] + 1} is not finite ({shown}); every coordinate must be "
                            "a finite number")
    f_lines = np.flatnonzero(is_f_line)
    if len(f_lines) == 0:
        raise InputError(p, f"no faces (lines 'f a b c'); {len(verts)} vertices alone are not a surface")
    per_f = np.bincount(tok.line[f_tok], minlength=len(is_f_line))[f_lines]
    short = np.flatnonzero(per_f < 3)
    if short.size:
        raise InputError(p, f"line {f_lines[short[0]] + 1}: a face needs at least 3 vertices, got {per_f[short[0]]}")
    f_sel = np.flatnonzero(f_tok)
    idx = _numbers(p, tok, f_sel, int, "a vertex index", cut=True)
    # negative indices count back from the vertices defined so far
    v_before = np.cumsum(is_v_line)  # vertices defined up to and including each line
    line_of = tok.line[f_sel]
    idx = np.where(idx < 0, idx + v_before[line_of] + 1, idx)
    bad = np.flatnonzero((idx < 1) | (idx > len(verts)))
    if bad.size:
        k = int(bad[0])
        raw = tok.data[tok.start[f_sel[k]] : tok.end[f_sel[k]]][:30].decode("utf-8", "replace")
        raise InputError(p, f"line {line_of[k] + 1}: face index {raw!r} is out of range; the file has vertices "
                            f"1 to {len(verts)}")
    idx = idx - 1
    return validate_mesh(p, verts, _fan(idx, per_f))


def _fan(idx: np.ndarray, per_face: np.ndarray) -> np.ndarray:
    """Polygons (k corners each, their indices back to back) fanned into k - 2 triangles (o, o+i, o+i+1)."""
    offsets = np.concatenate([[0], np.cumsum(per_face)[:-1]])
    n_tri = per_face - 2
    owner = np.repeat(np.arange(len(per_face)), n_tri)
    step = np.arange(int(n_tri.sum())) - np.repeat(np.cumsum(n_tri) - n_tri, n_tri) + 1
    base = offsets[owner]
    return np.column_stack([idx[base], idx[base + step], idx[base + step + 1]])


# ----------------------------------------------------------------------------- OFF


def read_off(path: str | os.PathLike[str]) -> MeshInput:
    """Object File Format (Geomview; the CGAL, Princeton and ModelNet shape sets), ASCII: an `OFF`
    header (or COFF, NOFF, STOFF, ...), `nv nf ne`, nv vertex lines `x y z [normal, colour, texture]`,
    then nf face lines `k i1 .. ik [colour]` with 0-based indices; `#` comments are read past."""
    p = Path(path)
    data = read_bytes(p)
    data = unicode_as_utf8(p, data, "an OFF file")
    if b"\0" in data[:4096]:
        raise InputError(p, "binary OFF is not supported; save it as ASCII OFF, PLY or STL")
    tok = _Tokens(data)
    if len(tok.start) == 0:
        raise InputError(p, "holds only blank lines; expected an OFF header, counts, vertices and faces")
    hash_tok = tok.bytes[tok.start] == 35
    first_hash = np.full(int(tok.line[-1]) + 1, np.iinfo(np.int64).max)
    np.minimum.at(first_hash, tok.line[hash_tok], tok.rank[hash_tok])
    live = np.flatnonzero(tok.rank < first_hash[tok.line])
    if len(live) == 0:
        raise InputError(p, "holds only comments; expected an OFF header, counts, vertices and faces")
    head = data[tok.start[live[0]]: tok.end[live[0]]]
    if not head.endswith(b"OFF") or len(head) > 8:
        raise InputError(p, f"line {tok.line[live[0]] + 1}: starts with {head[:20].decode('utf-8', 'replace')!r}, "
                            "not an OFF header")
    if b"4" in head or b"n" in head:
        raise InputError(p, f"{head.decode('utf-8', 'replace')}: points in other than 3 dimensions are not supported")
    # the data after the header keyword, one row per line: counts, vertices, faces
    rest = live[1:]
    line_ids, row_start = np.unique(tok.line[rest], return_index=True)
    if len(line_ids) == 0:
        raise InputError(p, "ends after its header; expected the counts 'vertices faces edges'")
    row = np.searchsorted(line_ids, tok.line[rest])
    rank = np.arange(len(rest)) - row_start[row]
    counts_tok = rest[row == 0]
    if len(counts_tok) < 2:
        raise InputError(p, f"line {line_ids[0] + 1}: expected the counts 'vertices faces [edges]'")
    n_vertices, n_faces = (int(x) for x in _numbers(p, tok, counts_tok[:2], int, "a count"))
    if n_vertices < 3 or n_faces < 1:
        raise InputError(p, f"line {line_ids[0] + 1}: {n_vertices} vertices and {n_faces} faces are not a surface")
    if len(line_ids) < 1 + n_vertices + n_faces:
        raise InputError(p, f"declares {n_vertices} vertices and {n_faces} faces but has {len(line_ids) - 1} "
                            "lines of them (truncated?)")
    in_vertices = (row >= 1) & (row <= n_vertices)
    per_vertex = np.bincount(row[in_vertices] - 1, minlength=n_vertices)
    short = np.flatnonzero(per_vertex < 3)
    if short.size:
        raise InputError(p, f"line {line_ids[short[0] + 1] + 1}: a vertex needs 3 coordinates x y z, "
                            f"got {per_vertex[short[0]]}")
    verts = _numbers(p, tok, rest[in_vertices & (rank < 3)], float, "a number").reshape(-1, 3)
    in_faces = (row > n_vertices) & (row <= n_vertices + n_faces)
    face_of = row[in_faces] - n_vertices - 1  # face of each of its tokens
    corners = _numbers(p, tok, rest[in_faces & (rank == 0)], int, "a corner count")
    listed = np.bincount(face_of, minlength=n_faces) - 1
    bad = np.flatnonzero((corners < 3) | (corners > listed))
    if bad.size:
        k = int(bad[0])
        raise InputError(p, f"line {line_ids[n_vertices + 1 + k] + 1}: face {k + 1} has {corners[k]} corners and "
                            f"{listed[k]} numbers after that count; a face needs at least 3")
    face_rank = rank[in_faces]
    corner_tok = rest[in_faces][(face_rank >= 1) & (face_rank <= corners[face_of])]
    idx = _numbers(p, tok, corner_tok, int, "a vertex index")
    out = np.flatnonzero((idx < 0) | (idx >= n_vertices))
    if out.size:
        k = int(out[0])
        raise InputError(p, f"line {tok.line[corner_tok[k]] + 1}: vertex index {idx[k]} is out of range; the "
                            f"file has vertices 0 to {n_vertices - 1}")
    return validate_mesh(p, verts, _fan(idx, corners))


# ----------------------------------------------------------------------------- STL

_STL_RECORD = np.dtype([("normal", "<f4", 3), ("corners", "<f4", (3, 3)), ("attr", "<u2")])
_STL_FLOAT = re.compile(rb"vertex\s+(\S+)\s+(\S+)\s+(\S+)")


def read_stl(path: str | os.PathLike[str]) -> MeshInput:
    """STL, binary (80-byte header, count, 50-byte records) or ASCII (`facet ... vertex x y z`).
    Corners are merged into shared vertices where they are bit-identical."""
    p = Path(path)
    data = read_bytes(p)
    if len(data) >= 84:
        (count,) = struct.unpack("<I", data[80:84])
        if 84 + 50 * count == len(data):
            rec = np.frombuffer(data, dtype=_STL_RECORD, count=count, offset=84)
            corners = rec["corners"].astype(np.float64).reshape(-1, 3)
            return _from_corners(p, corners)
    head = data[:512].lstrip()
    if not head.startswith(b"solid"):
        if len(data) >= 84:
            (count,) = struct.unpack("<I", data[80:84])
            raise InputError(p, f"binary STL declares {count} triangles ({84 + 50 * count} bytes) but the file has "
                                f"{len(data)} bytes (truncated or not STL)")
        raise InputError(p, "not an STL file (neither 'solid' text nor a binary header of 84 bytes)")
    text = data
    values = _STL_FLOAT.findall(text)
    if not values:
        raise InputError(p, "ASCII STL without any 'vertex x y z' line; expected facets")
    if len(values) % 3:
        raise InputError(p, f"ASCII STL has {len(values)} vertex lines, not three per facet (truncated?)")
    try:
        corners = np.array(values, dtype=np.bytes_).astype(np.float64)
    except ValueError:
        for k, row in enumerate(values):
            for w in row:
                try:
                    float(w)
                except ValueError:
                    at = text.find(b"vertex")  # line of the bad value: search from the k-th vertex
                    for _ in range(k):
                        at = text.find(b"vertex", at + 1)
                    shown = w[:30].decode("utf-8", "replace")
                    raise InputError(p, f"line {_line_number_of(text, at)}: {shown!r} is not a number") from None
        raise InputError(p, "cannot read the STL vertices as numbers") from None
    return _from_corners(p, corners)


def _from_corners(path: Path, corners: np.ndarray) -> MeshInput:
    """(3t, 3) triangle corners -> shared vertices and (t, 3) faces."""
    if len(corners) == 0:
        raise InputError(path, "the STL file holds no triangles")
    bad = np.flatnonzero(~np.isfinite(corners).all(axis=1))
    if bad.size:
        raise InputError(path, f"triangle {bad[0] // 3 + 1} has a corner that is not finite "
                               f"({', '.join(str(x) for x in corners[bad[0]])})")
    verts, inverse = np.unique(corners, axis=0, return_inverse=True)
    return validate_mesh(path, verts, inverse.reshape(-1, 3), where="triangle")


# ----------------------------------------------------------------------------- VTP (pyvista)


def _pyvista_mesh(path: Path, what: str) -> tuple[np.ndarray, np.ndarray]:
    """Vertices and fanned triangles of a polygon mesh file read by VTK."""
    import pyvista as pv

    from .vtk_files import _quiet_vtk

    with _quiet_vtk(pv):
        catcher = pv.VtkErrorCatcher(raise_errors=False, send_to_logging=False)
        try:
            with catcher:
                reader = pv.get_reader(str(path))
                reader.reader.SetFileName(str(path))
                reader.reader.Update()
                data = pv.wrap(reader.reader.GetOutputDataObject(0))
            if not isinstance(data, pv.PolyData):
                raise TypeError(f"the file holds a {type(data).__name__}")
            if data.n_points == 0:
                raise InputError(path, f"the {what} holds no points")
            tri = data.triangulate() if data.n_cells and not data.is_all_triangles else data
            verts = np.array(tri.points, dtype=np.float64)
            faces = np.array(tri.faces).reshape(-1, 4)[:, 1:] if tri.n_faces_strict else np.zeros((0, 3), int)
        except InputError:
            raise
        except Exception as exc:
            raise InputError(path, f"cannot be read as a {what} ({one_line(exc)})") from None
    if catcher.error_events:
        alert = " ".join(str(catcher.error_events[0].alert).split())[:200]
        raise InputError(path, f"cannot be read as a {what}: {alert}")
    return verts, faces


def read_vtp(path: str | os.PathLike[str]) -> MeshInput:
    """VTK XML PolyData (`.vtp`), read with VTK after every declared size, cell offset and point
    index is checked (`check_vtp_layout`)."""
    p = Path(path)
    from .vts_layout import check_vtp_layout

    check_vtp_layout(p, read_bytes(p))
    verts, faces = _pyvista_mesh(p, "VTK PolyData file")
    return validate_mesh(p, verts, faces)
