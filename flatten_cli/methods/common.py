"""What the comparison methods share: dense surface samples, the two-way deviation of a set of
3D triangles from the surface, the handedness of a flat piece, its outline and its figures."""

from __future__ import annotations

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.spatial import cKDTree

from ..distance import points_to_triangles
from ..model import PieceStats
from ..surface import GridSurface

__all__ = [
    "surface_samples", "sample_weights", "grid_triangles", "deviation_both_ways", "triangles_to_surface",
    "surface_normals", "faces_outward", "edge_lengths", "edge_strain", "signed_areas", "areas_3d",
    "boundary_loop", "piece_stats", "free_boundary_length",
]

SAMPLE_BUDGET = 300_000  # surface samples for the deviation, at most


def _refined(params: np.ndarray, factor: int) -> np.ndarray:
    """The parameters with factor - 1 equally spaced values inserted in every interval."""
    t = np.linspace(0.0, 1.0, factor + 1)[:-1]
    inner = (params[:-1, None] + np.diff(params)[:, None] * t[None, :]).ravel()
    return np.concatenate([inner, params[-1:]])


def surface_samples(surface: GridSurface, budget: int = SAMPLE_BUDGET) -> np.ndarray:
    """Points of the spline surface on its grid refined in both directions, (a, b, 3) float.

    Refined by the largest whole factor that keeps the count within budget (at least the grid).
    """
    nv, nu, _ = surface.points.shape
    factor = max(1, int(np.sqrt(budget / max(nv * nu, 1))))
    v = _refined(surface.v, factor)
    u = _refined(surface.u, factor)
    rows = surface.rows(v)
    if surface.closed_u:
        rows[:, -1] = rows[:, 0]  # the periodic spline needs the ends equal bit for bit
    along_u = CubicSpline(surface.u, rows, axis=1, bc_type="periodic" if surface.closed_u else "not-a-knot")
    return np.asarray(along_u(u))


def sample_weights(grid: np.ndarray) -> np.ndarray:
    """(a * b,) the surface area each point of a (a, b, 3) grid stands for (a third of the areas
    of its triangles), so means over grid samples are means over the surface."""
    tri = grid_triangles(grid)
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    a, b, _ = grid.shape
    idx = np.arange(a * b).reshape(a, b)
    i, j, k, m = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel()
    corners = np.concatenate([np.stack([i, j, m], 1), np.stack([i, m, k], 1)])
    return np.bincount(corners.ravel(), weights=np.repeat(area / 3.0, 3), minlength=a * b)


def grid_triangles(grid: np.ndarray) -> np.ndarray:
    """(t, 3, 3) triangles of a (a, b, 3) point grid, every cell split a-b-d / a-d-c."""
    a, b, c, d = grid[:-1, :-1], grid[:-1, 1:], grid[1:, :-1], grid[1:, 1:]
    return np.concatenate([np.stack([a, b, d], axis=-2).reshape(-1, 3, 3),
                           np.stack([a, d, c], axis=-2).reshape(-1, 3, 3)])


def triangles_to_surface(pieces_tri: np.ndarray, surface_tri: np.ndarray) -> np.ndarray:
    """(t,) the largest distance to the surface triangulation (q, 3, 3) of each triangle's
    corners, edge midpoints and centroid; pieces_tri (t, 3, 3) float."""
    mid = 0.5 * (pieces_tri + np.roll(pieces_tri, -1, axis=1))
    probes = np.concatenate([pieces_tri, mid, pieces_tri.mean(axis=1, keepdims=True)], axis=1)  # (t, 7, 3)
    return points_to_triangles(probes.reshape(-1, 3), surface_tri).reshape(len(pieces_tri), 7).max(axis=1)


def deviation_both_ways(samples: np.ndarray, pieces_tri: np.ndarray,
                        surface_tri: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distances between the surface and a set of 3D triangles, both ways (exact point-triangle).

    samples     : (s, 3) float    dense points of the surface
    pieces_tri  : (t, 3, 3) float the triangles that approximate it
    surface_tri : (q, 3, 3) float a triangulation of the surface
    returns (s,) distances of the samples to the triangles, and (t,) triangles_to_surface.
    """
    return points_to_triangles(samples, pieces_tri), triangles_to_surface(pieces_tri, surface_tri)


def surface_normals(surface: GridSurface) -> tuple[np.ndarray, np.ndarray]:
    """Grid points and unit normals s_u x s_v where they are defined: (g, 3) and (g, 3)."""
    p = surface.points
    su = np.gradient(p, surface.u, axis=1)
    sv = np.gradient(p, surface.v, axis=0)
    n = np.cross(su, sv).reshape(-1, 3)
    length = np.linalg.norm(n, axis=1)
    ok = length > 1e-9 * max(float(length.max()), 1e-300)
    return p.reshape(-1, 3)[ok], n[ok] / length[ok, None]


def faces_outward(surface: GridSurface, tri3d: np.ndarray) -> bool:
    """Whether triangles (t, 3, 3), counter-clockwise in the plane in their corner order, show the
    side s_u x s_v of the surface (the side the divide-and-conquer pieces show): pieces are never
    mirrored, since sheet material has a right side."""
    points, normals = surface_normals(surface)
    if len(points) == 0 or len(tri3d) == 0:
        return True
    _, idx = cKDTree(points).query(tri3d.mean(axis=1))
    n3 = np.cross(tri3d[:, 1] - tri3d[:, 0], tri3d[:, 2] - tri3d[:, 0])
    return float(np.einsum("ij,ij->i", n3, normals[idx]).sum()) >= 0.0


def edge_lengths(points: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """(t, 3) lengths of the edges (0-1, 1-2, 2-0) of triangles tri (t, 3) into points (n, d)."""
    p = points[tri]
    return np.linalg.norm(p - np.roll(p, -1, axis=1), axis=2)


def edge_strain(points_3d: np.ndarray, flat: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """(t, 3) relative edge-length change (l' - l) / l from 3D to the plane; 0 for null edges."""
    l3 = edge_lengths(points_3d, tri)
    l2 = edge_lengths(flat, tri)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(l3 > 0, (l2 - l3) / l3, 0.0)


def signed_areas(flat: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """(t,) signed areas of flat triangles, positive when counter-clockwise."""
    a, b, c = flat[tri[:, 0]], flat[tri[:, 1]], flat[tri[:, 2]]
    return 0.5 * ((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0]))


def areas_3d(points_3d: np.ndarray, tri: np.ndarray) -> np.ndarray:
    p = points_3d[tri]
    return 0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1)


def boundary_loop(tri: np.ndarray, n_vertices: int) -> np.ndarray:
    """The boundary of a triangulated disc as one loop of vertex indices, in the direction of its
    counter-clockwise triangles (so counter-clockwise in the plane).

    tri : (t, 3) int ; returns (k,) int. Raises ValueError when the boundary is not one loop.
    The loop is ordered by pointer jumping over the successor array (log k vectorised rounds).
    """
    directed = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]])
    key = np.sort(directed, axis=1)
    _, inverse, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    boundary = directed[counts[inverse.ravel()] == 1]
    if len(boundary) == 0:
        raise ValueError("the triangulation has no boundary (a closed surface must be cut first)")
    succ = np.full(n_vertices, -1, dtype=np.int64)
    if len(np.unique(boundary[:, 0])) != len(boundary):
        raise ValueError("the boundary touches itself at a vertex")
    succ[boundary[:, 0]] = boundary[:, 1]
    start = int(boundary[0, 0])
    # distance along the chain to `start`, by pointer jumping (start is the chain's end)
    nxt = succ.copy()
    dist = np.where(succ >= 0, 1, 0).astype(np.int64)
    nxt[start] = start
    dist[start] = 0
    on = boundary[:, 0]
    for _ in range(int(np.ceil(np.log2(len(boundary) + 1))) + 1):
        dist[on] = dist[on] + dist[nxt[on]]
        nxt[on] = nxt[nxt[on]]
    if np.any(nxt[on] != start):
        raise ValueError("the boundary is more than one loop")
    return on[np.argsort(-dist[on], kind="stable")]


def piece_stats(points_3d: np.ndarray, flat: np.ndarray, tri: np.ndarray, v_range: tuple[float, float],
                max_deviation: float, mean_deviation: float, within: bool, diagonals: np.ndarray | None = None,
                rulings: int = 0) -> PieceStats:
    """The report figures of a flat piece.

    points_3d, flat : (n, 3), (n, 2) float  the piece's vertices in 3D and in the plane
    tri             : (t, 3) int
    diagonals       : (q, 2) int  the other diagonal of each quadrangle, whose flat length shows
                      how far the piece is from the quadrangles' 3D shape
    """
    strain = np.abs(edge_strain(points_3d, flat, tri))
    diag = 0.0
    if diagonals is not None and len(diagonals):
        d3 = np.linalg.norm(points_3d[diagonals[:, 0]] - points_3d[diagonals[:, 1]], axis=1)
        d2 = np.linalg.norm(flat[diagonals[:, 0]] - flat[diagonals[:, 1]], axis=1)
        ok = d3 > 0
        diag = float(np.max(np.abs(d2[ok] - d3[ok]) / d3[ok])) if ok.any() else 0.0
    return PieceStats(
        v_range=(float(v_range[0]), float(v_range[1])),
        max_deviation=float(max_deviation), mean_deviation=float(mean_deviation),
        area_3d=float(areas_3d(points_3d, tri).sum()), area_flat=float(np.abs(signed_areas(flat, tri)).sum()),
        max_edge_strain=float(strain.max()) if strain.size else 0.0, developability=0.0,
        diagonal_strain=diag, within_tolerance=bool(within), rulings=int(rulings), ruled_fallback=False,
    )


def free_boundary_length(points: np.ndarray, closed_u: bool, closed_v: bool) -> float:
    """Length of the surface's own boundary (not a seam of a closed direction, not a pole), from
    its grid (nv, nu, 3): what a pattern's outlines trace without being a seam to sew."""
    total = 0.0
    if not closed_v:
        for row in (points[0], points[-1]):
            total += float(np.linalg.norm(np.diff(row, axis=0), axis=1).sum())
    if not closed_u:
        for col in (points[:, 0], points[:, -1]):
            total += float(np.linalg.norm(np.diff(col, axis=0), axis=1).sum())
    return total
