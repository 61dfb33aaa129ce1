"""Cut curves laid into a triangle mesh as chains of its edges, exactly.

Each curve is resampled, its samples projected onto the mesh, and the mesh is walked from sample
to sample along the plane through both that holds their mean normal. Every point where that
plane crosses an edge becomes a vertex (the edge and its two triangles split in their own
planes, so the surface does not move by a hair), and so does every sample; consecutive points
are then always joined by an edge, which is marked as a cut. A point within SNAP of the
tolerance from a vertex or an edge is taken onto it, so no sliver is made.

The mesh is edited in place through per-vertex triangle fans (built when first needed), so the
work grows with the curves' length, not with the mesh.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..distance import facet_normals

__all__ = ["CutMesh", "LaidCurve", "lay_curves", "lay_along", "edge_mask", "edge_set", "EdgeKeys", "SNAP", "CURVE_MARK"]

CURVE_MARK = "curve:"  # marks named so hold the edges of each laid curve
SNAP = 0.15  # of the tolerance: a cut point this close to a vertex or an edge is put on it
MAX_WALK = 20_000  # edges crossed between two samples before the walk counts as lost
MAX_HALVING = 8  # a lost walk is retried through the projected middle this many levels deep
RUN_ON = 2.0  # tolerances: an open curve's end this close to the boundary or a cut runs on to it
MIN_SAMPLES = 24  # along the shortest curve


class Lost(Exception):
    """The walk between two samples of a curve could not follow the surface."""

    def __init__(self, point: np.ndarray):
        super().__init__("lost")
        self.point = point


@dataclass
class LaidCurve:
    name: str
    path: np.ndarray  # (k,) vertex ids of the cut along the curve, in order (closed: first repeated last)
    closed: bool
    ends: tuple[str, str]  # for each end of an open curve: "boundary", "cut" or "inside" (a slit's tip)


@dataclass
class CutMesh:
    vertices: np.ndarray  # (n, 3)
    faces: np.ndarray  # (t, 3), oriented as the input
    cut: np.ndarray  # (t, 3) bool: edge k of each face (corner k to k + 1) lies on a cut
    marks: dict[str, np.ndarray]  # (t, 3) bool each: edge k lies on an edge so marked before the cuts
    curves: list[LaidCurve]
    parent: np.ndarray  # (t,) the input face each face lies in


def _key(a: int, b: int) -> tuple[int, int]:
    return (a, b) if a < b else (b, a)


class _Editable:
    """A triangle mesh split in place: triangles keep their orientation, edges carry labels."""

    def __init__(self, vertices: np.ndarray, faces: np.ndarray, labelled: dict[str, set[tuple[int, int]]]):
        self.v = np.array(vertices, dtype=float)
        self.f = np.array(faces, dtype=np.int64)
        self.nv, self.nf = len(self.v), len(self.f)
        self.parent = np.arange(self.nf, dtype=np.int64)
        order = np.argsort(self.f.reshape(-1), kind="stable")
        self._csr_faces = order // 3
        self._csr_start = np.searchsorted(self.f.reshape(-1)[order], np.arange(self.nv + 1))
        self._fans: dict[int, set[int]] = {}
        self.labelled = labelled  # "cut", "crease": sets of edges (sorted vertex pairs)

    # storage
    def point(self, w: int) -> np.ndarray:
        return self.v[w]

    def corners(self, face: int) -> tuple[int, int, int]:
        a, b, c = self.f[face]
        return int(a), int(b), int(c)

    def fan(self, w: int) -> set[int]:
        fan = self._fans.get(w)
        if fan is None:
            if w < len(self._csr_start) - 1:
                fan = {int(x) for x in self._csr_faces[self._csr_start[w]:self._csr_start[w + 1]]}
            else:
                fan = set()
            self._fans[w] = fan
        return fan

    def _add_vertex(self, p: np.ndarray) -> int:
        if self.nv == len(self.v):
            self.v = np.vstack([self.v, np.zeros_like(self.v)])
        self.v[self.nv] = p
        self.nv += 1
        self._fans[self.nv - 1] = set()
        return self.nv - 1

    def _set_face(self, face: int, tri: tuple[int, int, int]) -> None:
        for w in self.corners(face):
            self.fan(w).discard(face)
        self.f[face] = tri
        for w in tri:
            self.fan(w).add(face)

    def _add_face(self, tri: tuple[int, int, int], parent: int) -> int:
        if self.nf == len(self.f):
            self.f = np.vstack([self.f, np.zeros_like(self.f)])
            self.parent = np.concatenate([self.parent, np.zeros_like(self.parent)])
        face = self.nf
        self.nf += 1
        self.f[face] = tri
        self.parent[face] = parent
        for w in tri:
            self.fan(w).add(face)
        return face

    # edits
    def split_face(self, face: int, p: np.ndarray) -> int:
        a, b, c = self.corners(face)
        for w in (a, b, c):
            self.fan(w)
        x = self._add_vertex(p)
        self._set_face(face, (a, b, x))
        self._add_face((b, c, x), int(self.parent[face]))
        self._add_face((c, a, x), int(self.parent[face]))
        return x

    def split_edge(self, a: int, b: int, p: np.ndarray) -> int:
        faces = sorted(self.fan(a) & self.fan(b))
        for face in faces:
            for w in self.corners(face):
                self.fan(w)
        q = self._add_vertex(p)
        for face in faces:
            tri = self.corners(face)
            k = next(i for i in range(3) if {tri[i], tri[(i + 1) % 3]} == {a, b})
            s, t, o = tri[k], tri[(k + 1) % 3], tri[(k + 2) % 3]
            self._set_face(face, (s, q, o))
            self._add_face((q, t, o), int(self.parent[face]))
        edge = _key(a, b)
        for edges in self.labelled.values():
            if edge in edges:
                edges.discard(edge)
                edges.add(_key(a, q))
                edges.add(_key(q, b))
        return q

    def insert_on(self, face: int, p: np.ndarray, snap: float) -> int:
        """The vertex at p on face: a corner within snap, else a point of an edge within snap,
        else a new vertex inside the face."""
        tri = self.corners(face)
        pts = self.v[list(tri)]
        d = np.linalg.norm(pts - p, axis=1)
        k = int(np.argmin(d))
        if d[k] <= snap:
            return tri[k]
        best, where = np.inf, None
        for k in range(3):
            a, b = pts[k], pts[(k + 1) % 3]
            t = float(np.clip(np.dot(p - a, b - a) / max(float(np.dot(b - a, b - a)), 1e-300), 0.0, 1.0))
            foot = a + t * (b - a)
            gap = float(np.linalg.norm(p - foot))
            if gap < best:
                best, where = gap, (tri[k], tri[(k + 1) % 3], foot)
        if best <= snap and where is not None:
            a, b, foot = where
            for end in (a, b):  # the foot near a corner would leave an edge shorter than the snap
                if float(np.linalg.norm(self.v[end] - foot)) <= snap:
                    return end
            return self.split_edge(a, b, foot)
        n = np.cross(pts[1] - pts[0], pts[2] - pts[0])
        n /= max(float(np.linalg.norm(n)), 1e-300)
        return self.split_face(face, p - np.dot(p - pts[0], n) * n)

    def fan_normal(self, w: int) -> np.ndarray:
        total = np.zeros(3)
        for face in self.fan(w):
            p = self.v[list(self.corners(face))]
            total += np.cross(p[1] - p[0], p[2] - p[0])
        return total / max(float(np.linalg.norm(total)), 1e-300)

    def holding(self, w: int, target: np.ndarray, reach: float) -> int | None:
        """The face of w's fan nearest the target point, if within reach of it."""
        from ..distance import closest_points_on_triangles

        faces = sorted(self.fan(w))
        if not faces:
            return None
        p = self.v[self.f[faces]]
        foot = closest_points_on_triangles(np.repeat(target[None, :], len(faces), axis=0), p[:, 0], p[:, 1], p[:, 2])
        gap = np.linalg.norm(foot - target, axis=1)
        k = int(np.argmin(gap))
        return faces[k] if gap[k] <= reach else None

    def boundary_edges(self) -> np.ndarray:
        f = self.f[:self.nf]
        e = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
        keys, counts = np.unique(e[:, 0] * (self.nv + 1) + e[:, 1], return_counts=True)
        once = keys[counts == 1]
        return np.column_stack([once // (self.nv + 1), once % (self.nv + 1)])

    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        return self.v[:self.nv].copy(), self.f[:self.nf].copy()


def _walk(mesh: _Editable, w: int, target: np.ndarray, normal: np.ndarray, snap: float, flat: float,
          cut: set[tuple[int, int]], goal: int | None = None) -> list[int]:
    """Cut edges from vertex w to the target point along the surface (to the vertex goal itself
    where given: a curve's closing point, an end run on to a cut): the vertices passed, the one
    reached last. A walk that gets lost takes its cut edges back (Lost)."""
    trail = [w]
    try:
        _walk_on(mesh, trail, target, normal, snap, flat, cut, goal)
    except Lost:
        for x, y in zip(trail[:-1], trail[1:], strict=True):
            cut.discard(_key(x, y))
        raise
    return trail[1:]


def _walk_on(mesh: _Editable, trail: list[int], target: np.ndarray, normal: np.ndarray, snap: float, flat: float,
             cut: set[tuple[int, int]], goal: int | None) -> None:
    w = trail[-1]
    start = mesh.point(w).copy()
    d = target - start
    reach = float(np.linalg.norm(d))
    if w == goal or (goal is None and reach <= snap):
        return
    d /= reach
    m = np.cross(d, normal)
    if float(np.linalg.norm(m)) < 1e-9:
        m = np.cross(d, mesh.fan_normal(w))
    m /= max(float(np.linalg.norm(m)), 1e-300)
    for _ in range(MAX_WALK):
        here = mesh.point(w)
        if goal is not None:
            if any(goal in mesh.corners(face) for face in mesh.fan(w)):  # one edge away
                cut.add(_key(w, goal))
                trail.append(goal)
                return
        elif float(np.linalg.norm(target - here)) <= snap:
            return
        face = None if goal is not None else mesh.holding(w, target, max(flat, 0.5 * snap))
        if face is not None:
            x = mesh.insert_on(face, target, snap)
            if x != w:
                cut.add(_key(w, x))
                trail.append(x)
            return
        best, step = -np.inf, None
        advance_here = float(np.dot(here - start, d))
        for face in sorted(mesh.fan(w)):
            tri = mesh.corners(face)
            k = tri.index(w)
            a, b = tri[(k + 1) % 3], tri[(k + 2) % 3]
            pa, pb = mesh.point(a), mesh.point(b)
            sa, sb = float(np.dot(pa - start, m)), float(np.dot(pb - start, m))
            options: list[tuple[np.ndarray, int | None, tuple[int, int] | None]] = []
            if abs(sa) <= snap:
                options.append((pa, a, None))
            if abs(sb) <= snap:
                options.append((pb, b, None))
            if (sa > snap and sb < -snap) or (sa < -snap and sb > snap):
                options.append((pa + (pb - pa) * (sa / (sa - sb)), None, (a, b)))
            for point, vertex, edge in options:
                gone = point - here
                length = float(np.linalg.norm(gone))
                if length <= 0 or float(np.dot(point - start, d)) <= advance_here:
                    continue
                cosine = float(np.dot(gone, d)) / length
                if cosine > best:
                    best, step = cosine, (point, vertex, edge)
        if step is None or best <= 0.0:
            raise Lost(here.copy())
        point, vertex, edge = step
        if float(np.dot(point - start, d)) > reach + snap:  # passed the target without meeting its face
            raise Lost(here.copy())
        x = vertex if vertex is not None else mesh.split_edge(edge[0], edge[1], point)  # type: ignore[index]
        cut.add(_key(w, x))
        trail.append(x)
        w = x
    raise Lost(mesh.point(w).copy())


def _project(mesh: _Editable, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(distance, face, closest point) of each point on the current mesh."""
    import igl

    v, f = mesh.arrays()
    sq, face, closest = igl.point_mesh_squared_distance(np.ascontiguousarray(points, dtype=float), v,
                                                         np.ascontiguousarray(f, dtype=np.int64))
    return np.sqrt(np.maximum(sq, 0.0)), face.astype(np.int64), closest


def _resample(points: np.ndarray, closed: bool, spacing: float) -> np.ndarray:
    """Points along the polyline (closed: back to the first, not repeated) at most spacing apart,
    keeping every given point."""
    p = np.vstack([points, points[:1]]) if closed else points
    out = [p[:1]]
    for a, b in zip(p[:-1], p[1:], strict=True):
        n = max(1, int(np.ceil(np.linalg.norm(b - a) / spacing)))
        t = np.arange(1, n + 1)[:, None] / n
        out.append(a + t * (b - a))
    dense = np.vstack(out)
    return dense[:-1] if closed else dense


def _segment_feet(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    ab = b - a
    t = np.clip(np.einsum("ij,ij->i", p - a, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300), 0, 1)
    foot = a + t[:, None] * ab
    return np.linalg.norm(foot - p, axis=1), foot


def lay_curves(vertices: np.ndarray, faces: np.ndarray, marks: dict[str, np.ndarray], curves: list,
               tolerance: float, spacing: float, reach: float, where: str,
               stops: np.ndarray | None = None) -> CutMesh:
    """Every curve laid into the mesh as a chain of cut edges.

    marks: name -> (t, 3) bool, edges of the input that stay marked (creases, rulings), split with the mesh
    spacing: the longest step between samples along a curve; reach: an open curve's end this
    close to the boundary or to a cut laid before runs on to it (or to one of the stops (k, 2),
    edges given by their vertices); where: the cut file, for errors.
    """
    from ..errors import InputError

    marked = {name: edge_set(faces, mask) for name, mask in marks.items()}
    cut: set[tuple[int, int]] = set()
    mesh = _Editable(vertices, faces, {"cut": cut, **marked})
    snap = SNAP * tolerance
    flat = 1e-7 * float(np.linalg.norm(np.ptp(vertices, axis=0))) + 1e-12
    laid: list[LaidCurve] = []
    for curve in sorted(curves, key=lambda c: (not c.closed, -c.length)):  # loops first, then longest
        samples = _resample(curve.points, curve.closed, spacing)
        _, face, on = _project(mesh, samples)
        ends = ("closed", "closed")
        anchors: list[int | None] = [None, None]
        if not curve.closed:
            on, ends, anchors = _run_on(mesh, on, cut, reach, snap, stops)
            _, face, on = _project(mesh, on)
        normals = facet_normals(mesh.v, mesh.f[face])
        path = [anchors[0] if anchors[0] is not None else mesh.insert_on(int(face[0]), on[0], snap)]
        targets = list(range(1, len(on))) + ([0] if curve.closed else [])
        for k in targets:
            goal = path[0] if (curve.closed and k == 0) else anchors[1] if k == len(on) - 1 else None
            point = mesh.point(goal) if goal is not None else on[k]
            try:
                passed = _walk_halving(mesh, path[-1], point, normals[k], snap, flat, cut, MAX_HALVING, goal)
            except Lost as lost:
                at = ", ".join(f"{c:.4g}" for c in lost.point)
                raise InputError(where, f"curve {curve.name}: could not be laid along the surface near "
                                        f"({at}) (does it leave the surface or cross a hole?)") from None
            path += passed
        if not curve.closed:
            path = _trim_overshoot(mesh, path, cut, reach)
        laid.append(LaidCurve(curve.name, np.array(path, dtype=np.int64), curve.closed, ends))
        # the curve's own edges, kept through later splits (a crossing curve): which cut is which
        mesh.labelled[CURVE_MARK + curve.name] = {_key(x, y) for x, y in zip(path[:-1], path[1:], strict=True)}
        marked[CURVE_MARK + curve.name] = mesh.labelled[CURVE_MARK + curve.name]
    v, f = mesh.arrays()
    return CutMesh(v, f, edge_mask(f, cut), {name: edge_mask(f, e) for name, e in marked.items()}, laid,
                   mesh.parent[:mesh.nf].copy())


def lay_along(vertices: np.ndarray, faces: np.ndarray, marks: dict[str, np.ndarray], curves: list,
              tolerance: float) -> CutMesh:
    """lay_curves with the samples half a median edge apart (at least MIN_SAMPLES on the shortest
    curve, never closer than a fifth of the tolerance) and open ends run on within RUN_ON tolerances."""
    edge = np.linalg.norm(vertices[np.roll(faces, -1, axis=1)] - vertices[faces], axis=2)
    spacing = min(0.5 * float(np.median(edge)), min(c.length for c in curves) / MIN_SAMPLES)
    spacing = max(spacing, max(c.length for c in curves) / 20_000, 0.2 * tolerance)
    return lay_curves(vertices, faces, marks, curves, tolerance, spacing, RUN_ON * tolerance, curves[0].source)


def _trim_overshoot(mesh: _Editable, path: list[int], cut: set[tuple[int, int]], reach: float) -> list[int]:
    """An open curve that runs a little past the cut or boundary it ends on (within reach of its end,
    then back to it) ends where it first meets that cut instead: the stub beyond would be a dart."""
    own = {_key(x, y) for x, y in zip(path[:-1], path[1:], strict=True)}
    met = {w for edge in cut - own for w in edge} | set(mesh.boundary_edges().ravel().tolist())
    for forward in (False, True):
        walk = path if forward else path[::-1]
        travelled = 0.0
        for k in range(1, len(walk) - 1):
            travelled += float(np.linalg.norm(mesh.point(walk[k]) - mesh.point(walk[k - 1])))
            if travelled > 2 * reach:
                break
            if walk[k] in met and walk[0] in met:  # met at k, the end beyond it is on a cut too: a stub
                for x, y in zip(walk[:k], walk[1:k + 1], strict=True):
                    cut.discard(_key(x, y))
                walk = walk[k:]
                break
        path = walk if forward else walk[::-1]
    return path


def _walk_halving(mesh: _Editable, w: int, target: np.ndarray, normal: np.ndarray, snap: float, flat: float,
                  cut: set[tuple[int, int]], depth: int, goal: int | None = None) -> list[int]:
    try:
        return _walk(mesh, w, target, normal, snap, flat, cut, goal)
    except Lost:
        if depth <= 0:
            raise
    _, face, middle = _project(mesh, 0.5 * (mesh.point(w) + target)[None, :])
    mid_normal = facet_normals(mesh.v, mesh.f[face])[0]
    first = _walk_halving(mesh, w, middle[0], mid_normal, snap, flat, cut, depth - 1)
    return first + _walk_halving(mesh, first[-1] if first else w, target, normal, snap, flat, cut, depth - 1, goal)


def _run_on(mesh: _Editable, on: np.ndarray, cut: set[tuple[int, int]], reach: float, snap: float,
            stops: np.ndarray | None = None) -> tuple[np.ndarray, tuple[str, str], list[int | None]]:
    """An open curve's samples with each end run on to the boundary, a cut or a stop within reach:
    (the samples, what each end met, the vertex it ends on there: a corner within snap of the
    nearest point, else that point made a vertex of its edge)."""
    boundary = mesh.boundary_edges()
    if stops is not None and len(stops):
        boundary = np.vstack([boundary, _current_edges(mesh, np.asarray(stops, dtype=np.int64))])
    cuts = np.array(sorted(cut), dtype=np.int64).reshape(-1, 2)
    ends: list[str] = []
    anchors: list[int | None] = []
    for side in (0, -1):
        end = on[side][None, :]
        found, kind = None, "inside"
        for edges, name in ((cuts, "cut"), (boundary, "boundary")):
            if len(edges) == 0:
                continue
            gap, foot = _segment_feet(np.repeat(end, len(edges), axis=0), mesh.v[edges[:, 0]], mesh.v[edges[:, 1]])
            k = int(np.argmin(gap))
            if gap[k] <= reach and (found is None or gap[k] < found[0]):
                found, kind = (float(gap[k]), foot[k], int(edges[k, 0]), int(edges[k, 1])), name
        ends.append(kind)
        if found is None:
            anchors.append(None)
            continue
        _, foot, a, b = found
        if float(np.linalg.norm(mesh.point(a) - foot)) <= snap:
            anchor = a
        elif float(np.linalg.norm(mesh.point(b) - foot)) <= snap:
            anchor = b
        else:
            anchor = mesh.split_edge(a, b, foot)
        anchors.append(anchor)
        point = mesh.point(anchor)[None, :]
        on = np.vstack([point, on]) if side == 0 else np.vstack([on, point])
    return on, (ends[0], ends[1]), anchors


def _current_edges(mesh: _Editable, edges: np.ndarray) -> np.ndarray:
    """Edges given by their end vertices, as they are now: an edge split since is its pieces."""
    out = []
    for a, b in edges:
        a, b = int(a), int(b)
        if mesh.fan(a) & mesh.fan(b):
            out.append((a, b))
            continue
        # split since: the chain of vertices on the segment a-b
        pa, pb = mesh.point(a), mesh.point(b)
        d = pb - pa
        length2 = float(np.dot(d, d)) or 1.0
        chain, w, guard = [a], a, 0
        while w != b and guard < 10_000:
            guard += 1
            best, step = None, -1.0
            for face in mesh.fan(w):
                for x in mesh.corners(face):
                    if x == w:
                        continue
                    t = float(np.dot(mesh.point(x) - pa, d)) / length2
                    off = float(np.linalg.norm(mesh.point(x) - pa - t * d))
                    here = float(np.dot(mesh.point(w) - pa, d)) / length2
                    on_segment = here + 1e-12 < t <= 1 + 1e-9 and off <= 1e-9 * np.sqrt(length2)
                    if on_segment and (best is None or t < step):
                        best, step = x, t
            if best is None:
                break
            chain.append(best)
            w = best
        out += list(zip(chain[:-1], chain[1:], strict=True))
    return np.array(out, dtype=np.int64).reshape(-1, 2)


class EdgeKeys:
    """A set of edges (sorted vertex pairs of a mesh of n vertices) for vectorised membership tests."""

    def __init__(self, edges: set[tuple[int, int]] | np.ndarray, n: int):
        pairs = np.array(sorted(edges) if isinstance(edges, set) else edges, dtype=np.int64).reshape(-1, 2)
        self.n = int(max(n, int(pairs.max()) + 1 if len(pairs) else 0))
        self.keys = np.sort(np.minimum(pairs[:, 0], pairs[:, 1]) * self.n + np.maximum(pairs[:, 0], pairs[:, 1]))

    def contains(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """bool, shaped as a: whether each edge a-b (either way) is in the set."""
        a, b = np.asarray(a, dtype=np.int64), np.asarray(b, dtype=np.int64)
        if not len(self.keys):
            return np.zeros(a.shape, dtype=bool)
        k = np.minimum(a, b) * self.n + np.maximum(a, b)
        pos = np.clip(np.searchsorted(self.keys, k), 0, len(self.keys) - 1)
        return self.keys[pos] == k

    def __contains__(self, edge: tuple[int, int]) -> bool:
        return bool(self.contains(np.array([edge[0]]), np.array([edge[1]]))[0])


def edge_mask(faces: np.ndarray, edges: set[tuple[int, int]]) -> np.ndarray:
    """(t, 3) bool: which edges of the faces (corner k to k + 1) are in the set of sorted vertex pairs."""
    if not edges:
        return np.zeros(faces.shape, dtype=bool)
    return EdgeKeys(edges, int(faces.max()) + 1).contains(faces, np.roll(faces, -1, axis=1))


def edge_set(faces: np.ndarray, mask: np.ndarray) -> set[tuple[int, int]]:
    """The edges edge_mask marks, as sorted vertex pairs."""
    face, corner = np.nonzero(mask)
    a, b = faces[face, corner], faces[face, (corner + 1) % 3]
    return set(zip(np.minimum(a, b).tolist(), np.maximum(a, b).tolist(), strict=True))
