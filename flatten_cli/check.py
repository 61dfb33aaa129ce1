"""`flatten check`: re-read what a run wrote and verify it on its own terms.

A run's folder holds NAME.stripes.obj (the pieces in 3D, ``vt`` their image on the sheet),
NAME.dxf, NAME.svg and NAME.report.json. They are read back here as any other program would read
them, and every claim is measured again from the files alone; nothing of the pipeline is
imported (only a reader of the input surface and the exact distance search):

- the flat pieces are isometric to their 3D triangles (each edge keeps its length), or with a
  maximum strain E each flat triangle's principal stretches lie within 1 +- E;
- no flat triangle is folded over (all of a piece turn the same way);
- each piece's boundary is one simple polygon, and no two pieces overlap on the sheet;
- the DXF's OUTLINE polylines are the OBJ's flat pieces (same count, areas and positions), each
  inside a CUT polyline; the SVG is sized in real units with a viewBox and a shape per piece;
- seams: where two pieces' 3D boundaries run through the same points, the length shared measured
  on one side equals the length measured on the other; and the same where they come within a
  twentieth of the tolerance of each other (what a check by samples takes for a seam);
- the stripes deviate from the input surface by at most T both ways (samples of the surface to
  the stripes, samples of the stripes to the surface, exact point-to-triangle distances);
- the report's figures (piece count and entries, areas, maximum deviation) agree with the files.

Each check gives one Finding; `check_run` returns them in order. A folder or file that cannot be
read raises InputError (exit 3 on the command line), naming the file and what was wrong.
"""

from __future__ import annotations

import json
import math
import re
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass
from enum import Enum
from pathlib import Path
from typing import Any

import numpy as np

from .distance import points_to_segments
from .errors import InputError
from .options import UNIT_MM, CheckSettings, Units

__all__ = [
    "Status",
    "Finding",
    "RunFiles",
    "Stripes",
    "Boundary",
    "find_run",
    "read_stripes",
    "read_report",
    "DxfLoops",
    "read_dxf_loops",
    "boundary_of",
    "edge_errors",
    "principal_stretches",
    "folded_triangles",
    "outline_loops",
    "overlapping_pairs",
    "outer_loops_only", "seam_lengths", "seam_lengths_among_nearest", "seam_lengths_within",
    "Reference",
    "surface_reference",
    "sample_triangles",
    "Distances",
    "check_run",
    "summary_line",
]


# ----------------------------------------------------------------------------- findings


class Status(str, Enum):
    PASS = "pass"
    FAIL = "fail"
    INFO = "info"  # what could not be measured, and what was measured against what


@dataclass(frozen=True)
class Finding:
    """One line of the check; ``check`` is a short name ("isometry", "seams", "deviation", ...)."""

    check: str
    status: Status
    message: str

    @property
    def failed(self) -> bool:
        return self.status is Status.FAIL

    @property
    def line(self) -> str:
        return f"{self.status.value.upper()} {self.message}"


def _verdict(check: str, ok: bool, message: str) -> Finding:
    return Finding(check, Status.PASS if ok else Status.FAIL, message)


def _info(check: str, message: str) -> Finding:
    return Finding(check, Status.INFO, message)


def summary_line(findings: Sequence[Finding]) -> str:
    """`N passed, N failed` (infos are not counted)."""
    failed = sum(f.status is Status.FAIL for f in findings)
    passed = sum(f.status is Status.PASS for f in findings)
    return f"{passed} passed, {failed} failed"


# ----------------------------------------------------------------------------- reading the run


@dataclass(frozen=True)
class RunFiles:
    """The files of one run's folder: NAME.stripes.obj and NAME.report.json always, the DXF and
    SVG when the run wrote them (``--format`` may leave one out)."""

    folder: Path
    name: str
    obj: Path
    report: Path
    dxf: Path | None
    svg: Path | None


def find_run(folder: str | Path) -> RunFiles:
    """The run files in ``folder``; InputError when it is not a run's folder."""
    root = Path(folder)
    if not root.exists():
        raise InputError(root, "no such folder; expected the output folder of one run (OUT/NAME)")
    if not root.is_dir():
        raise InputError(root, "is a file, not a folder; expected the output folder of one run (OUT/NAME)")
    try:
        objs = sorted(root.glob("*.stripes.obj"))
    except OSError as exc:
        raise InputError(root, f"cannot be listed ({exc.strerror or exc})") from None
    if not objs:
        raise InputError(root, "holds no NAME.stripes.obj; expected the output folder of one run (OUT/NAME)")
    if len(objs) > 1:
        names = ", ".join(p.name for p in objs[:4])
        raise InputError(root, f"holds {len(objs)} runs ({names}); check one run's folder at a time")
    name = objs[0].name[: -len(".stripes.obj")]
    report = root / f"{name}.report.json"
    if not report.is_file():
        raise InputError(report, "no such file; a run writes its report beside NAME.stripes.obj")
    dxf, svg = root / f"{name}.dxf", root / f"{name}.svg"
    return RunFiles(root, name, objs[0], report, dxf if dxf.is_file() else None, svg if svg.is_file() else None)


def read_report(path: Path) -> dict[str, Any]:
    """NAME.report.json as a dict; InputError when it is not JSON or lacks its sections."""
    try:
        report = json.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise InputError(path, f"cannot be read ({exc.strerror or exc})") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        where = f"line {exc.lineno}: " if isinstance(exc, json.JSONDecodeError) else ""
        raise InputError(path, f"{where}not a JSON report ({exc})") from None
    if not isinstance(report, dict) or not isinstance(report.get("summary"), dict) \
            or not isinstance(report.get("stripes"), list):
        raise InputError(path, "expected a JSON object with 'summary' (an object) and 'stripes' (a list)")
    return report


@dataclass(frozen=True)
class Stripes:
    """NAME.stripes.obj as arrays.

    v      : (n, 3) float  3D vertices (shared between pieces along seams)
    vt     : (m, 2) float  the same vertices on the flat sheet
    names  : the piece ids (`g` groups with faces), in file order
    tri_v  : (t, 3) int    triangle corners into v
    tri_vt : (t, 3) int    the same corners into vt
    piece  : (t,) int      the piece of each triangle, into names
    """

    v: np.ndarray
    vt: np.ndarray
    names: tuple[str, ...]
    tri_v: np.ndarray
    tri_vt: np.ndarray
    piece: np.ndarray

    def flat_triangles(self) -> np.ndarray:
        """(t, 3, 2) float: each triangle's corners on the sheet."""
        return self.vt[self.tri_vt]

    def triangles_3d(self) -> np.ndarray:
        """(t, 3, 3) float: each triangle's corners in 3D."""
        return self.v[self.tri_v]


_REAL = rb"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
_SEP, _END = rb"[ \t]+", rb"[ \t\r]*$"
_V_LINE = re.compile(rb"^v" + (_SEP + b"(" + _REAL + b")") * 3 + rb"(?:" + _SEP + _REAL + b")?" + _END, re.M)
_VT_LINE = re.compile(rb"^vt" + (_SEP + b"(" + _REAL + b")") * 2 + rb"(?:" + _SEP + _REAL + b")?" + _END, re.M)
_F_LINE = re.compile(rb"^f" + (_SEP + rb"(\d+)/(\d+)(?:/\d*)?") * 3 + _END, re.M)
_G_LINE = re.compile(rb"^g(?:[ \t]+([^\r\n]*?))?" + _END, re.M)
NEAR_SEAM_SHARE = 1 / 20  # of the tolerance: boundaries this near each other are taken for a seam
_EXPECTED = {b"v": "v X Y Z", b"vt": "vt U V", b"f": "f V/VT V/VT V/VT (a triangle)", b"g": "g PIECE_ID"}


def _line_kinds(data: bytes) -> tuple[np.ndarray, np.ndarray]:
    """The start offset of every line and its keyword: 1 v, 2 vt, 3 f, 4 g, 0 anything else."""
    b = np.frombuffer(data, dtype=np.uint8)
    starts = np.concatenate([[0], np.flatnonzero(b == 10) + 1])
    starts = starts[starts < len(b)]
    padded = np.concatenate([b, np.zeros(3, np.uint8)])
    c0, c1, c2 = padded[starts], padded[starts + 1], padded[starts + 2]
    blank = (c1 == 32) | (c1 == 9) | (c1 == 13) | (c1 == 10) | (starts + 1 >= len(b))
    kind = np.zeros(len(starts), np.int8)
    kind[(c0 == ord("v")) & blank] = 1
    kind[(c0 == ord("v")) & (c1 == ord("t")) & ((c2 == 32) | (c2 == 9))] = 2
    kind[(c0 == ord("f")) & blank] = 3
    kind[(c0 == ord("g")) & blank] = 4
    return starts, kind


def _first_bad_line(path: Path, data: bytes, starts: np.ndarray, lines: np.ndarray, pattern: re.Pattern[bytes],
                    keyword: bytes) -> InputError:
    """The error for the first of ``lines`` that ``pattern`` does not match (the slow path, after a failure)."""
    for k in lines:
        end = data.find(b"\n", int(starts[k]))
        text = data[int(starts[k]): end if end >= 0 else len(data)]
        if not pattern.match(text):
            shown = text.rstrip()[:60].decode("utf-8", "replace")
            return InputError(path, f"line {k + 1}: {shown!r} is not '{_EXPECTED[keyword]}'")
    return InputError(path, f"cannot be read as '{_EXPECTED[keyword]}' lines")


def read_stripes(path: Path) -> Stripes:
    """Read NAME.stripes.obj (v, then per piece `g id`, its vt and `f v/vt v/vt v/vt`), vectorised over
    the bytes by regular expressions; InputError naming the line of anything else under those keywords."""
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise InputError(path, f"cannot be read ({exc.strerror or exc})") from None
    starts, kind = _line_kinds(data)
    found: dict[int, list[Any]] = {}
    for code, keyword, pattern in ((1, b"v", _V_LINE), (2, b"vt", _VT_LINE), (3, b"f", _F_LINE), (4, b"g", _G_LINE)):
        found[code] = pattern.findall(data)
        if len(found[code]) != int(np.count_nonzero(kind == code)):
            raise _first_bad_line(path, data, starts, np.flatnonzero(kind == code), pattern, keyword)
    if not found[3]:
        raise InputError(path, "holds no faces; expected `f v/vt v/vt v/vt` triangles, one `g` group per piece")
    v = np.array(found[1], dtype=np.float64).reshape(-1, 3)
    vt = np.array(found[2], dtype=np.float64).reshape(-1, 2)
    corners = np.array(found[3], dtype=np.int64).reshape(-1, 6) - 1
    tri_v, tri_vt = corners[:, 0::2], corners[:, 1::2]
    face_lines = np.flatnonzero(kind == 3)
    for values, what in ((v, "v"), (vt, "vt")):
        bad = np.flatnonzero(~np.isfinite(values).all(axis=1))
        if bad.size:
            line = int(np.flatnonzero(kind == (1 if what == "v" else 2))[bad[0]]) + 1
            raise InputError(path, f"line {line}: {what} coordinates must be finite numbers")
    for index, size, what in ((tri_v, len(v), "v"), (tri_vt, len(vt), "vt")):
        bad = np.flatnonzero(((index < 0) | (index >= size)).any(axis=1))
        if bad.size:
            raise InputError(path, f"line {face_lines[bad[0]] + 1}: refers to {what} beyond the {size} {what} lines"
                                   " (indices count from 1)")
    group_of_line = np.cumsum(kind == 4) - 1
    group = group_of_line[face_lines]
    if group[0] < 0:
        raise InputError(path, f"line {face_lines[0] + 1}: a face before the first `g PIECE_ID` line;"
                               " expected one group per piece")
    labels = [(name.decode("utf-8", "replace").strip() or f"piece{k + 1}") for k, name in enumerate(found[4])]
    # groups of the same name are one piece; groups without faces are no piece
    unique, first, piece_of_group = np.unique(np.array(labels, dtype=object), return_index=True, return_inverse=True)
    order = np.argsort(first)  # pieces in file order
    rank = np.empty(len(order), np.int64)
    rank[order] = np.arange(len(order))
    piece = rank[piece_of_group[group]]
    used = np.unique(piece)
    renumber = np.full(len(order), -1)
    renumber[used] = np.arange(len(used))
    piece = renumber[piece]
    names = tuple(str(unique[order][k]) for k in used)
    # one flat vertex stands for one 3D vertex of one piece
    owner = np.full(len(vt), -1)
    owner[tri_vt] = piece[:, None]
    v_of_vt = np.full(len(vt), -1)
    v_of_vt[tri_vt] = tri_v
    bad = np.flatnonzero((owner[tri_vt] != piece[:, None]).any(axis=1) | (v_of_vt[tri_vt] != tri_v).any(axis=1))
    if bad.size:
        raise InputError(path, f"line {face_lines[bad[0]] + 1}: a vt is used by two pieces or for two 3D vertices;"
                               " expected each piece's own vt, one per 3D vertex")
    return Stripes(v=v, vt=vt, names=names, tri_v=tri_v, tri_vt=tri_vt, piece=piece)


# ----------------------------------------------------------------------------- the flat pieces


def edge_errors(stripes: Stripes, diagonal: float) -> np.ndarray:
    """How far each flat edge is from keeping its 3D length, relative to that length.

    returns (t, 3) float: |l_flat - l_3d| / (l_3d + 1e-3 x diagonal); edges far shorter than
    the part are measured against its size, so rounding of the coordinates cannot fail them.
    """
    t3, t2 = stripes.triangles_3d(), stripes.flat_triangles()
    l3 = np.linalg.norm(t3 - np.roll(t3, -1, axis=1), axis=2)
    l2 = np.linalg.norm(t2 - np.roll(t2, -1, axis=1), axis=2)
    return np.abs(l2 - l3) / (l3 + 1e-3 * diagonal)


def principal_stretches(t3: np.ndarray, t2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Smallest and largest principal stretch of the linear map from each flat triangle onto its
    3D triangle: the singular values of that 2 x 2 map in the triangle's own plane.

    t3 : (t, 3, 3) float, t2 : (t, 3, 2) float;  returns two (t,) float (degenerate triangles: 1, 1)
    """
    e1, e2 = t3[:, 1] - t3[:, 0], t3[:, 2] - t3[:, 0]
    x = e1 / np.maximum(np.linalg.norm(e1, axis=1, keepdims=True), 1e-300)
    n = np.cross(e1, e2)
    y = np.cross(n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300), x)
    # the 3D edges in the triangle's own frame, as columns: (t, 2, 2)
    q = np.stack([np.stack([np.einsum("ij,ij->i", e, x), np.einsum("ij,ij->i", e, y)], -1) for e in (e1, e2)], -1)
    f = np.stack([t2[:, 1] - t2[:, 0], t2[:, 2] - t2[:, 0]], -1)  # the flat edges, as columns
    det = np.linalg.det(f)
    ok = np.abs(det) > 1e-12 * np.maximum(np.einsum("ijk,ijk->i", f, f), 1e-300)
    stretch = np.ones((len(t3), 2))
    if ok.any():
        stretch[ok] = np.linalg.svd(q[ok] @ np.linalg.inv(f[ok]), compute_uv=False)
    return stretch[:, 1], stretch[:, 0]


def signed_areas(flat: np.ndarray) -> np.ndarray:
    """(t,) signed area of each flat triangle (t, 3, 2), positive counter-clockwise."""
    a, b, c = flat[:, 0], flat[:, 1], flat[:, 2]
    return 0.5 * ((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0]))


def folded_triangles(stripes: Stripes) -> np.ndarray:
    """(t,) bool: flat triangles turned against their piece (its larger share of area decides).
    Triangles with no area to speak of (1e-12 of the largest) are not counted either way."""
    area = signed_areas(stripes.flat_triangles())
    turn = np.bincount(stripes.piece, weights=area, minlength=len(stripes.names))
    sized = np.abs(area) > 1e-12 * max(float(np.abs(area).max(initial=0.0)), 1e-300)
    return sized & (np.sign(area) != np.sign(turn[stripes.piece]))


@dataclass(frozen=True)
class Boundary:
    """The boundary edges of every piece: edges of one triangle only, in the triangles' direction.

    vt    : (b, 2) int  edge ends into Stripes.vt;  v : (b, 2) int  the same ends into Stripes.v
    piece : (b,) int
    """

    vt: np.ndarray
    v: np.ndarray
    piece: np.ndarray


def boundary_of(stripes: Stripes) -> Boundary:
    """The pieces' boundary edges (each piece has its own vt, so an edge of vt is one piece's)."""
    directed_vt = np.stack([stripes.tri_vt, np.roll(stripes.tri_vt, -1, axis=1)], axis=-1).reshape(-1, 2)
    directed_v = np.stack([stripes.tri_v, np.roll(stripes.tri_v, -1, axis=1)], axis=-1).reshape(-1, 2)
    m = max(len(stripes.vt), 1)
    code = np.sort(directed_vt, axis=1) @ np.array([m, 1], dtype=np.int64)
    _, inverse, counts = np.unique(code, return_inverse=True, return_counts=True)
    once = counts[inverse] == 1
    return Boundary(vt=directed_vt[once], v=directed_v[once], piece=np.repeat(stripes.piece, 3)[once])


def outline_loops(stripes: Stripes, boundary: Boundary) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Each piece's boundary walked into loops, by list ranking (pointer doubling, no loop per vertex).

    returns order (k,) vt indices loop by loop, loop_of (k,) the loop of each, piece_of_loop (l,),
    and simple_piece (pieces,) bool: True where the piece's boundary is one closed loop through each
    of its boundary vertices once (the loops are only walked where every vertex has one edge in, one out).
    """
    n_pieces = len(stripes.names)
    start, end = boundary.vt[:, 0], boundary.vt[:, 1]
    m = len(stripes.vt)
    out_deg = np.bincount(start, minlength=m)
    in_deg = np.bincount(end, minlength=m)
    pinched = (out_deg != 1) | (in_deg != 1)
    bad_piece = np.zeros(n_pieces, bool)
    bad_piece[boundary.piece[pinched[start] | pinched[end]]] = True
    keep = ~bad_piece[boundary.piece]
    start, end = start[keep], end[keep]
    nodes = np.unique(start)
    local = np.full(m, -1)
    local[nodes] = np.arange(len(nodes))
    succ = np.empty(len(nodes), np.int64)
    succ[local[start]] = local[end]
    # the loops are the cycles of succ: label each by its smallest member, by pointer doubling
    label, jump = np.arange(len(nodes)), succ.copy()
    for _ in range(max(1, int(math.ceil(math.log2(max(len(nodes), 2)))) + 1)):
        label = np.minimum(label, label[jump])
        jump = jump[jump]
    # rank along each loop: cut it before its smallest member, count steps to the cut
    head = label == np.arange(len(nodes))
    cut = succ.copy()
    last = head[succ]  # the node whose successor is its loop's head ends the walk
    cut[last] = np.flatnonzero(last)
    steps = (~last).astype(np.int64)
    for _ in range(max(1, int(math.ceil(math.log2(max(len(nodes), 2)))) + 1)):
        steps = steps + steps[cut]
        cut = cut[cut]
    _, loop_of = np.unique(label, return_inverse=True)
    walk = np.lexsort((-steps, loop_of))
    order, loop_of = nodes[walk], loop_of[walk]
    piece_of_node = np.zeros(m, np.int64)
    piece_of_node[boundary.vt[:, 0]] = boundary.piece
    n_loops = int(loop_of.max()) + 1 if len(loop_of) else 0
    piece_of_loop = np.zeros(n_loops, np.int64)
    piece_of_loop[loop_of] = piece_of_node[order]
    loops_per_piece = np.bincount(piece_of_loop, minlength=n_pieces)
    simple_piece = (loops_per_piece == 1) & ~bad_piece
    return order, loop_of, piece_of_loop, simple_piece


def outer_loops_only(stripes: Stripes, boundary: Boundary) -> Boundary:
    """The boundary with only each piece's loop of the most vertices (its outline, where the piece has
    holes: the shared checker reads no other loop); a piece whose boundary pinches keeps all of it."""
    order, loop_of, piece_of_loop, _ = outline_loops(stripes, boundary)
    if not len(order):
        return boundary
    size = np.bincount(loop_of)
    by_piece = np.lexsort((-size, piece_of_loop))  # each piece's largest loop first
    first = np.ones(len(by_piece), dtype=bool)
    first[1:] = piece_of_loop[by_piece][1:] != piece_of_loop[by_piece][:-1]
    outer = np.zeros(len(size), dtype=bool)
    outer[by_piece[first]] = True
    loop_at = np.full(len(stripes.vt), -1, dtype=np.int64)
    loop_at[order] = loop_of
    at = loop_at[boundary.vt[:, 0]]
    keep = (at < 0) | outer[np.maximum(at, 0)]
    return Boundary(boundary.vt[keep], boundary.v[keep], boundary.piece[keep])


def overlapping_pairs(polygons: np.ndarray, min_area: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pairs of polygons sharing more than ``min_area``: (i, j, area), i < j, through an STRtree."""
    import shapely

    if len(polygons) < 2:
        return np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0)
    i, j = shapely.STRtree(polygons).query(polygons, predicate="intersects")
    keep = i < j
    i, j = i[keep], j[keep]
    area = shapely.area(shapely.intersection(polygons[i], polygons[j])) if len(i) else np.zeros(0)
    big = area > min_area
    return i[big], j[big], area[big]


def outline_rings(points: np.ndarray, loop_of: np.ndarray) -> np.ndarray:
    """Shapely LinearRings of loops given point by point: points (k, 2), loop_of (k,) sorted, 0 to l - 1."""
    import shapely

    if not len(loop_of):
        return np.zeros(0, dtype=object)
    return np.asarray(shapely.linearrings(points, indices=loop_of), dtype=object)


# ----------------------------------------------------------------------------- seams


def seam_lengths(points: np.ndarray, boundary: Boundary, reach: float) -> tuple[np.ndarray, np.ndarray]:
    """The length of each piece's boundary that runs along another piece's boundary in 3D.

    points : (n, 3) float  the 3D vertices;  reach : how close an edge's midpoint must come to the
    other piece's boundary to count as lying on it.
    returns pairs (p, 2) int (a, b) and length (p,) float: the length of a's boundary edges whose
    midpoints lie on b's boundary. The sides of a seam run through the same points, so a seam
    sewn right has length[a, b] == length[b, a].
    """
    return seam_lengths_within(points, boundary, [reach])[0]


def seam_lengths_within(points: np.ndarray, boundary: Boundary, reaches: Sequence[float]
                        ) -> list[tuple[np.ndarray, np.ndarray]]:
    """seam_lengths for several reaches in one search: (pairs, length) for each reach, in order."""
    length = np.linalg.norm(points[boundary.v[:, 1]] - points[boundary.v[:, 0]], axis=1)
    return [_summed(boundary, length, at, other) for at, other in _edges_on_pieces(points, boundary, reaches)]


def _edges_on_pieces(points: np.ndarray, boundary: Boundary, reaches: Sequence[float]
                     ) -> list[tuple[np.ndarray, np.ndarray]]:
    """For each reach, (edge, other piece) (k,) each: every boundary edge whose midpoint lies within
    reach of another piece's boundary, once towards each such piece.

    The candidates come from one KD-tree over points placed along every boundary edge at most a
    median edge length apart, so each midpoint is searched only near itself, never all pairs.
    """
    from scipy.spatial import cKDTree

    none = (np.zeros(0, np.int64), np.zeros(0, np.int64))
    if not len(boundary.v):
        return [none for _ in reaches]
    a, b = points[boundary.v[:, 0]], points[boundary.v[:, 1]]
    length = np.linalg.norm(b - a, axis=1)
    middle = 0.5 * (a + b)
    widest = max(reaches)
    spacing = max(float(np.median(length)), widest, 1e-300)
    per_edge = np.maximum(1, np.ceil(length / spacing)).astype(np.int64)
    edge_of = np.repeat(np.arange(len(length)), per_edge)
    rank = np.arange(len(edge_of)) - np.repeat(np.cumsum(per_edge) - per_edge, per_edge)
    share = ((rank + 0.5) / per_edge[edge_of])[:, None]
    along = a[edge_of] + share * (b - a)[edge_of]
    # any point of an edge is within half a spacing of one of its points
    radius = 0.5 * spacing * (1 + 1e-9) + widest
    pairs = cKDTree(along).query_ball_point(middle, radius, return_sorted=False)
    counts = np.fromiter((len(p) for p in pairs), dtype=np.int64, count=len(pairs))
    if not counts.sum():
        return [none for _ in reaches]
    mine = np.repeat(np.arange(len(middle)), counts)
    other = edge_of[np.concatenate([np.asarray(p, dtype=np.int64) for p in pairs if len(p)])]
    keep = boundary.piece[mine] != boundary.piece[other]
    mine, other = mine[keep], other[keep]
    distance = points_to_segments(middle[mine], a[other], b[other])
    n_pieces = int(boundary.piece.max()) + 1
    out = []
    for reach in reaches:
        on = distance <= reach
        edge_piece = np.unique(mine[on] * n_pieces + boundary.piece[other[on]])
        out.append((edge_piece // n_pieces, edge_piece % n_pieces))
    return out


def _summed(boundary: Boundary, length: np.ndarray, at: np.ndarray, other: np.ndarray
            ) -> tuple[np.ndarray, np.ndarray]:
    """(pairs (p, 2), length (p,)): the lengths of the edges ``at`` summed by (their piece, ``other``)."""
    if not len(at):
        return np.zeros((0, 2), np.int64), np.zeros(0)
    n_pieces = int(boundary.piece.max()) + 1
    code, inverse = np.unique(boundary.piece[at] * n_pieces + other, return_inverse=True)
    return np.stack([code // n_pieces, code % n_pieces], axis=1), np.bincount(inverse, weights=length[at])


def seam_lengths_among_nearest(points: np.ndarray, boundary: Boundary, reach: float, nearest: int = 6
                               ) -> tuple[np.ndarray, np.ndarray]:
    """seam_lengths as a quicker proximity check measures them: an edge counts towards another piece
    only where it lies within reach of one of the ``nearest`` edges of that piece whose middles lie
    nearest its own middle (the shared acceptance checker looks at six). A long edge beside many
    short ones of its own piece is missed there, so a seam can measure unevenly that is even."""
    from scipy.spatial import cKDTree

    a, b = points[boundary.v[:, 0]], points[boundary.v[:, 1]]
    length = np.linalg.norm(b - a, axis=1)
    at, other = _edges_on_pieces(points, boundary, [reach])[0]  # (only those can lie that near)
    if not len(at):
        return _summed(boundary, length, at, other)
    middle = 0.5 * (a + b)
    by_piece = np.argsort(boundary.piece, kind="stable")
    start = np.searchsorted(boundary.piece[by_piece], np.arange(int(boundary.piece.max()) + 2))
    order = np.argsort(other, kind="stable")
    at, other = at[order], other[order]
    pieces, first = np.unique(other, return_index=True)
    counted = np.zeros(len(at), dtype=bool)
    for piece, span in zip(pieces.tolist(), np.split(np.arange(len(at)), first[1:]), strict=True):
        own = by_piece[start[piece]:start[piece + 1]]
        k = min(nearest, len(own))
        _, found = cKDTree(middle[own]).query(middle[at[span]], k=k)
        found = own[np.asarray(found).reshape(len(span), k)]
        distance = np.min([points_to_segments(middle[at[span]], a[found[:, j]], b[found[:, j]]) for j in range(k)],
                          axis=0)
        counted[span] = distance <= reach
    return _summed(boundary, length, at[counted], other[counted])


# ----------------------------------------------------------------------------- the pattern files


@dataclass(frozen=True)
class DxfLoops:
    """What the check reads of a DXF: its version ($ACADVER, "AC1009" is R12), $INSUNITS (None where
    absent), and the polylines of each kind of line, {"OUTLINE": [(k, 2) float, ...], "CUT": [...]},
    with whether each is closed."""

    version: str
    insunits: int | None
    loops: dict[str, list[np.ndarray]]
    closed: dict[str, list[bool]]


def _dxf_pairs(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """The (code, value) pairs of an ASCII DXF: codes (p,) int, values (p,) object (str)."""
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise InputError(path, f"cannot be read ({exc.strerror or exc})") from None
    if data.startswith(b"AutoCAD Binary DXF"):
        raise InputError(path, "a binary DXF; expected an ASCII DXF as flatten writes")
    lines = data.decode("utf-8", errors="replace").splitlines()
    if len(lines) % 2:
        lines.append("")  # a last code without a value: EOF
    try:
        codes = np.fromiter(map(int, lines[0::2]), dtype=np.int64, count=len(lines) // 2)
    except ValueError:
        bad = next(k for k, c in enumerate(lines[0::2]) if not c.strip().lstrip("-").isdigit())
        raise InputError(path, f"line {2 * bad + 1}: {lines[2 * bad][:40]!r} is not a DXF group code;"
                               " expected an ASCII DXF") from None
    return codes, np.array(lines[1::2], dtype=object)


def read_dxf_loops(path: Path) -> DxfLoops:
    """The OUTLINE and CUT polylines of a DXF, read straight from its group codes with NumPy.

    Layers are named (r2010, r12) or numbered (ASTM: 14 sew line = outline, 1 boundary = cut line);
    LWPOLYLINE and R12 POLYLINE/VERTEX entities, in the ENTITIES section or in blocks placed there
    by INSERT (moved, scaled and turned as the insert says). ezdxf reads every entity of the file
    into objects, 25 000 rulings and notches of a 1000-piece pattern too: 18 s against 0.3 s here.
    """
    codes, values = _dxf_pairs(path)
    zero = np.flatnonzero(codes == 0)
    if not len(zero) or "EOF" not in {str(v).strip() for v in values[zero[-3:]]}:
        raise InputError(path, "not a complete DXF (no EOF); expected an ASCII DXF as flatten writes")
    kind = np.char.strip(values[zero].astype(str)).astype(object)  # the type of every entity
    entity = np.cumsum(codes == 0) - 1  # the entity of every pair (-1: before the first)
    # the section of every entity: its name follows SECTION as code 2
    section_start = np.flatnonzero(kind == "SECTION")
    section_name = np.array([str(values[zero[k] + 1]).strip() if zero[k] + 1 < len(values) else ""
                             for k in section_start], dtype=object)
    section_of = np.searchsorted(section_start, np.arange(len(kind)), side="right") - 1
    in_section = np.where(section_of >= 0, section_name[np.maximum(section_of, 0)], "")

    def first_value(k: int, code: int, default: str = "") -> str:
        """The value of entity k's first pair of this code."""
        lo, hi = zero[k], zero[k + 1] if k + 1 < len(zero) else len(codes)
        hit = np.flatnonzero(codes[lo:hi] == code)
        return str(values[lo + hit[0]]).strip() if len(hit) else default

    header = np.flatnonzero((codes == 9) & (entity >= 0))
    names = {str(values[k]).strip(): k for k in header}
    version = str(values[names["$ACADVER"] + 1]).strip() if "$ACADVER" in names else ""
    insunits = None
    if "$INSUNITS" in names:
        try:
            insunits = int(str(values[names["$INSUNITS"] + 1]))
        except ValueError:
            insunits = None
    # polylines: LWPOLYLINE's own 10/20 pairs; an R12 POLYLINE's come from the VERTEX entities after it
    polyline = np.flatnonzero(((kind == "LWPOLYLINE") | (kind == "POLYLINE"))
                              & ((in_section == "ENTITIES") | (in_section == "BLOCKS")))
    last_polyline = np.full(len(kind), -1)
    last_polyline[polyline] = polyline
    last_polyline = np.maximum.accumulate(last_polyline)
    owner = np.where(kind == "LWPOLYLINE", np.arange(len(kind)), -1)
    owner = np.where((kind == "VERTEX") & (last_polyline >= 0), last_polyline, owner)
    pair_owner = np.where(entity >= 0, owner[np.maximum(entity, 0)], -1)
    xs, ys = (codes == 10) & (pair_owner >= 0), (codes == 20) & (pair_owner >= 0)
    if np.count_nonzero(xs) != np.count_nonzero(ys) or (pair_owner[xs] != pair_owner[ys]).any():
        raise InputError(path, "a polyline's vertices have x (code 10) without y (code 20); expected an ASCII DXF")
    try:
        xy = np.column_stack([values[xs].astype(float), values[ys].astype(float)])
    except ValueError:
        raise InputError(path, "a polyline vertex is not a number (codes 10, 20)") from None
    which = pair_owner[xs]
    cut = np.flatnonzero(np.diff(which)) + 1
    points = dict(zip(which[np.r_[0, cut]].tolist(), np.split(xy, cut), strict=True)) if len(which) else {}
    # blocks and where they are inserted
    block_start = np.flatnonzero(kind == "BLOCK")
    block_of = np.searchsorted(block_start, np.arange(len(kind)), side="right") - 1
    block_name = {k: first_value(int(b), 2) for k, b in enumerate(block_start)}
    layer_of = {int(k): first_value(int(k), 8).upper() for k in polyline}
    used = set(layer_of.values())
    layers = {"OUTLINE": "OUTLINE", "CUT": "CUT"} if "OUTLINE" in used or "14" not in used \
        else {"OUTLINE": "14", "CUT": "1"}
    kind_of = {v: k for k, v in layers.items()}
    loops: dict[str, list[np.ndarray]] = {"OUTLINE": [], "CUT": []}
    closed: dict[str, list[bool]] = {"OUTLINE": [], "CUT": []}

    def take(k: int, place: Any = None) -> None:
        line = kind_of.get(layer_of[k])
        if line is None:
            return
        xy = points.get(k, np.zeros((0, 2)))
        loops[line].append(xy if place is None else place(xy))
        closed[line].append(bool(int(first_value(k, 70, "0") or 0) & 1))

    for k in polyline:
        if in_section[k] == "ENTITIES":
            take(int(k))
    inserts = np.flatnonzero((kind == "INSERT") & (in_section == "ENTITIES"))
    members: dict[str, list[int]] = {}
    for k in polyline:  # a few per piece
        if in_section[k] == "BLOCKS" and block_of[k] >= 0:
            members.setdefault(block_name[int(block_of[k])], []).append(int(k))
    base = {block_name[k]: np.array([float(first_value(int(b), 10, "0")), float(first_value(int(b), 20, "0"))])
            for k, b in enumerate(block_start)}
    for k in inserts:  # one per piece in the ASTM flavour
        name = first_value(int(k), 2)
        at = np.array([float(first_value(int(k), 10, "0")), float(first_value(int(k), 20, "0"))])
        scale = np.array([float(first_value(int(k), 41, "1")), float(first_value(int(k), 42, "1"))])
        turn = math.radians(float(first_value(int(k), 50, "0")))
        rotation = np.array([[math.cos(turn), -math.sin(turn)], [math.sin(turn), math.cos(turn)]])
        origin = base.get(name, np.zeros(2))
        for member in members.get(name, []):
            take(member, lambda xy, o=origin, s=scale, r=rotation, a=at: ((xy - o) * s) @ r.T + a)
    return DxfLoops(version, insunits, loops, closed)


_SVG_LENGTH = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*(mm|cm|in|pt|pc|m)?\s*$")
_SVG_UNIT_MM = {"mm": 1.0, "cm": 10.0, "m": 1000.0, "in": 25.4, "pt": 25.4 / 72, "pc": 25.4 / 6}


def _svg_findings(path: Path, names: Sequence[str], units: Units) -> list[Finding]:
    try:
        root = ET.parse(path).getroot()
    except OSError as exc:
        raise InputError(path, f"cannot be read ({exc.strerror or exc})") from None
    except ET.ParseError as exc:
        raise InputError(path, f"not an SVG (XML: {exc})") from None
    width, height, box = root.get("width", ""), root.get("height", ""), root.get("viewBox", "")
    w, h = _SVG_LENGTH.match(width), _SVG_LENGTH.match(height)
    try:
        view = [float(x) for x in box.replace(",", " ").split()]
    except ValueError:
        view = []
    sized = bool(w and h and w.group(2) and h.group(2)) and len(view) == 4 and view[2] > 0 and view[3] > 0
    detail = f"width={width!r}, height={height!r}, viewBox={box!r}"
    if sized and w and h:
        # 1 user unit = 1 input unit: the physical size is the viewBox times the unit's size
        mm_w = float(w.group(1)) * _SVG_UNIT_MM[w.group(2)]
        mm_h = float(h.group(1)) * _SVG_UNIT_MM[h.group(2)]
        scale = UNIT_MM[units]
        sized = math.isclose(mm_w, view[2] * scale, rel_tol=1e-6) and math.isclose(mm_h, view[3] * scale, rel_tol=1e-6)
        detail += f"; 1 user unit = 1 {units.value}" if sized else f"; the viewBox is not in {units.value}"
    findings = [_verdict("svg-size", sized, f"SVG sized in real units with a matching viewBox ({detail})")]
    shapes = {"path", "polygon", "polyline", "rect", "circle", "ellipse", "line"}
    groups = {el.get("id"): el for el in root.iter() if el.tag.rsplit("}", 1)[-1] == "g" and el.get("id")}
    missing = [n for n in names
               if n not in groups or not any(c.tag.rsplit("}", 1)[-1] in shapes for c in groups[n].iter())]
    findings.append(_verdict("svg-pieces", not missing,
                             f"SVG has a group with a shape for every piece ({len(names) - len(missing)} of"
                             f" {len(names)}{'; missing: ' + ', '.join(missing[:5]) if missing else ''})"))
    return findings


# ----------------------------------------------------------------------------- the input surface


@dataclass(frozen=True)
class Reference:
    """The input surface as the check measures it.

    triangles : (t, 3, 3) float, or None for cross-sections (no triangulation)
    points    : (n, 3) float   points on the surface itself (grid points, mesh vertices)
    gap       : how far the triangles may lie from the surface (a grid's chords); 0 for meshes
    what      : what it is, for the lines of the check
    """

    triangles: np.ndarray | None
    points: np.ndarray
    gap: float
    what: str


def surface_reference(path: Path) -> Reference:
    """Read the input surface with the tool's own readers and triangulate it.

    Grids are triangulated cell by cell; their chord error is a grid's largest second difference
    along rows, columns and diagonals over 8 (the sagitta of a chord). Meshes are their own
    triangles; STEP faces carry their own mesh (OpenCASCADE's). Cross-sections have no triangulation.
    """
    from .readers import GridInput, MeshInput, StepInput, read_input

    data = read_input(path)
    if isinstance(data, GridInput):
        p = data.points
        nv, nu = p.shape[:2]
        idx = np.arange(nv * nu).reshape(nv, nu)
        a, b, c, d = idx[:-1, :-1], idx[:-1, 1:], idx[1:, 1:], idx[1:, :-1]
        tri = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)])
        steps = [p[2:] - 2 * p[1:-1] + p[:-2], p[:, 2:] - 2 * p[:, 1:-1] + p[:, :-2],
                 p[2:, 2:] - 2 * p[1:-1, 1:-1] + p[:-2, :-2]]
        gap = max((float(np.linalg.norm(s, axis=-1).max()) for s in steps if s.size), default=0.0) / 8
        flat = p.reshape(-1, 3)
        return Reference(flat[tri], flat, gap, f"the grid {nv} x {nu}, triangulated")
    if isinstance(data, MeshInput):
        # only vertices a face uses: a file's stray points are no part of the surface
        return Reference(data.vertices[data.faces], data.vertices[np.unique(data.faces)], 0.0,
                         f"the mesh's {len(data.faces)} triangles")
    if isinstance(data, StepInput):
        tri = np.concatenate([f.mesh_vertices[f.mesh_triangles] for f in data.faces])
        points = np.concatenate([f.mesh_vertices for f in data.faces])
        return Reference(tri, points, 0.0,
                         f"{len(data.faces)} STEP face(s) meshed by OpenCASCADE, {len(tri)} triangles")
    return Reference(None, data.points.reshape(-1, 3), 0.0, f"cross-sections ({data.kind})")


def sample_triangles(tri: np.ndarray, count: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """``count`` points spread over the triangles' area at random (uniform in area).

    tri : (t, 3, 3) float
    returns which (count,) int, the triangle of each point, and weights (count, 3) float, its
    barycentric coordinates (the points: ``einsum("ij,ijk->ik", weights, tri[which])``)
    """
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    total = float(area.sum())
    if count <= 0 or total <= 0:
        return np.zeros(0, np.int64), np.zeros((0, 3))
    which = np.searchsorted(np.cumsum(area) / total, rng.random(count), side="right").clip(0, len(tri) - 1)
    r1, r2 = rng.random(count), rng.random(count)
    s = np.sqrt(r1)
    return which, np.stack([1 - s, s * (1 - r2), s * r2], axis=1)


@dataclass(frozen=True)
class Distances:
    """Distances of one side's samples to the other side's triangles: ``largest`` over every point,
    ``mean`` over the uniform random ones only (an area-weighted mean, the paper's Eq. 4), ``points``."""

    largest: float
    mean: float
    points: int


def _distances(search: Any, tri: np.ndarray, fixed: np.ndarray, count: int, rng: np.random.Generator,
               settings: CheckSettings) -> Distances:
    """Distances from points on ``tri`` to the triangles behind ``search``: the fixed points (vertices),
    ``count`` random ones, then a few more around the farthest of those (a local search for the
    peak, which uniform samples miss by a little)."""
    which, weights = sample_triangles(tri, count, rng)
    d = search.distances(np.einsum("ij,ijk->ik", weights, tri[which]))
    largest = float(d.max(initial=0.0))
    mean = float(d.mean()) if len(d) else 0.0
    points = len(d) + len(fixed)
    if len(fixed):
        largest = max(largest, float(search.distances(fixed).max()))
    for radius in settings.refine_radii:
        if not len(d):
            break
        top = np.argsort(d)[-max(1, len(d) // settings.refine_share):]
        which = np.repeat(which[top], settings.refine_points)
        jitter = radius * (rng.random((len(which), 3)) - 0.5)
        weights = np.clip(np.repeat(weights[top], settings.refine_points, axis=0) + jitter, 0.0, None)
        weights /= weights.sum(axis=1, keepdims=True)
        d = search.distances(np.einsum("ij,ijk->ik", weights, tri[which]))
        largest = max(largest, float(d.max()))
        points += len(d)
    return Distances(largest, mean, points)


def _deviation_findings(stripes: Stripes, surface: Path, report: dict[str, Any], tolerance: float,
                        settings: CheckSettings, samples: int) -> list[Finding]:
    from .distance import TriangleSearch

    ref = surface_reference(surface)
    if ref.triangles is None:
        return [_info("deviation", f"deviation not measured: {surface.name} holds {ref.what}, no triangulated"
                                   " surface; pass --surface with a mesh of the same surface to measure it")]
    tri = ref.triangles
    tri = tri[np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1) > 0]
    stripes3d = stripes.triangles_3d()
    rng = np.random.default_rng(settings.seed)
    # the points of a grid or mesh lie on the surface itself; the random ones fill its cells
    to_stripes = _distances(TriangleSearch(stripes3d), tri, ref.points, samples, rng, settings)
    to_surface = _distances(TriangleSearch(tri), stripes3d, stripes.v[np.unique(stripes.tri_v)], samples, rng,
                            settings)
    limit = tolerance + ref.gap
    reserve = f" + {ref.gap:.3g} for the grid's own chords" if ref.gap > 0 else ""
    head = f"deviation from {surface.name} ({ref.what})"
    findings: list[Finding] = []
    if str(report.get("metric", "max")) == "mean":
        mean = to_stripes.mean
        findings.append(_verdict("deviation", mean <= limit, f"{head}: mean surface -> stripes {mean:.4g}"
                                                             f" within tolerance {tolerance:g}{reserve} (metric mean)"))
        findings.append(_info("deviation", f"max deviation: surface -> stripes {to_stripes.largest:.4g},"
                                                     f" stripes -> surface {to_surface.largest:.4g}"))
    else:
        for label, d in (("surface -> stripes", to_stripes), ("stripes -> surface", to_surface)):
            findings.append(_verdict("deviation", d.largest <= limit,
                                     f"{head}: {label} max {d.largest:.4g} (mean {d.mean:.4g}, {d.points} points)"
                                     f" within tolerance {tolerance:g}{reserve}"))
    measured = max(to_stripes.largest, to_surface.largest)
    reported = report["summary"].get("max_deviation")
    if isinstance(reported, int | float):
        slack = max(settings.report_relative * measured, settings.report_tolerance_share * tolerance, ref.gap)
        ok = abs(float(reported) - measured) <= slack
        findings.append(_verdict("report-deviation", ok,
                                 f"report's max_deviation {float(reported):.4g} agrees with the measured {measured:.4g}"
                                 f" (within {settings.report_relative:.0%} or {settings.report_tolerance_share:g} x"
                                 f" tolerance: {slack:.3g})"))
    else:
        findings.append(_verdict("report-deviation", False,
                                 f"report's summary.max_deviation is {reported!r}, not a number"))
    return findings


# ----------------------------------------------------------------------------- the whole check


def _units(report: dict[str, Any]) -> Units:
    try:
        return Units(str(report.get("units", "mm")))
    except ValueError:
        return Units.mm


def _flat_findings(stripes: Stripes, max_strain: float | None, settings: CheckSettings,
                   diagonal: float) -> list[Finding]:
    findings: list[Finding] = []
    if max_strain is None or max_strain <= 0:
        err = edge_errors(stripes, diagonal)
        worst = float(err.max())
        findings.append(_verdict("isometry", worst <= settings.edge_error,
                                 f"isometric: every flat edge keeps its 3D length (max relative error {worst:.2e},"
                                 f" limit {settings.edge_error:g})"))
    else:
        low, high = principal_stretches(stripes.triangles_3d(), stripes.flat_triangles())
        strain = np.maximum(high - 1.0, 1.0 - low)
        worst = float(strain.max())
        over = int(np.count_nonzero(strain > max_strain + settings.strain_slack))
        findings.append(_verdict("strain", not over, f"principal stretches within 1 +- {max_strain:g}"
                                                     f" (max strain {worst:.4g}, {over} triangles over)"))
    folded = folded_triangles(stripes)
    pieces = sorted({stripes.names[k] for k in stripes.piece[folded]})
    findings.append(_verdict("folds", not folded.any(),
                             f"no folded triangles ({int(folded.sum())} found"
                             f"{' in ' + ', '.join(pieces[:5]) if pieces else ''})"))
    return findings


def check_run(folder: str | Path, surface: str | Path | None = None, tolerance: float | None = None,
              max_strain: float | None = None, samples: int | None = None,
              settings: CheckSettings | None = None) -> list[Finding]:
    """Verify one run's folder; the findings in order (see the module's docstring).

    surface    : the input that was flattened; None: the report's ``input`` when that file exists
    tolerance  : the allowed deviation; None: the report's ``tolerance``
    max_strain : check principal stretches within 1 +- this instead of isometry (None or 0: isometry)
    samples    : random points on each side for the deviation; None: settings.samples

    Raises InputError when the folder, one of its files or the surface cannot be read.
    """
    settings = settings or CheckSettings()
    run = find_run(folder)
    report = read_report(run.report)
    stripes = read_stripes(run.obj)
    units = _units(report)
    findings: list[Finding] = [_info("files", f"{run.folder}: {len(stripes.names)} pieces,"
                                                        f" {len(stripes.tri_v)} triangles, units {units.value}")]
    if tolerance is None:
        reported_tolerance = report.get("tolerance")
        if not isinstance(reported_tolerance, int | float) or not reported_tolerance > 0:
            raise InputError(run.report, f"'tolerance' is {reported_tolerance!r}, not a positive number;"
                                         " pass -t T")
        tolerance = float(reported_tolerance)
    diagonal = float(np.linalg.norm(np.ptp(stripes.v, axis=0))) if len(stripes.v) else 1.0
    findings += _flat_findings(stripes, max_strain, settings, diagonal)

    boundary = boundary_of(stripes)
    found, polygons, flat_area = _outline_findings(stripes, boundary, settings)
    findings += found
    # outlines that come within a twentieth of the tolerance of each other are taken for a seam by
    # a check that samples (two sheets of a thin lip, overlapping patches): they too must agree
    exact = settings.seam_reach * diagonal
    sewn, near = seam_lengths_within(stripes.v, boundary, [exact, max(NEAR_SEAM_SHARE * tolerance, exact)])
    findings.append(_seam_finding(stripes.names, *sewn, settings, UNIT_MM[units]))
    findings.append(_seam_finding(stripes.names, *near, settings, UNIT_MM[units], near=True))
    if run.dxf is not None:
        findings += _dxf_findings(run.dxf, polygons, units, settings)
    else:
        findings.append(_info("dxf", f"{run.name}.dxf not written by the run (--format): not checked"))
    if run.svg is not None:
        findings += _svg_findings(run.svg, stripes.names, units)
    else:
        findings.append(_info("svg", f"{run.name}.svg not written by the run (--format): not checked"))

    # the report against the files
    findings += _report_findings(report, stripes, flat_area, settings)
    surface_path = Path(surface) if surface is not None else None
    if surface_path is None:
        named = report.get("input")
        if isinstance(named, str) and Path(named).is_file():
            surface_path = Path(named)
            findings.append(_info("deviation", f"surface: {named} (the report's input)"))
    if surface_path is None:
        findings.append(_info("deviation", "deviation not measured: no --surface given and the report's"
                                                     f" input {report.get('input')!r} is not found here"))
    else:
        findings += _deviation_findings(stripes, surface_path, report, tolerance, settings,
                                        settings.samples if samples is None else samples)
    return findings


def _outline_findings(stripes: Stripes, boundary: Boundary,
                      settings: CheckSettings) -> tuple[list[Finding], np.ndarray, np.ndarray]:
    """One simple loop per piece, and no two pieces sharing area on the sheet; with the pieces'
    polygons on the sheet (pieces,) object, and their flat areas (pieces,) float."""
    import shapely

    n = len(stripes.names)
    order, loop_of, piece_of_loop, one_loop = outline_loops(stripes, boundary)
    rings = outline_rings(stripes.vt[order], loop_of)
    simple = one_loop.copy()
    simple[piece_of_loop[~np.asarray(shapely.is_simple(rings), bool)]] = False
    bad = [stripes.names[k] for k in np.flatnonzero(~simple)]
    findings = [_verdict("outlines", not bad, f"every piece's outline is one simple polygon"
                                              f" ({len(bad)} not{': ' + ', '.join(bad[:5]) if bad else ''})")]
    polygons = np.full(n, None, dtype=object)
    first_loop = np.full(n, -1)
    first_loop[piece_of_loop[::-1]] = np.arange(len(piece_of_loop))[::-1]
    polygons[simple] = np.asarray(shapely.polygons(rings), dtype=object)[first_loop[simple]]
    flat = stripes.flat_triangles()
    for k in np.flatnonzero(~simple):  # a piece whose outline failed: the union of its own triangles
        polygons[k] = shapely.union_all(shapely.polygons(flat[stripes.piece == k]))
    flat_area = np.bincount(stripes.piece, weights=np.abs(signed_areas(flat)), minlength=n)
    i, j, shared = overlapping_pairs(polygons, settings.overlap_share * float(flat_area.sum()))
    pairs = [f"{stripes.names[a]}/{stripes.names[b]} {x:.3g}" for a, b, x in zip(i[:3], j[:3], shared[:3], strict=True)]
    findings.append(_verdict("overlaps", not len(i), f"no two pieces overlap on the sheet ({len(i)} overlapping"
                                                     f" pairs{': ' + ', '.join(pairs) if pairs else ''})"))
    return findings, polygons, flat_area


def _seam_finding(names: Sequence[str], pairs: np.ndarray, length: np.ndarray, settings: CheckSettings,
                  mm_per_unit: float, near: bool = False) -> Finding:
    check = "near-seams" if near else "seams"
    if not len(pairs):
        return _info(check, f"{check}: no two pieces' boundaries {'come near each other' if near else 'meet'} in 3D")
    n = len(names)
    code = pairs[:, 0] * n + pairs[:, 1]
    back = pairs[:, 1] * n + pairs[:, 0]
    order = np.argsort(code)
    at = np.searchsorted(code[order], back).clip(0, len(code) - 1)
    found = code[order][at] == back
    other = np.where(found, length[order][at], 0.0)
    limit = settings.seam_abs_mm / mm_per_unit + settings.seam_relative * np.maximum(length, other)
    excess = np.abs(length - other) - limit
    worst = int(np.argmax(excess))
    # each pair of pieces once: (a, b) with a < b, and (a, b) whose other side (b, a) is missing
    once = (pairs[:, 0] < pairs[:, 1]) | ~found
    failing = int(np.count_nonzero(once & (excess > 0)))
    a, b = names[pairs[worst, 0]], names[pairs[worst, 1]]
    what = ("outlines within a twentieth of the tolerance of each other of equal length on both sides"
            if near else "seams of equal length on both sides")
    return _verdict(check, failing == 0,
                    f"{what} ({int(once.sum())} shared boundaries, {failing} unequal;"
                    f" worst {a}/{b}: {length[worst]:.4f} vs {other[worst]:.4f}, limit {settings.seam_abs_mm:g} mm"
                    f" + {settings.seam_relative:.2%})")


def _dxf_findings(path: Path, pieces: np.ndarray, units: Units, settings: CheckSettings) -> list[Finding]:
    """The DXF against the pieces' polygons on the sheet, (pieces,) object."""
    import shapely
    from scipy.spatial import cKDTree

    from .options import UNIT_INSUNITS

    dxf = read_dxf_loops(path)
    loops, closed = dxf.loops, dxf.closed
    findings: list[Finding] = []
    if dxf.version <= "AC1009":  # R12 has no $INSUNITS: the report states the units
        findings.append(_info("dxf-units", f"DXF R12 has no $INSUNITS; units from the report: {units.value}"))
    else:
        code = dxf.insunits
        findings.append(_verdict("dxf-units", code == UNIT_INSUNITS[units],
                                 f"DXF $INSUNITS {code} is the report's units {units.value}"
                                 f" ({UNIT_INSUNITS[units]})"))
    outlines = [xy for xy, c in zip(loops["OUTLINE"], closed["OUTLINE"], strict=True) if c and len(xy) >= 3]
    count_ok = len(outlines) == len(pieces) and len(outlines) == len(loops["OUTLINE"])
    findings.append(_verdict("dxf-count", count_ok,
                             f"DXF has one closed OUTLINE polyline per piece ({len(outlines)} closed of"
                             f" {len(loops['OUTLINE'])}, {len(pieces)} pieces)"))
    if not outlines:
        return findings
    polygons = shapely.polygons([shapely.linearrings(xy) for xy in outlines])
    # each DXF outline is matched to the piece nearest its centre (the same piece twice: a mismatch),
    # then compared in area and in place: how far either outline strays from the other
    area = shapely.area(pieces)
    _, nearest = cKDTree(shapely.get_coordinates(shapely.centroid(pieces))).query(
        shapely.get_coordinates(shapely.centroid(polygons)))
    size = np.sqrt(np.maximum(area[nearest], 1e-300))
    resized = np.abs(shapely.area(polygons) - area[nearest]) / (size * size)
    moved = shapely.hausdorff_distance(polygons, pieces[nearest]) / size
    repeated = len(np.unique(nearest)) != len(nearest)
    worst_size, worst_move = float(resized.max()), float(moved.max())
    ok = not repeated and worst_move <= settings.dxf_match and worst_size <= settings.dxf_match
    findings.append(_verdict("dxf-outlines", ok,
                             f"DXF OUTLINE polylines are the flat pieces (areas within {worst_size:.2e}, outlines"
                             f" within {worst_move:.2e} of the piece's size, limit {settings.dxf_match:g}"
                             f"{'; two outlines on one piece' if repeated else ''})"))
    cuts = [xy for xy in loops["CUT"] if len(xy) >= 3]
    if not cuts:
        findings.append(_verdict("dxf-cut", False, "DXF has no CUT polylines around the outlines"))
        return findings
    cut_polygons = shapely.make_valid(shapely.polygons([shapely.linearrings(xy) for xy in cuts]))
    total = float(area.sum())
    reach = settings.dxf_match * math.sqrt(max(total, 1e-300))
    inside, holder = shapely.STRtree(shapely.buffer(cut_polygons, reach)).query(polygons, predicate="within")
    covered = np.zeros(len(polygons), bool)
    covered[inside] = True
    findings.append(_verdict("dxf-cut", bool(covered.all()) and len(cuts) == len(outlines),
                             f"every OUTLINE lies inside a CUT polyline ({int(covered.sum())} of {len(outlines)};"
                             f" {len(cuts)} CUT polylines)"))
    i, _, _ = overlapping_pairs(cut_polygons, settings.overlap_share * total)
    findings.append(_verdict("cut-overlaps", not len(i), f"no two CUT lines overlap on the sheet ({len(i)} pairs)"))
    return findings


def _report_findings(report: dict[str, Any], stripes: Stripes, flat_area: np.ndarray,
                     settings: CheckSettings) -> list[Finding]:
    summary, entries = report["summary"], report["stripes"]
    n = len(stripes.names)
    count = summary.get("stripe_count")
    findings = [_verdict("report-count", count == n, f"report's stripe_count {count} equals the pieces ({n})")]
    ids = [e.get("id") if isinstance(e, dict) else None for e in entries]
    missing = sorted(set(stripes.names) - set(ids), key=str)
    extra = sorted({str(x) for x in ids} - set(stripes.names))
    ok = len(ids) == n and not missing and not extra
    findings.append(_verdict("report-entries", ok,
                             f"report lists each piece once ({len(ids)} entries for {n} pieces"
                             f"{'; missing ' + ', '.join(missing[:5]) if missing else ''}"
                             f"{'; not in the OBJ ' + ', '.join(extra[:5]) if extra else ''})"))
    t3 = stripes.triangles_3d()
    area3 = np.bincount(stripes.piece, minlength=n,
                        weights=0.5 * np.linalg.norm(np.cross(t3[:, 1] - t3[:, 0], t3[:, 2] - t3[:, 0]), axis=1))
    index = {name: k for k, name in enumerate(stripes.names)}
    worst, where = 0.0, ""
    for entry in entries:  # one per piece: a few thousand at most
        k = index.get(str(entry.get("id"))) if isinstance(entry, dict) else None
        if k is None:
            continue
        for key, measured in (("area_3d", area3[k]), ("area_flat", flat_area[k])):
            value = entry.get(key)
            err = abs(float(value) - measured) / max(measured, 1e-300) if isinstance(value, int | float) else math.inf
            if err > worst:
                worst, where = err, f"; worst {entry['id']} {key} {value!r} vs {measured:.6g}"
    findings.append(_verdict("report-areas", worst <= settings.area_match,
                             f"report's areas agree with the pieces (within {worst:.2e}, limit"
                             f" {settings.area_match:g}{where if worst > settings.area_match else ''})"))
    return findings
