"""Level sets of a harmonic field as directrices: a body without branches striped from one end to
the other by loops that follow its shape, a bent limb or a blob with no axis as well as a straight
tube.

A part qualifies when it is a sphere (closed, genus 0: the field runs between the two ends of its
longest shortest path), a disk (one rim: from the rim to the point farthest from it) or a sleeve
(two rims: from one to the other). The field is harmonic with positive edge weights, so it has
no maximum or minimum inside (the discrete maximum principle); on those three shapes a critical
point inside would have to be a saddle, and the Euler characteristic leaves room for none: every
level set is one loop, and consecutive loops bound a band. Levels are scaled to length (the
field times its seam path's length), so widths compare with the tolerance as on any surface.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix, csr_matrix
from scipy.sparse.csgraph import dijkstra

from .directrices import SectionSurface, Track
from .edges import edge_graph, rims
from .slicing import MeshSlicer, mesh_components

__all__ = ["FieldEnds", "FieldSurface", "body_ends", "harmonic_field", "field_surfaces"]

PROFILE = 48  # levels at which a field's sections are counted and their centroids tracked
# A dead-end branch (a leg, an ear, a horn) holds the field almost constant: its loops run down it and back
# up. Where the field's gradient is under STILL_GRADIENT of its median over more than STILL_SHARE of the
# area, the part has such branches and gets no field (measured: bodies without branches 0.0000-0.0001,
# four-legged animals, hands, a bunny's ears 0.034-0.30).
STILL_GRADIENT = 0.1
STILL_SHARE = 0.02
MAX_VERTICES = 600_000  # a part above this is not given a field (its sparse solve would dominate the run)


@dataclass
class FieldEnds:
    """Where a part's field is 0 (low) and 1 (high): vertex ids; a rim's ids in order along it."""

    low: np.ndarray
    high: np.ndarray
    low_rim: bool
    high_rim: bool
    shape: str  # sphere | disk | sleeve


def body_ends(v: np.ndarray, f: np.ndarray) -> FieldEnds | None:
    """The ends of one connected part's field, or None where the part is no sphere, disk or sleeve
    (a handle, more rims, a non-manifold edge)."""
    n_used = len(np.unique(f))
    a = np.sort(np.column_stack([f.reshape(-1), np.roll(f, -1, axis=1).reshape(-1)]), axis=1)
    _, counts = np.unique(a[:, 0] * (len(v) + 1) + a[:, 1], return_counts=True)
    if counts.max() > 2:
        return None
    loops = rims(f, len(v))
    if sum(len(r) for r in loops) != int((counts == 1).sum()):
        return None  # an open chain: the boundary pinches at a vertex
    euler = n_used - len(counts) + len(f)
    genus2 = 2 - euler - len(loops)
    if genus2 != 0 or len(loops) > 2:
        return None
    graph = edge_graph(v, f)
    if len(loops) == 2:
        return FieldEnds(loops[0], loops[1], True, True, "sleeve")
    if len(loops) == 1:
        dist = dijkstra(graph, directed=False, indices=loops[0], min_only=True)
        dist[~np.isfinite(dist)] = -1.0
        return FieldEnds(loops[0], np.array([int(np.argmax(dist))]), True, False, "disk")
    start = int(f[0, 0])
    d0 = dijkstra(graph, directed=False, indices=start)
    d0[~np.isfinite(d0)] = -1.0
    a_end = int(np.argmax(d0))
    d1 = dijkstra(graph, directed=False, indices=a_end)
    d1[~np.isfinite(d1)] = -1.0
    return FieldEnds(np.array([a_end]), np.array([int(np.argmax(d1))]), False, False, "sphere")


def still_share(v: np.ndarray, f: np.ndarray, field: np.ndarray) -> float:
    """The share of the area of the faces f where the field's gradient is under STILL_GRADIENT of its
    area-weighted median: the dead-end branches of a part."""
    p = v[f]
    normal = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    double_area = np.linalg.norm(normal, axis=1)
    normal /= np.maximum(double_area, 1e-300)[:, None]
    gradient = np.zeros((len(f), 3))
    for k in range(3):  # the gradient of a linear function over a triangle: its corner values times n x (opposite edge)
        gradient += field[f[:, k], None] * np.cross(normal, p[:, (k + 2) % 3] - p[:, (k + 1) % 3])
    size = np.linalg.norm(gradient, axis=1) / np.maximum(double_area, 1e-300)
    order = np.argsort(size)
    weight = np.cumsum(double_area[order])
    median = size[order][np.searchsorted(weight, 0.5 * weight[-1])]
    return float(double_area[size < STILL_GRADIENT * median].sum() / max(weight[-1], 1e-300))


def harmonic_field(v: np.ndarray, f: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """(n,) the solution of the Laplace equation with cotangent weights, clamped positive (so the
    maximum principle holds on any triangulation), 0 on `low`, 1 on `high`. Vertices no face uses
    get 0."""
    from scipy.sparse.linalg import spsolve

    n = len(v)
    p = v[f]
    weights = []
    rows, cols = [], []
    for k in range(3):  # the angle at corner k lies opposite edge (k+1, k+2)
        i, j = f[:, (k + 1) % 3], f[:, (k + 2) % 3]
        e1, e2 = p[:, (k + 1) % 3] - p[:, k], p[:, (k + 2) % 3] - p[:, k]
        cot = np.einsum("ij,ij->i", e1, e2) / np.maximum(np.linalg.norm(np.cross(e1, e2), axis=1), 1e-300)
        weights.append(0.5 * cot)
        rows.append(i)
        cols.append(j)
    w = np.concatenate(weights)
    i, j = np.concatenate(rows), np.concatenate(cols)
    w = np.maximum(w, 1e-3 * max(float(np.abs(w).mean()), 1e-300))
    sym = coo_matrix((np.concatenate([w, w]), (np.concatenate([i, j]), np.concatenate([j, i]))), shape=(n, n)).tocsr()
    degree = np.asarray(sym.sum(axis=1)).ravel()
    fixed = np.zeros(n, dtype=bool)
    value = np.zeros(n)
    fixed[low] = True
    fixed[high] = True
    value[high] = 1.0
    used = np.zeros(n, dtype=bool)
    used[f.reshape(-1)] = True
    free = np.flatnonzero(used & ~fixed)
    if len(free) == 0:
        return value
    # L x = 0 on the free vertices: (D - W)_ff x_f = W_fb x_b
    w_ff = sym[free][:, free]
    rhs = sym[free] @ value
    system = (coo_matrix((degree[free], (np.arange(len(free)), np.arange(len(free)))), shape=(len(free),) * 2)
              - w_ff).tocsc()
    value[free] = np.clip(spsolve(system, rhs), 0.0, 1.0)
    return value


def spread_by_area(v: np.ndarray, f: np.ndarray, field: np.ndarray, ends: FieldEnds) -> np.ndarray:
    """The field made to rise with the area it has passed (0 on the low end, 1 on the high end): the
    same level sets, spaced evenly over the surface. Near a point end a harmonic field rises like
    the logarithm of the distance, so most of a disk would lie at levels near 0."""
    p = v[f]
    area = 0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1)
    at_vertex = np.bincount(f.reshape(-1), weights=np.repeat(area / 3, 3), minlength=len(v))
    used = np.unique(f)
    order = used[np.argsort(field[used], kind="stable")]
    passed = np.cumsum(at_vertex[order]) - 0.5 * at_vertex[order]
    out = np.zeros(len(v))
    out[order] = passed / max(float(passed[-1] + 0.5 * at_vertex[order[-1]]), 1e-300)
    out[ends.low] = 0.0
    out[ends.high] = 1.0
    return out


class FieldSurface(SectionSurface):
    """A part's level sets of its field as directrices, each loop starting where the seam path (a
    shortest path from the low end to the high end) crosses it, all running the same way round
    (the faces' winding), so consecutive directrices correspond."""

    def __init__(self, slicer: MeshSlicer, track: Track, seam_path: np.ndarray, spacing: float, gap: float = 0.0):
        self._seam_points = slicer.vertices[seam_path]
        self._seam_levels = slicer.h[seam_path]
        super().__init__(slicer, track, np.array([1.0, 0.0, 0.0]), spacing, gap=gap)

    def _seam_point(self, level: float) -> np.ndarray:
        h, p = self._seam_levels, self._seam_points
        up = np.flatnonzero((h[:-1] <= level) & (h[1:] > level))
        if len(up) == 0:
            return p[int(np.argmin(np.abs(h - level)))]
        k = int(up[0])
        t = (level - h[k]) / (h[k + 1] - h[k])
        return p[k] + t * (p[k + 1] - p[k])

    def _curve(self, level: float) -> np.ndarray:
        tr = self.track
        span = tr.hi - tr.lo
        pole = self._pole(level)
        if pole is not None:
            return pole
        inside = min(max(level, tr.lo + 1e-9 * span), tr.hi - 1e-9 * span)
        section = self._pick(inside)
        if section is None or not section.closed:
            return tr.expected_centroid(level)[None, :]
        loop = section.points
        start = int(np.argmin(np.linalg.norm(loop - self._seam_point(inside), axis=1)))
        ring = np.roll(loop, -start, axis=0)
        return np.vstack([ring, ring[:1]])


def _seam_path(graph: csr_matrix, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """Vertex ids of a shortest path along edges from the low end to the high end."""
    dist, pred, source = dijkstra(graph, directed=False, indices=low, min_only=True, return_predecessors=True)
    target = int(high[np.argmin(dist[high])])
    path = [target]
    while pred[path[-1]] >= 0:
        path.append(int(pred[path[-1]]))
    return np.array(path[::-1])


def field_surfaces(v: np.ndarray, f: np.ndarray, spacing: float, gap: float, whole: bool = True
                   ) -> list[tuple[FieldSurface, FieldEnds, int]] | None:
    """One FieldSurface per connected part of the mesh, or None when a part does not qualify (its
    shape, its size, dead-end branches, or a level with more than one loop, which the field can
    still have on a triangulation too poor for the maximum principle to mean much).
    whole: the parts are whole bodies, refused where they have dead-end branches; else regions
    already cut at their branches (branches.py)."""
    n_comp, vertex_comp, face_comp = mesh_components(len(v), f)
    out = []
    heights = np.zeros(len(v))
    parts = []
    for comp in range(n_comp):
        fc = f[face_comp == comp]
        if len(np.unique(fc)) > MAX_VERTICES:
            return None
        ends = body_ends(v, fc)
        if ends is None:
            return None
        field = harmonic_field(v, fc, ends.low, ends.high)
        if whole and still_share(v, fc, field) > STILL_SHARE:
            return None
        field = spread_by_area(v, fc, field, ends)
        graph = edge_graph(v, fc)
        path = _seam_path(graph, ends.low, ends.high)
        length = float(np.linalg.norm(np.diff(v[path], axis=0), axis=1).sum())
        on = vertex_comp == comp
        heights[on] = field[on] * length
        parts.append((comp, ends, path, length))
    for comp, ends, path, length in parts:
        # a slicer of its own: the parts' levels overlap, and a section should look at one part's faces only
        faces = f[face_comp == comp]
        slicer = MeshSlicer(v, faces, np.array([0.0, 0.0, 1.0]), np.full(len(faces), comp), heights=heights)
        levels = length * (np.arange(PROFILE) + 0.5) / PROFILE
        centroids = []
        for level in levels:
            loops = [s for s in slicer.sections(float(level)) if s.component == comp]
            if len(loops) != 1 or not loops[0].closed:
                return None
            centroids.append(loops[0].points.mean(axis=0))
        lo_point = None if ends.low_rim else v[ends.low[0]].copy()
        hi_point = None if ends.high_rim else v[ends.high[0]].copy()
        track = Track(comp, levels, np.array(centroids), 0.0, length, True, lo_point, hi_point)
        surface = FieldSurface(slicer, track, path, spacing, gap=gap)
        for end, rim, high in ((0, ends.low, False), (1, ends.high, True)):
            if (ends.high_rim if high else ends.low_rim):
                loop = rim[::-1] if high else rim  # the level sets run against the winding at the high rim
                first = path[-1] if high else path[0]
                loop = np.roll(loop, -int(np.flatnonzero(loop == first)[0])) if first in loop else loop
                surface.end_at(end, 0.0 if end == 0 else length, np.vstack([v[loop], v[loop[:1]]]))
        out.append((surface, ends, comp))
    return out
