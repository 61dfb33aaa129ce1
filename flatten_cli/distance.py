"""Exact point-to-triangle distances (and point-to-segment, facet normals): a vectorised closest
point per pair, and the nearest of many triangles for many points: our compiled bounding-volume
hierarchy (_nearest.c, built at install where a C compiler is found), else libigl's AABB tree.

Both are exact (tests compare them with brute force). Ours stays first because it needs no 0.65 s
`import igl` at start-up (a run of the 401 x 201 hemisphere takes about 1.2 s in all); libigl is
the fallback so that `pip install` needs no C compiler (pyproject.toml: the extension is optional).
"""

from __future__ import annotations

from typing import Any

import numpy as np

try:
    from ._nearest import nearest as _nearest  # compiled at install (pyproject.toml: ext-modules)
except ImportError:  # no C compiler at install: libigl's AABB tree
    _nearest = None  # type: ignore[assignment]

__all__ = ["points_to_segments", "facet_normals", "closest_points_on_triangles", "points_to_triangles",
           "TriangleSearch", "lattice_points", "lattice_weights", "surface_samples", "farthest_on_triangles"]


def points_to_segments(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(n,) distance of each point p to its segment a-b, row by row (each (n, d), any dimension d)."""
    ab = b - a
    t = np.einsum("ij,ij->i", p - a, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300)
    return np.linalg.norm(p - (a + np.clip(t, 0.0, 1.0)[:, None] * ab), axis=1)


def facet_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(t, 3) each facet's unit normal (zero for a facet of no area)."""
    p = vertices[faces]
    n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)


def closest_points_on_triangles(p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Closest point of triangle (a, b, c) to p, row by row (Ericson, Real-Time Collision Detection 5.1.5).

    p, a, b, c : (n, 3) float
    returns    : (n, 3) float
    """
    ab, ac, ap = b - a, c - a, p - a
    d1 = np.einsum("ij,ij->i", ab, ap)
    d2 = np.einsum("ij,ij->i", ac, ap)
    bp = p - b
    d3 = np.einsum("ij,ij->i", ab, bp)
    d4 = np.einsum("ij,ij->i", ac, bp)
    cp = p - c
    d5 = np.einsum("ij,ij->i", ab, cp)
    d6 = np.einsum("ij,ij->i", ac, cp)
    va = d3 * d6 - d5 * d4
    vb = d5 * d2 - d1 * d6
    vc = d1 * d4 - d3 * d2

    with np.errstate(divide="ignore", invalid="ignore"):
        denom = va + vb + vc
        v_in = np.where(denom != 0, vb / denom, 0.0)
        w_in = np.where(denom != 0, vc / denom, 0.0)
        out = a + ab * v_in[:, None] + ac * w_in[:, None]
        # Regions are applied from the lowest priority up, so the first test in Ericson's order wins.
        e_bc = (d4 - d3) + (d5 - d6)
        w_bc = np.where(e_bc != 0, (d4 - d3) / e_bc, 0.0)
        m = (va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0)
        out = np.where(m[:, None], b + (c - b) * w_bc[:, None], out)
        e_ac = d2 - d6
        w_ac = np.where(e_ac != 0, d2 / e_ac, 0.0)
        m = (vb <= 0) & (d2 >= 0) & (d6 <= 0)
        out = np.where(m[:, None], a + ac * w_ac[:, None], out)
        m = (d6 >= 0) & (d5 <= d6)
        out = np.where(m[:, None], c, out)
        e_ab = d1 - d3
        v_ab = np.where(e_ab != 0, d1 / e_ab, 0.0)
        m = (vc <= 0) & (d1 >= 0) & (d3 <= 0)
        out = np.where(m[:, None], a + ab * v_ab[:, None], out)
        m = (d3 >= 0) & (d4 <= d3)
        out = np.where(m[:, None], b, out)
        m = (d1 <= 0) & (d2 <= 0)
        out = np.where(m[:, None], a, out)
    return out


def points_to_triangles(points: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """Exact distance from every point to the nearest of the triangles.

    points  : (p, 3) float
    tri     : (t, 3, 3) float  triangle corners
    returns : (p,) float

    A bounding-volume hierarchy searched in compiled code (flatten_cli/_nearest.c): every
    candidate is measured exactly, and the search stops only when no unvisited box can hold a
    nearer triangle (tests compare it with brute force). VTK's implicit distance, tried before,
    is wrong on flat triangle sets (7.1 instead of 0.012 on a planar cap).
    """
    points = np.ascontiguousarray(points, dtype=float).reshape(-1, 3)
    tri = np.ascontiguousarray(tri, dtype=float).reshape(-1, 3, 3)
    if len(tri) == 0:
        return np.full(len(points), np.inf)
    if len(points) == 0:
        return np.zeros(0)
    if _nearest is None:
        return _IglSearch(tri).distances(points)
    out = np.empty(len(points))
    _nearest(points, tri, out)
    return out


class _IglSearch:
    """libigl's AABB tree over a triangle soup, for machines without the compiled search."""

    def __init__(self, tri: np.ndarray):
        import igl

        self.vertices = np.ascontiguousarray(tri, dtype=float).reshape(-1, 3)
        self.faces = np.arange(len(self.vertices), dtype=np.int64).reshape(-1, 3)
        self.tree: Any = igl.AABB()
        self.tree.init(self.vertices, self.faces)

    def distances(self, points: np.ndarray) -> np.ndarray:
        points = np.ascontiguousarray(points, dtype=float).reshape(-1, 3)
        if not len(points):
            return np.zeros(0)
        squared, _, _ = self.tree.squared_distance(self.vertices, self.faces, points)
        return np.sqrt(np.maximum(squared, 0.0))


class TriangleSearch:
    """points_to_triangles against one fixed set of triangles, searched many times: the
    hierarchy is built once (flatten_cli/_nearest.c holds its own copy of the triangles).

    tri : (t, 3, 3) float, at least one triangle
    """

    def __init__(self, tri: np.ndarray):
        if _nearest is None:
            self._igl: _IglSearch | None = _IglSearch(tri)
            return
        from ._nearest import tree

        self._igl = None
        self._tree = tree(np.ascontiguousarray(tri, dtype=float).reshape(-1, 3, 3))

    def distances(self, points: np.ndarray) -> np.ndarray:
        """(p,) the exact distance from each point (p, 3) to the nearest triangle."""
        if self._igl is not None:
            return self._igl.distances(points)
        from ._nearest import query

        points = np.ascontiguousarray(points, dtype=float).reshape(-1, 3)
        out = np.empty(len(points))
        if len(points):
            query(self._tree, points, out)
        return out


def lattice_weights(order: int) -> np.ndarray:
    """(m, 3) the barycentric weights of a lattice of the given order on a triangle, corners included:
    m = (order + 1) * (order + 2) / 2, in lattice_points' order."""
    i, j = np.meshgrid(np.arange(order + 1), np.arange(order + 1), indexing="ij")
    keep = i + j <= order
    w1, w2 = i[keep] / order, j[keep] / order
    return np.column_stack([1.0 - w1 - w2, w1, w2])


def lattice_points(vertices: np.ndarray, faces: np.ndarray, order: int = 4) -> np.ndarray:
    """Points of a barycentric lattice of the given order on every triangle, corners included:
    (t * (order + 1) * (order + 2) / 2, 3)."""
    return _on_triangles(lattice_weights(order), vertices[faces])


def _on_triangles(weights: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """(t * m, 3) the points of barycentric weights (m, 3) on each triangle (t, 3, 3), triangle by triangle."""
    w = weights[None, :, :, None]
    a, b, c = tri[:, None, 0], tri[:, None, 1], tri[:, None, 2]
    return (a * w[:, :, 0] + b * w[:, :, 1] + c * w[:, :, 2]).reshape(-1, 3)


def _longest_edges(tri: np.ndarray) -> np.ndarray:
    """(t,) the longest edge of each triangle (t, 3, 3)."""
    return np.linalg.norm(np.roll(tri, -1, axis=1) - tri, axis=2).max(axis=1)


def surface_samples(vertices: np.ndarray, faces: np.ndarray, spacing: float, limit: int = 2_000_000) -> np.ndarray:
    """Points (p, 3) that stand for the surface of a mesh: the vertices it uses, each triangle's centre, and
    on a triangle longer than twice ``spacing`` the inside of a barycentric lattice about that
    fine (a coarser one where the whole would pass ``limit`` points).

    Vertices and centres alone miss what lies inside a CAD export's long triangles (CGAL's mpi: a
    point 0.56 from the pieces inside a triangle whose corners and centre lie within 0.01).
    """
    v, f = np.asarray(vertices, dtype=float), np.asarray(faces)
    p = v[f]
    longest = _longest_edges(p)
    order = np.ceil(longest / max(spacing, 1e-300)).astype(np.int64) if spacing > 0 else np.ones(len(f), np.int64)
    order = np.minimum(order, 64)
    while True:  # (order + 1)(order + 2) / 2 points, less the corners, on each triangle above order 2
        count = int(np.where(order > 2, (order + 1) * (order + 2) // 2 - 3, 0).sum())
        if count <= limit or order.max() <= 2:
            break
        order = np.maximum(order // 2, 1)
    out = [v[np.unique(f)], p.mean(axis=1)]
    for k in np.unique(order[order > 2]):
        w = lattice_weights(int(k))
        w = w[(w < 1.0 - 1e-12).all(axis=1)]  # (the corners are the vertices)
        out.append(_on_triangles(w, p[order == k]))
    return np.vstack(out)


def farthest_on_triangles(search: TriangleSearch, vertices: np.ndarray, faces: np.ndarray, spacing: float,
                          order: int = 4, budget: int = 500_000) -> np.ndarray:
    """(t,) the largest distance from each triangle to what ``search`` holds, by a lattice of the
    given order, then a lattice about ``spacing`` fine on the triangles that may hide more.

    The distance moves by at most as much as the point does, so a triangle's largest distance is at
    most its lattice's largest plus how far a point can be from the lattice (a cell's circumradius, at
    most the longest edge over order times the square root of 3): the triangles where that bound passes
    the largest found are measured again finely, the likeliest first, up to ``budget`` points (a
    low-poly pig's facets at 0.6 tolerances apart gave 0.0039 where samples found 0.0058).
    """
    v, f = np.asarray(vertices, dtype=float), np.asarray(faces)
    if len(f) == 0:
        return np.zeros(0)
    per = (order + 1) * (order + 2) // 2
    out = search.distances(_on_triangles(lattice_weights(order), v[f])).reshape(len(f), per).max(axis=1)
    p = v[f]
    longest = _longest_edges(p)
    bound = out + longest / (np.sqrt(3.0) * order)  # (a lattice cell's farthest point from its corners)
    fine = np.minimum(np.ceil(longest / max(spacing, 1e-300)).astype(np.int64), 64)
    doubt = np.flatnonzero((bound > out.max()) & (fine > order))
    doubt = doubt[np.argsort(-bound[doubt])]
    cost = np.cumsum((fine[doubt] + 1) * (fine[doubt] + 2) // 2)
    doubt = doubt[cost <= budget]
    for k in np.unique(fine[doubt]):
        rows = doubt[fine[doubt] == k]
        w = lattice_weights(int(k))
        d = search.distances(_on_triangles(w, p[rows])).reshape(len(rows), len(w))
        out[rows] = np.maximum(out[rows], d.max(axis=1))
    return out
