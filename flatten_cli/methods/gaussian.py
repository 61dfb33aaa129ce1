"""One-piece flattening based on the discrete Gaussian curvature (Calladine 1984; Hinds et al.
1991; McCartney et al. 1999).

The surface is triangulated from its grid, cut open along its seams (a closed direction is cut
along its first iso-curve, so a sphere opens along a meridian from pole to pole and a torus into a
rectangle; a pole stays one vertex). Then:

1. front layout: from a seed triangle in the middle, breadth first, every vertex that two placed
   vertices of a triangle reach goes to the intersection of the circles of its 3D edge lengths
   (candidates of the same front are averaged);
2. relaxation: the flat positions minimise the edge-strain energy E = sum 1/2 (l' - l)^2 / l
   (L-BFGS with the analytic gradient), with a penalty that keeps every triangle from folding;
3. darts: a vertex of positive angle deficit K = 2 pi - sum of its corner angles cannot close
   flat, so its ring is stretched. Where an edge is stretched beyond a limit, the edge from the
   boundary to the stretched vertex is cut, the gap opens, and the mesh is relaxed again. Darts
   open gaps, never overlaps (negative deficit is left as compression, and reported).

The flat piece is never an isometry of a doubly curved surface: the report gives the strain of
every triangle and every dart, and check_pattern's isometry check fails for it by nature.
"""

from __future__ import annotations

import contextlib
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import shapely
from scipy.interpolate import CubicSpline
from scipy.optimize import minimize
from scipy.sparse import csr_matrix

from ..errors import FlattenError
from ..model import FlatPiece
from ..options import MethodSettings, Metric, Options
from ..surface import GridSurface
from . import MethodResult
from .common import (
    areas_3d,
    boundary_loop,
    deviation_both_ways,
    edge_strain,
    grid_triangles,
    piece_stats,
    sample_weights,
    signed_areas,
    surface_samples,
)

__all__ = ["OnePieceMesh", "Dart", "one_piece_mesh", "angle_deficit", "front_layout", "relax", "flatten"]


@dataclass
class OnePieceMesh:
    """A triangulated disc: the surface cut open along its seams.

    points     : (n, 3) float  3D position of every flat vertex (seam and dart copies repeat)
    ids_3d     : (n,) int      the 3D vertex of each flat vertex (copies share one)
    points_3d  : (N, 3) float  the 3D vertices
    triangles  : (t, 3) int    counter-clockwise when the side s_u x s_v faces the viewer
    cells      : (q, 2) int    the two triangles (a, b, d), (a, d, c) of every grid cell that has both
    shape      : (rows, columns) of the grid it was made from
    grid_index : (n, 2) float  row and column of each flat vertex in that grid (seam copies
                 apart; a pole at the middle column)
    """

    points: np.ndarray
    ids_3d: np.ndarray
    points_3d: np.ndarray
    triangles: np.ndarray
    cells: np.ndarray
    shape: tuple[int, int]
    grid_index: np.ndarray


def _counts(surface: GridSurface, chord: float, max_vertices: int) -> tuple[int, int]:
    """Grid points along u and v for a chord error of about `chord`, within max_vertices."""
    nv, nu, _ = surface.points.shape
    probe_v = np.linspace(*surface.v_range, min(nv, 17))
    probe_u = np.linspace(surface.u[0], surface.u[-1], min(nu, 17))
    along_u = surface.required_count(probe_v, chord)
    along_v = surface.transposed().required_count(probe_u, chord)
    n_u, n_v = max(along_u, 9), max(along_v, 5)
    if n_u * n_v > max_vertices:
        shrink = math.sqrt(max_vertices / (n_u * n_v))
        n_u, n_v = max(9, int(n_u * shrink)), max(5, int(n_v * shrink))
    return n_u, n_v


def one_piece_mesh(surface: GridSurface, chord: float, max_vertices: int) -> OnePieceMesh:
    """The surface resampled on a grid and triangulated as one disc (seams cut, poles merged)."""
    n_u, n_v = _counts(surface, chord, max_vertices)
    v = np.linspace(*surface.v_range, n_v)
    u = np.linspace(surface.u[0], surface.u[-1], n_u)
    rows = surface.rows(v)
    if surface.closed_u:
        rows[:, -1] = rows[:, 0]
    grid = np.asarray(CubicSpline(surface.u, rows, axis=1,
                                  bc_type="periodic" if surface.closed_u else "not-a-knot")(u))
    size = max(surface.size, 1e-300)
    pole = np.linalg.norm(grid - grid.mean(axis=1, keepdims=True), axis=2).max(axis=1) <= 1e-9 * size
    # flat vertices: every grid point, but a pole row is one vertex
    per_row = np.where(pole, 1, n_u)
    start = np.concatenate([[0], np.cumsum(per_row)])
    flat_id = start[:-1, None] + np.where(pole[:, None], 0, np.arange(n_u)[None, :])
    points = grid[np.arange(n_u)[None, :] < per_row[:, None]]
    # 3D vertices: seams of closed directions identified
    col = np.arange(n_u) % (n_u - 1) if surface.closed_u else np.arange(n_u)
    row = np.arange(n_v) % (n_v - 1) if surface.closed_v else np.arange(n_v)
    distinct_cols = n_u - 1 if surface.closed_u else n_u
    per_row_3d = np.where(pole, 1, distinct_cols)
    start_3d = np.concatenate([[0], np.cumsum(per_row_3d[: row.max() + 1])])
    id3 = start_3d[row][:, None] + np.where(pole[row][:, None], 0, col[None, :])
    keep3 = np.zeros(n_v, bool)
    keep3[: row.max() + 1] = True
    points_3d = grid[keep3][np.arange(n_u)[None, :] < np.where(pole[keep3], 1, distinct_cols)[:, None]]
    ids_3d = np.empty(len(points), dtype=np.int64)
    ids_3d[flat_id.ravel()] = id3.ravel()
    a, b = flat_id[:-1, :-1], flat_id[:-1, 1:]
    c, d = flat_id[1:, :-1], flat_id[1:, 1:]
    first = np.stack([a, b, d], axis=-1).reshape(-1, 3)
    second = np.stack([a, d, c], axis=-1).reshape(-1, 3)
    tri = np.concatenate([first, second])
    ok = (tri[:, 0] != tri[:, 1]) & (tri[:, 1] != tri[:, 2]) & (tri[:, 0] != tri[:, 2])
    both = (ok[: len(first)] & ok[len(first):])
    new_index = np.cumsum(ok) - 1
    cells = np.column_stack([new_index[: len(first)], new_index[len(first):]])[both]
    rc = np.stack(np.meshgrid(np.arange(n_v), np.arange(n_u), indexing="ij"), axis=-1).astype(float)
    rc[pole, :, 1] = 0.5 * (n_u - 1)
    grid_index = np.empty((len(points), 2))
    grid_index[flat_id.ravel()] = rc.reshape(-1, 2)
    return OnePieceMesh(points, ids_3d, points_3d, tri[ok], cells, (n_v, n_u), grid_index)


def cell_diagonals(mesh: OnePieceMesh) -> np.ndarray:
    """(q, 2) int the other diagonal (b, c) of every grid cell whose two triangles still share
    their diagonal a-d (a dart along it separates them)."""
    first, second = mesh.triangles[mesh.cells[:, 0]], mesh.triangles[mesh.cells[:, 1]]
    joined = (first[:, 0] == second[:, 0]) & (first[:, 2] == second[:, 1])
    return np.column_stack([first[:, 1], second[:, 2]])[joined]


def _corner_angles(points: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """(t, 3) corner angles of triangles tri (t, 3) into points (n, 3)."""
    p = points[tri]
    out = np.empty(tri.shape)
    for k in range(3):
        e1 = p[:, (k + 1) % 3] - p[:, k]
        e2 = p[:, (k + 2) % 3] - p[:, k]
        out[:, k] = np.arctan2(np.linalg.norm(np.cross(e1, e2), axis=1), np.einsum("ij,ij->i", e1, e2))
    return out


def angle_deficit(mesh: OnePieceMesh) -> tuple[np.ndarray, np.ndarray]:
    """Calladine's discrete Gaussian curvature on the uncut 3D mesh: (N,) K_v = 2 pi - sum of the
    corner angles at v, and (N,) bool, True for interior vertices (where K_v is defined)."""
    tri3 = mesh.ids_3d[mesh.triangles]
    total = np.bincount(tri3.ravel(), weights=_corner_angles(mesh.points_3d, tri3).ravel(),
                        minlength=len(mesh.points_3d))
    edges = np.sort(np.concatenate([tri3[:, [0, 1]], tri3[:, [1, 2]], tri3[:, [2, 0]]]), axis=1)
    uniq, counts = np.unique(edges, axis=0, return_counts=True)
    interior = np.ones(len(mesh.points_3d), dtype=bool)
    interior[uniq[counts == 1].ravel()] = False
    return 2 * np.pi - total, interior


def _edges(tri: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unique edges (e, 2) of triangles (t, 3), and how many triangles share each (e,)."""
    all_edges = np.sort(np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]), axis=1)
    return np.unique(all_edges, axis=0, return_counts=True)


def _graph_distance(points: np.ndarray, tri: np.ndarray, source: int) -> np.ndarray:
    """(n,) shortest path length along the mesh edges from the source vertex."""
    from scipy.sparse.csgraph import dijkstra

    edges, _ = _edges(tri)
    w = np.linalg.norm(points[edges[:, 0]] - points[edges[:, 1]], axis=1)
    n = len(points)
    graph = csr_matrix((np.concatenate([w, w]), (np.concatenate([edges[:, 0], edges[:, 1]]),
                                                 np.concatenate([edges[:, 1], edges[:, 0]]))), shape=(n, n))
    return np.asarray(dijkstra(graph, indices=source))


def _settle(flat: np.ndarray, edges: np.ndarray, rest: np.ndarray, movable: np.ndarray, placed: np.ndarray,
            sweeps: int = 4) -> None:
    """Move the movable vertices towards the positions their placed neighbours' edge lengths ask
    for: each goes to the mean of neighbour + rest length along the current direction."""
    use = (movable[edges[:, 0]] | movable[edges[:, 1]]) & placed[edges[:, 0]] & placed[edges[:, 1]]
    e, l0 = edges[use], rest[use]
    n = len(flat)
    for _ in range(sweeps):
        d = flat[e[:, 0]] - flat[e[:, 1]]
        length = np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-300)
        unit = d / length[:, None]
        target_0 = flat[e[:, 1]] + l0[:, None] * unit  # where e0 wants to be, seen from e1
        target_1 = flat[e[:, 0]] - l0[:, None] * unit
        hits = np.zeros(n)
        acc = np.zeros((n, 2))
        for side, target in ((0, target_0), (1, target_1)):
            v = e[:, side]
            hits += np.bincount(v, minlength=n)
            acc[:, 0] += np.bincount(v, weights=target[:, 0], minlength=n)
            acc[:, 1] += np.bincount(v, weights=target[:, 1], minlength=n)
        move = movable & (hits > 0)
        flat[move] = acc[move] / hits[move, None]


@dataclass
class _Energy:
    """Edge-strain energy with a fold penalty and a contact penalty, and its gradient, over flat
    positions (n, 2).

    contact : (p, 3) int  boundary vertex v and boundary segment a -> b (the piece on its left)
              that v must stay outside of by `gap`; seg_len (p,) the segment's 3D length
    """

    edges: np.ndarray  # (e, 2) int
    rest: np.ndarray  # (e,) 3D lengths
    tri: np.ndarray  # (t, 3) int
    area_3d: np.ndarray  # (t,)
    min_area: float  # fraction of the 3D area a flat triangle must keep
    weight: float  # of the fold penalty
    contact: np.ndarray
    seg_len: np.ndarray
    gap: float
    contact_weight: float

    def __call__(self, x: np.ndarray) -> tuple[float, np.ndarray]:
        flat = x.reshape(-1, 2)
        n = len(flat)
        i, j = self.edges[:, 0], self.edges[:, 1]
        d = flat[i] - flat[j]
        length = np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-300)
        stretch = (length - self.rest) / self.rest
        energy = 0.5 * float(np.sum(stretch * (length - self.rest)))
        g = (stretch / length)[:, None] * d  # dE/d flat[i]; the opposite for flat[j]
        gx = np.bincount(i, weights=g[:, 0], minlength=n) - np.bincount(j, weights=g[:, 0], minlength=n)
        gy = np.bincount(i, weights=g[:, 1], minlength=n) - np.bincount(j, weights=g[:, 1], minlength=n)
        # fold penalty: weight * sum s^2 / A3 with s = min_area * A3 - A (where positive)
        a, b, c = flat[self.tri[:, 0]], flat[self.tri[:, 1]], flat[self.tri[:, 2]]
        area = 0.5 * ((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0]))
        short = self.min_area * self.area_3d - area
        on = short > 0
        if on.any():
            s, a3 = short[on], self.area_3d[on]
            energy += self.weight * float(np.sum(s * s / a3))
            da = -2.0 * self.weight * s / a3  # dE/dA
            t = self.tri[on]
            pa, pb, pc = a[on], b[on], c[on]
            # dA/d corner: 1/2 (y_next - y_prev, x_prev - x_next)
            for corner, nxt, prv in ((t[:, 0], pb, pc), (t[:, 1], pc, pa), (t[:, 2], pa, pb)):
                gx += np.bincount(corner, weights=da * 0.5 * (nxt[:, 1] - prv[:, 1]), minlength=n)
                gy += np.bincount(corner, weights=da * 0.5 * (prv[:, 0] - nxt[:, 0]), minlength=n)
        if len(self.contact):
            # contact: c = (b - a) x (v - a) / L is the depth of v inside the segment's side
            v, sa, sb = self.contact[:, 0], self.contact[:, 1], self.contact[:, 2]
            pv, pa, pb = flat[v], flat[sa], flat[sb]
            depth = ((pb[:, 0] - pa[:, 0]) * (pv[:, 1] - pa[:, 1])
                     - (pb[:, 1] - pa[:, 1]) * (pv[:, 0] - pa[:, 0])) / self.seg_len + self.gap
            hit = depth > 0
            if hit.any():
                dep, ln = depth[hit], self.seg_len[hit]
                v, sa, sb, pv, pa, pb = v[hit], sa[hit], sb[hit], pv[hit], pa[hit], pb[hit]
                energy += self.contact_weight * float(np.sum(dep * dep))
                dc = 2.0 * self.contact_weight * dep / ln  # dE/d(cross)
                for who, wx, wy in ((v, -(pb[:, 1] - pa[:, 1]), pb[:, 0] - pa[:, 0]),
                                    (sa, pb[:, 1] - pv[:, 1], pv[:, 0] - pb[:, 0]),
                                    (sb, pv[:, 1] - pa[:, 1], -(pv[:, 0] - pa[:, 0]))):
                    gx += np.bincount(who, weights=dc * wx, minlength=n)
                    gy += np.bincount(who, weights=dc * wy, minlength=n)
        return energy, np.column_stack([gx, gy]).ravel()


def _boundary_segments(tri: np.ndarray) -> np.ndarray:
    """(s, 2) int the boundary edges a -> b of counter-clockwise triangles, the piece on the left."""
    directed = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]])
    _, inverse, counts = np.unique(np.sort(directed, axis=1), axis=0, return_inverse=True, return_counts=True)
    return directed[counts[inverse.ravel()] == 1]


def _contact_pairs(flat: np.ndarray, segments: np.ndarray, reach: float) -> np.ndarray:
    """(p, 3) int: boundary vertex, segment start, segment end, for every boundary vertex within
    `reach` outside a boundary segment that is not its own or a neighbour's along the boundary."""
    from scipy.spatial import cKDTree

    if len(segments) < 4:
        return np.zeros((0, 3), dtype=np.int64)
    n = len(flat)
    succ = np.full(n, -1, dtype=np.int64)
    pred = np.full(n, -1, dtype=np.int64)
    succ[segments[:, 0]] = segments[:, 1]
    pred[segments[:, 1]] = segments[:, 0]
    verts = np.unique(segments)
    a, b = flat[segments[:, 0]], flat[segments[:, 1]]
    half = 0.5 * float(np.linalg.norm(b - a, axis=1).max())
    near = cKDTree(0.5 * (a + b)).query_ball_point(flat[verts], half + reach)
    counts = np.fromiter((len(x) for x in near), dtype=np.int64, count=len(near))
    if counts.sum() == 0:
        return np.zeros((0, 3), dtype=np.int64)
    v = np.repeat(verts, counts)
    seg = np.concatenate([np.asarray(x, dtype=np.int64) for x in near if len(x)])
    sa, sb = segments[seg, 0], segments[seg, 1]
    # neighbours along the boundary (two steps either way) touch their segments by design
    s1, p1 = succ[v], pred[v]
    s2 = np.where(s1 >= 0, succ[np.maximum(s1, 0)], -1)
    p2 = np.where(p1 >= 0, pred[np.maximum(p1, 0)], -1)
    own = np.zeros(len(v), dtype=bool)
    for w in (v, s1, p1, s2, p2):
        own |= (sa == w) | (sb == w)
    pv, pa, pb = flat[v], flat[sa], flat[sb]
    ab = pb - pa
    ln = np.maximum(np.hypot(ab[:, 0], ab[:, 1]), 1e-300)
    t = np.einsum("ij,ij->i", pv - pa, ab) / ln**2
    depth = (ab[:, 0] * (pv[:, 1] - pa[:, 1]) - ab[:, 1] * (pv[:, 0] - pa[:, 0])) / ln
    # only vertices still outside get a spring: one inside may be the far side of a thin part
    keep = ~own & (t > -0.05) & (t < 1.05) & (depth < 0) & (depth > -reach)
    return np.column_stack([v, sa, sb])[keep]


def boundary_is_simple(flat: np.ndarray, tri: np.ndarray, segments: np.ndarray | None = None) -> bool:
    """Whether the boundary of the flat triangulation crosses itself nowhere (segments: its
    boundary edges, if known)."""
    segments = _boundary_segments(tri) if segments is None else segments
    lines = shapely.multilinestrings(flat[segments])
    return bool(shapely.is_simple(lines))


def relax(flat: np.ndarray, points: np.ndarray, tri: np.ndarray, min_area: float,
          max_iterations: int = 3000, rounds: int = 6) -> np.ndarray:
    """Flat positions (n, 2) of least edge-strain energy from `flat`, with no folded triangle and
    no boundary part pressed into another.

    Between solves, boundary vertices near other parts of the boundary get contact springs; the
    fold and contact penalties grow tenfold while triangles fold or the boundary crosses itself
    (for at most `rounds` solves; the caller checks the result)."""
    edges, _ = _edges(tri)
    rest = np.maximum(np.linalg.norm(points[edges[:, 0]] - points[edges[:, 1]], axis=1), 1e-300)
    area_3d = areas_3d(points, tri)
    scale = float(np.median(rest))
    weight = 10.0 / scale
    contact_weight = 100.0 / scale
    gap = 0.02 * scale
    segments = _boundary_segments(tri)
    x = flat.ravel().copy()
    for _ in range(rounds):
        pairs = _contact_pairs(x.reshape(-1, 2), segments, 0.5 * scale)
        seg_len = np.maximum(np.linalg.norm(points[pairs[:, 1]] - points[pairs[:, 2]], axis=1), 1e-300)
        energy = _Energy(edges, rest, tri, area_3d, min_area, weight, pairs, seg_len, gap, contact_weight)
        with _blas_single_thread():
            result = minimize(energy, x, jac=True, method="L-BFGS-B",
                              options={"maxiter": max_iterations, "gtol": 1e-8, "ftol": 1e-12})
        x = result.x
        folded = signed_areas(x.reshape(-1, 2), tri).min() <= 0
        crossing = not boundary_is_simple(x.reshape(-1, 2), tri, segments)
        if not folded and not crossing:
            break
        weight *= 10.0 if folded else 1.0
        contact_weight *= 10.0 if crossing else 1.0
    return x.reshape(-1, 2)


def parameter_layout(mesh: OnePieceMesh) -> np.ndarray:
    """A valid start: the grid laid out on a rectangle of its mean row and column spacings (a pole
    in the middle of its row). Every triangle is counter-clockwise and the boundary is simple."""
    rows, cols = mesh.shape
    gi = mesh.grid_index
    r = np.clip(np.round(gi[:, 0]).astype(np.int64), 0, rows - 1)
    c = gi[:, 1]
    # mean 3D spacing between consecutive columns and rows of the grid's flat vertices
    key = (r * cols + np.clip(np.round(c), 0, cols - 1)).astype(np.int64)
    where = np.full(rows * cols, -1, dtype=np.int64)
    where[key] = np.arange(len(key))
    grid = where.reshape(rows, cols)
    full = np.all(grid >= 0, axis=1)  # rows that are not a pole
    p = mesh.points
    du = np.linalg.norm(np.diff(p[grid[full]], axis=1), axis=2).mean(axis=0) if full.any() else np.ones(cols - 1)
    dv = np.array([np.linalg.norm(p[grid[i + 1][grid[i + 1] >= 0]].mean(axis=0)
                                  - p[grid[i][grid[i] >= 0]].mean(axis=0)) for i in range(rows - 1)])
    dv = np.maximum(dv, 1e-9 * max(float(dv.max(initial=0.0)), 1e-300))
    x = np.concatenate([[0.0], np.cumsum(du)])
    y = np.concatenate([[0.0], np.cumsum(dv)])
    return np.column_stack([np.interp(c, np.arange(cols), x), y[r]])


def _flip_free_step(flat: np.ndarray, step: np.ndarray, tri: np.ndarray) -> float:
    """The largest t <= 1 for which flat + t * step folds no triangle (with a margin)."""
    a, b, c = flat[tri[:, 0]], flat[tri[:, 1]], flat[tri[:, 2]]
    da, db, dc = step[tri[:, 0]], step[tri[:, 1]], step[tri[:, 2]]
    e1, e2, f1, f2 = b - a, c - a, db - da, dc - da

    def cross(p: np.ndarray, q: np.ndarray) -> np.ndarray:
        return p[:, 0] * q[:, 1] - p[:, 1] * q[:, 0]

    # 2 A(t) = q0 + q1 t + q2 t^2
    q0, q1, q2 = cross(e1, e2), cross(e1, f2) + cross(f1, e2), cross(f1, f2)
    t = np.full(len(tri), np.inf)
    lin = np.abs(q2) <= 1e-14 * (np.abs(q1) + np.abs(q0))
    with np.errstate(divide="ignore", invalid="ignore"):
        root = -q0 / q1
        t = np.where(lin & (q1 < 0), root, t)
        disc = q1 * q1 - 4 * q2 * q0
        sq = np.sqrt(np.maximum(disc, 0.0))
        r1, r2 = (-q1 - sq) / (2 * q2), (-q1 + sq) / (2 * q2)
        roots = np.where(~lin & (disc >= 0), np.minimum(np.where(r1 > 0, r1, np.inf), np.where(r2 > 0, r2, np.inf)),
                         np.inf)
    t = np.minimum(t, roots)
    return float(min(1.0, 0.8 * float(t.min())))


def descend(flat: np.ndarray, points: np.ndarray, tri: np.ndarray, min_area: float,
            iterations: int = 1500) -> np.ndarray:
    """Least edge-strain energy from a valid layout without ever leaving valid layouts: L-BFGS
    whose steps stop short of any triangle folding and are halved while the boundary would cross
    itself. flat (n, 2) must be valid (counter-clockwise triangles, simple boundary)."""
    edges, _ = _edges(tri)
    rest = np.maximum(np.linalg.norm(points[edges[:, 0]] - points[edges[:, 1]], axis=1), 1e-300)
    empty = np.zeros((0, 3), dtype=np.int64)
    # the fold penalty keeps triangles from thinning out towards a fold the step rule forbids
    energy = _Energy(edges, rest, tri, areas_3d(points, tri), min_area, 10.0 / float(np.median(rest)),
                     empty, np.zeros(0), 0.0, 0.0)
    segments = _boundary_segments(tri)
    x = flat.ravel().copy()
    f, g = energy(x)
    history: list[tuple[np.ndarray, np.ndarray, float]] = []
    stalled = 0
    for _ in range(iterations):
        q = g.copy()
        alphas = []
        for s_k, y_k, rho in reversed(history):
            alpha = rho * float(s_k @ q)
            q -= alpha * y_k
            alphas.append(alpha)
        if history:
            s_k, y_k, _ = history[-1]
            q *= float(s_k @ y_k) / float(y_k @ y_k)
        for (s_k, y_k, rho), alpha in zip(history, reversed(alphas), strict=True):
            q += s_k * (alpha - rho * float(y_k @ q))
        d = -q
        if float(d @ g) >= 0:
            d, history = -g, []
        t = _flip_free_step(x.reshape(-1, 2), d.reshape(-1, 2), tri)
        slope = float(d @ g)
        for _ in range(30):  # Armijo, then the boundary
            x_new = x + t * d
            f_new, g_new = energy(x_new)
            if f_new <= f + 1e-4 * t * slope and boundary_is_simple(x_new.reshape(-1, 2), tri, segments):
                break
            t *= 0.5
        else:
            break
        s_k, y_k = x_new - x, g_new - g
        sy = float(s_k @ y_k)
        if sy > 1e-300:
            history = (history + [(s_k, y_k, 1.0 / sy)])[-8:]
        stalled = stalled + 1 if f - f_new <= 1e-10 * max(abs(f), 1e-300) else 0
        x, f, g = x_new, f_new, g_new
        if stalled >= 10:
            break
    return x.reshape(-1, 2)


def _blas_single_thread() -> Any:
    """One BLAS thread for the optimiser: its small dense products are many times faster
    without thread hand-offs, above all on a machine shared with other work."""
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover - threadpoolctl is a dependency
        return contextlib.nullcontext()
    return threadpool_limits(1, user_api="blas")


class LayoutFailed(Exception):
    """The front layout could not keep the piece free of folds and overlaps."""


@dataclass
class Dart:
    """A cut from the piece's boundary into the surface, opened into a gap.

    vertices : 3D vertex ids from the tip (inside) to the mouth (on the boundary)
    mouth    : the two flat vertices the mouth vertex split into (the dart's two flanks)
    """

    vertices: list[int]
    mouth: tuple[int, int]


class _Unfolder:
    """The front layout with darts: a dart is cut ahead of the front wherever the relaxed placed
    part is stretched beyond the limit, from the front vertex out to the boundary, so the rings
    laid out after it can open a gap instead of stretching."""

    def __init__(self, mesh: OnePieceMesh, seed: int, settings: MethodSettings, darts: bool = True):
        self.mesh = mesh
        self.settings = settings
        self.darts_on = darts
        self.points = mesh.points.copy()
        self.ids = mesh.ids_3d.copy()
        self.grid_index = mesh.grid_index.copy()
        self.tri = mesh.triangles.copy()
        p = self.points[self.tri]
        self.length = np.linalg.norm(p - np.roll(p, -1, axis=1), axis=2)  # edge k joins corners k, k+1
        corners = self.tri[seed]
        # the distance from the seed's most connected corner (a pole, where there is one)
        valence = np.bincount(self.tri.ravel(), minlength=len(self.points))[corners]
        self.distance = _graph_distance(self.points, self.tri, int(corners[np.argmax(valence)]))
        self.band = float(np.median(self.length))
        self.seed = seed
        self.flat = np.zeros((len(self.points), 2))
        self.placed = np.zeros(len(self.points), dtype=bool)
        self.darts: list[Dart] = []
        self.relaxations = 0
        # darts only open where the surface is positively curved: a gap there closes the
        # deficit; where the deficit is negative a cut would make the flaps overlap
        deficit, _ = angle_deficit(mesh)
        self.gap_side = deficit > 0  # (N,) by 3D vertex

    # ---- layout ---------------------------------------------------------------------------

    def run(self) -> np.ndarray:
        tri, length = self.tri, self.length
        a, b, c = tri[self.seed]
        l_ab, l_bc, l_ca = length[self.seed]
        x = (l_ca**2 - l_bc**2 + l_ab**2) / (2 * l_ab)
        self.flat[b] = (l_ab, 0.0)
        self.flat[c] = (x, math.sqrt(max(l_ca**2 - x**2, 0.0)))
        self.placed[[a, b, c]] = True
        reach = float(self.distance[[a, b, c]].max())
        checked = reach
        every = 2.0 * self.band
        while not self.placed.all():
            if self._level(reach):
                continue
            unplaced = ~self.placed
            reach = float(self.distance[unplaced].min()) + self.band
            if reach - checked >= every:
                checked = reach
                self._relax_placed()
                if self.darts_on:
                    self._insert_darts()
        return self.flat

    def _level(self, reach: float) -> bool:
        """Place every unplaced vertex within `reach` that a triangle with two placed corners
        reaches; False when there is none."""
        tri, length, flat, placed = self.tri, self.length, self.flat, self.placed
        n = len(flat)
        count = placed[tri].sum(axis=1)
        front = np.flatnonzero(count == 2)
        if len(front) == 0:
            if not placed.all() and not np.any(count == 1) and not np.any(count == 3):
                raise FlattenError("the one-piece mesh is not connected")
            return False
        corner = np.argmin(placed[tri[front]], axis=1)  # the unplaced corner k
        r = tri[front, corner]
        near = self.distance[r] <= reach
        if not near.any():
            return False
        front, corner, r = front[near], corner[near], r[near]
        kp, kq = (corner + 1) % 3, (corner + 2) % 3
        d_pr = length[front, corner]  # edge k joins corners k and k+1 = p
        d_pq = length[front, kp]
        d_qr = length[front, kq]  # edge k+2 joins q and r
        pp, qq = tri[front, kp], tri[front, kq]
        base = flat[qq] - flat[pp]
        lb = np.maximum(np.linalg.norm(base, axis=1), 1e-300)
        e = base / lb[:, None]
        along = (d_pr**2 - d_qr**2 + lb**2) / (2 * lb)
        h = np.sqrt(np.maximum(d_pr**2 - along**2, 0.0))
        # (p, q, r) is the triangle's cyclic order, so r lies to the left of p -> q
        proposal = flat[pp] + along[:, None] * e + h[:, None] * np.column_stack([-e[:, 1], e[:, 0]])
        weight = d_pq / np.maximum(np.maximum(d_pr, d_qr), 1e-300)  # well-conditioned proposals count more
        total = np.bincount(r, weights=weight, minlength=n)
        new = total > 0
        for k in range(2):
            flat[new, k] = np.bincount(r, weights=weight * proposal[:, k], minlength=n)[new] / total[new]
        placed[new] = True
        edges, _ = _edges(tri)
        rest = np.linalg.norm(self.points[edges[:, 0]] - self.points[edges[:, 1]], axis=1)
        _settle(flat, edges, rest, new, placed)
        return True

    def _placed_part(self) -> tuple[np.ndarray, np.ndarray]:
        """Indices of the placed vertices and the triangles all of whose corners are placed."""
        full = np.flatnonzero(self.placed[self.tri].all(axis=1))
        return np.flatnonzero(self.placed), full

    def _relax_placed(self) -> None:
        vertices, full = self._placed_part()
        if len(full) == 0:
            return
        local = np.full(len(self.points), -1, dtype=np.int64)
        local[vertices] = np.arange(len(vertices))
        sub = local[self.tri[full]]
        flat = relax(self.flat[vertices], self.points[vertices], sub, self.settings.gaussian_min_area,
                     max_iterations=120, rounds=2)
        self.flat[vertices] = flat
        self.relaxations += 1
        if signed_areas(flat, sub).min() <= 0 or not boundary_is_simple(flat, sub):
            raise LayoutFailed("the front layout folded or overlapped itself")

    # ---- darts ----------------------------------------------------------------------------

    def _insert_darts(self) -> None:
        settings = self.settings
        if len(self.darts) >= settings.gaussian_max_darts:
            return
        limit = settings.gaussian_dart_strain
        _, full = self._placed_part()
        if len(full) == 0:
            return
        n = len(self.points)
        strain = edge_strain(self.points, self.flat, self.tri[full])
        tension = np.zeros(n)
        np.maximum.at(tension, self.tri[full].ravel(), np.repeat(np.maximum(strain.max(axis=1), 0.0), 3))
        edges, counts = _edges(self.tri)
        boundary = np.zeros(n, dtype=bool)
        boundary[edges[counts == 1].ravel()] = True
        # the front: placed vertices with an unplaced neighbour
        e0, e1 = edges[:, 0], edges[:, 1]
        front = np.zeros(n, dtype=bool)
        front[e0[self.placed[e0] & ~self.placed[e1]]] = True
        front[e1[self.placed[e1] & ~self.placed[e0]]] = True
        candidates = np.flatnonzero(front & ~boundary & (tension > limit) & self.gap_side[self.ids])
        if len(candidates) == 0:
            return
        adjacency = _adjacency(edges, n)
        blocked = np.zeros(n, dtype=bool)
        for d in self.darts:  # keep away from the darts already cut
            for v in np.flatnonzero(np.isin(self.ids, d.vertices)):
                blocked[_within(adjacency, int(v), settings.gaussian_dart_spacing)] = True
        made = 0
        for tip in candidates[np.argsort(-tension[candidates], kind="stable")]:
            if blocked[tip]:
                continue
            path = self._outward_path(int(tip), adjacency, boundary)
            if path is None or not self._cut_path(path):
                continue
            for vertex in path:
                blocked[_within(adjacency, vertex, settings.gaussian_dart_spacing)] = True
            made += 1
            if made >= settings.gaussian_darts_per_round or len(self.darts) >= settings.gaussian_max_darts:
                break
            edges, counts = _edges(self.tri)
            n = len(self.points)
            boundary = np.zeros(n, dtype=bool)
            boundary[edges[counts == 1].ravel()] = True
            adjacency = _adjacency(edges, n)
            blocked = np.concatenate([blocked, np.ones(n - len(blocked), dtype=bool)])

    def _outward_path(self, tip: int, adjacency: csr_matrix, boundary: np.ndarray) -> list[int] | None:
        """From the tip to the boundary, each step along the unplaced edge that climbs the distance
        from the seed most steeply (gain per length): the line the dart is cut along, or None."""
        path = [tip]
        for _ in range(len(self.points)):
            cur = path[-1]
            nbrs = adjacency[cur].indices
            nbrs = nbrs[~self.placed[nbrs] & ~np.isin(nbrs, path)]
            gain = self.distance[nbrs] - self.distance[cur]
            up = gain > 0
            if not up.any():
                # at the far end of the distance field: step onto the boundary if it is next door
                last = nbrs[boundary[nbrs]]
                if len(last) == 0:
                    return None
                path.append(int(last[0]))
                return path
            nbrs, gain = nbrs[up], gain[up]
            slope = gain / np.linalg.norm(self.points[nbrs] - self.points[cur], axis=1)
            nxt = int(nbrs[np.argmax(slope)])
            path.append(nxt)
            if boundary[nxt]:
                return path
        return None

    def _fan(self, v: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The triangles around v as (v, x, y) counter-clockwise: (triangle ids, x, y)."""
        fan = np.flatnonzero(np.any(self.tri == v, axis=1))
        local = self.tri[fan]
        k = np.argmax(local == v, axis=1)
        rows = np.arange(len(fan))
        return fan, local[rows, (k + 1) % 3], local[rows, (k + 2) % 3]

    def _cut_path(self, path: list[int]) -> bool:
        """Cut the mesh along path (tip first, on the boundary last): every path vertex but the tip
        gets a copy, taken by the triangles on the left of the path."""
        plan = []
        for k in range(1, len(path)):
            v, prev = path[k], path[k - 1]
            nxt = path[k + 1] if k + 1 < len(path) else None
            fan, x, y = self._fan(v)
            by_x = {int(xx): m for m, xx in enumerate(x)}
            if nxt is not None:
                start = np.flatnonzero(x == nxt)
            else:  # the clockwise end of the boundary vertex's fan
                start = np.flatnonzero(~np.isin(x, y))
            if len(start) != 1:
                return False
            arc = [int(start[0])]
            while int(y[arc[-1]]) != prev:
                m = by_x.get(int(y[arc[-1]]))
                if m is None or m in arc:
                    return False
                arc.append(m)
            if len(arc) == len(fan) and nxt is not None:
                return False
            plan.append((v, fan[arc]))
        n = len(self.points)
        for offset, (v, rows) in enumerate(plan):
            self.tri[rows] = np.where(self.tri[rows] == v, n + offset, self.tri[rows])
        src = np.array([v for v, _ in plan])
        self.points = np.vstack([self.points, self.points[src]])
        self.ids = np.concatenate([self.ids, self.ids[src]])
        self.grid_index = np.vstack([self.grid_index, self.grid_index[src]])
        self.flat = np.vstack([self.flat, self.flat[src]])
        self.placed = np.concatenate([self.placed, self.placed[src]])
        self.distance = np.concatenate([self.distance, self.distance[src]])
        self.darts.append(Dart([int(self.ids[v]) for v in path], (int(src[-1]), n + len(plan) - 1)))
        return True

    def result(self) -> OnePieceMesh:
        m = self.mesh
        return OnePieceMesh(self.points, self.ids, m.points_3d, self.tri, m.cells, m.shape, self.grid_index)


def _adjacency(edges: np.ndarray, n: int) -> csr_matrix:
    return csr_matrix((np.ones(2 * len(edges)), (np.concatenate([edges[:, 0], edges[:, 1]]),
                                                 np.concatenate([edges[:, 1], edges[:, 0]]))), shape=(n, n))


def _within(adjacency: csr_matrix, v: int, hops: int) -> np.ndarray:
    """The vertices at most `hops` edges from v (v included)."""
    ring = np.array([v])
    for _ in range(hops):
        ring = np.union1d(ring, adjacency[ring].indices)
    return ring


def front_layout(mesh: OnePieceMesh, seed: int, settings: MethodSettings,
                 darts: bool = True) -> tuple[np.ndarray, OnePieceMesh, list[Dart]]:
    """Flat positions laid out front by front from the seed triangle, with darts (optional).

    A triangle with two placed corners places its third at the intersection of the circles of its
    3D edge lengths about them, on the side that keeps the triangle counter-clockwise; the front
    advances in rings of the distance from the seed, the proposals of one ring are averaged, and
    the new vertices settle against their placed neighbours. Returns (flat (n, 2), the mesh as cut
    by the darts, the darts).
    """
    unfolder = _Unfolder(mesh, seed, settings, darts)
    flat = unfolder.run()
    return flat, unfolder.result(), unfolder.darts


def _seed_triangle(mesh: OnePieceMesh) -> int:
    """Where the front layout starts: at a pole if the surface has one, else in the middle of the
    grid. From a pole the fronts are its parallels, laid out around it like an azimuthal map, so
    the front never meets itself; the stretch then grows away from the pole, where darts open."""
    rows, cols = mesh.shape
    centre = mesh.grid_index[mesh.triangles].mean(axis=1)
    counts = np.bincount(mesh.triangles.ravel(), minlength=len(mesh.points))
    pole = np.flatnonzero(counts > 8)  # a pole is the corner of a whole row of triangles
    if len(pole):
        touching = np.flatnonzero(np.any(mesh.triangles == pole[0], axis=1))
        return int(touching[np.argmin(np.abs(centre[touching, 1] - 0.5 * (cols - 1)))])
    offset = (centre - [0.5 * (rows - 1), 0.5 * (cols - 1)]) / [max(rows - 1, 1), max(cols - 1, 1)]
    return int(np.argmin(np.hypot(offset[:, 0], offset[:, 1])))


def flatten(surface: GridSurface, options: Options, margin: float) -> MethodResult:
    """The surface as one flat piece, with darts where its curvature forces gaps."""
    settings = options.methods
    tol = options.tolerance
    uncut = one_piece_mesh(surface, settings.gaussian_chord_fraction * tol, settings.gaussian_max_vertices)
    deficit, interior = angle_deficit(uncut)
    layout = "front"
    try:
        flat, mesh, darts = front_layout(uncut, _seed_triangle(uncut), settings)
        layout_strain = float(np.abs(edge_strain(mesh.points, flat, mesh.triangles)).max())
        flat = relax(flat, mesh.points, mesh.triangles, settings.gaussian_min_area, max_iterations=1000, rounds=3)
        if signed_areas(flat, mesh.triangles).min() <= 0 or not boundary_is_simple(flat, mesh.triangles):
            raise LayoutFailed("the relaxed front layout folded or overlapped itself")
    except LayoutFailed:
        # Where the front folds over itself (negative curvature, as on the inside of a torus),
        # start instead from the grid laid out on a rectangle, a valid layout, and relax it
        # without ever leaving valid layouts; no darts then.
        layout = "parameter rectangle (the front layout overlapped itself)"
        mesh, darts = uncut, []
        flat = parameter_layout(mesh)
        layout_strain = float(np.abs(edge_strain(mesh.points, flat, mesh.triangles)).max())
        flat = descend(flat, mesh.points, mesh.triangles, settings.gaussian_min_area)
    tri = mesh.triangles
    areas = signed_areas(flat, tri)
    if areas.min() <= 0:
        raise FlattenError(f"the one-piece flattening folded {int(np.sum(areas <= 0))} triangles; "
                           "the Gaussian method cannot flatten this surface in one piece")
    outline = boundary_loop(tri, len(flat))
    if not shapely.is_simple(shapely.linearrings(flat[outline])):
        raise FlattenError("the one-piece flattening overlaps itself; "
                           "the Gaussian method cannot flatten this surface in one piece")
    # fidelity of the 3D triangulation (the flat piece's distortion is in the strain)
    sample_grid = surface_samples(surface, budget=100_000)
    samples, weight = sample_grid.reshape(-1, 3), sample_weights(sample_grid)
    to_mesh, to_surface = deviation_both_ways(samples, mesh.points[tri], grid_triangles(sample_grid))
    max_dev = max(float(to_mesh.max()), float(to_surface.max()))
    mean_dev = float(np.average(to_mesh, weights=weight))
    value = max_dev if options.metric == Metric.max else mean_dev
    stats = piece_stats(mesh.points, flat, tri, surface.v_range, max_dev, mean_dev, value <= tol, cell_diagonals(mesh))
    piece = FlatPiece("P1", mesh.ids_3d, flat, tri, outline, np.zeros((0, 2), dtype=np.int64), stats)
    strain = edge_strain(mesh.points, flat, tri)  # (t, 3)
    per_triangle = np.abs(strain).max(axis=1)
    area_strain = np.abs(areas) / np.maximum(areas_3d(mesh.points, tri), 1e-300) - 1.0
    details: dict[str, Any] = {
        "mesh": {"rows": mesh.shape[0], "columns": mesh.shape[1], "vertices": len(mesh.points_3d),
                 "triangles": len(tri)},
        "angle_deficit": {
            "total": float(deficit[interior].sum()), "max": float(deficit[interior].max(initial=0.0)),
            "min": float(deficit[interior].min(initial=0.0)),
            "positive_vertices": int(np.sum(deficit[interior] > 1e-9)),
            "negative_vertices": int(np.sum(deficit[interior] < -1e-9)),
        },
        "layout": layout,
        "strain_limit": settings.gaussian_dart_strain,
        "layout_max_edge_strain": layout_strain,
        "max_edge_strain": float(np.abs(strain).max()),
        "mean_edge_strain": float(np.abs(strain).mean()),
        "p95_edge_strain": float(np.percentile(np.abs(strain), 95)),
        "max_tension": float(strain.max()), "max_compression": float(-strain.min()),
        "max_area_strain": float(np.abs(area_strain).max()),
        "dart_count": len(darts),
        "dart_length": float(sum(_path_length(mesh.points_3d, d.vertices) for d in darts)),
        "darts": [_dart_entry(mesh, flat, d) for d in darts],
        "triangle_strain": np.round(per_triangle, 6).tolist(),
        "triangle_area_strain": np.round(area_strain, 6).tolist(),
    }
    return MethodResult(mesh.points_3d, [piece], "none", details=details)


def _path_length(points_3d: np.ndarray, vertices: list[int]) -> float:
    p = points_3d[np.asarray(vertices)]
    return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())


def _dart_entry(mesh: OnePieceMesh, flat: np.ndarray, dart: Dart) -> dict[str, Any]:
    """A dart in the report: its 3D path, its length, and how wide its mouth opens in the plane."""
    a, b = dart.mouth
    return {"vertices": [int(v) for v in dart.vertices], "edges": len(dart.vertices) - 1,
            "length": _path_length(mesh.points_3d, dart.vertices),
            "opening": float(np.linalg.norm(flat[a] - flat[b])),
            "tip": mesh.points_3d[dart.vertices[0]].tolist(), "mouth": mesh.points_3d[dart.vertices[-1]].tolist()}
