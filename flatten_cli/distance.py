"""Exact point-to-triangle distances, vectorised, with a KD-tree to prune candidates."""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

__all__ = ["closest_points_on_triangles", "points_to_triangles"]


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


def _pair_distances(points: np.ndarray, tri: np.ndarray, pi: np.ndarray, ti: np.ndarray) -> np.ndarray:
    p = points[pi]
    t = tri[ti]
    q = closest_points_on_triangles(p, t[:, 0], t[:, 1], t[:, 2])
    return np.linalg.norm(p - q, axis=1)


FIRST_CANDIDATES = 4  # nearest lattice samples whose triangles are measured for every point


def _measure_candidates(pts: np.ndarray, tri: np.ndarray, cand: np.ndarray, rows: np.ndarray,
                        best: np.ndarray) -> None:
    """Lower best[rows] to the distance of each point to its candidate triangles (each once).

    cand : (len(rows), c) int triangle indices for the points pts[rows]
    """
    cand = np.sort(cand, axis=1)
    fresh = np.ones(cand.shape, dtype=bool)
    fresh[:, 1:] = cand[:, 1:] != cand[:, :-1]
    pi = np.broadcast_to(rows[:, None], cand.shape)[fresh]
    np.minimum.at(best, pi, _pair_distances(pts, tri, pi, cand[fresh]))


def _triangle_samples(tri: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Barycentric lattice points on every triangle, fine enough that no point of a triangle is
    farther than `cover` from one of them; long thin triangles get proportionally more.

    tri : (t, 3, 3) float ; returns samples (s, 3), owner (s,) int, cover float
    """
    edges = np.linalg.norm(tri - np.roll(tri, 1, axis=1), axis=2)
    longest = edges.max(axis=1)
    # Spacing of the size of a typical triangle: slivers (long rulings) get more samples, tiny
    # and degenerate triangles (at a pole) no more than their corners.
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    spacing = float(np.median(np.sqrt(2.0 * area))) + 1e-12 * float(longest.max()) + 1e-300
    order = np.clip(np.ceil(longest / spacing), 1, 64).astype(int)
    samples, owners = [], []
    cover = 0.0
    for q in np.unique(order):
        sel = np.flatnonzero(order == q)
        i, j = np.meshgrid(np.arange(q + 1), np.arange(q + 1), indexing="ij")
        keep = i + j <= q
        wi, wj = i[keep] / q, j[keep] / q
        t = tri[sel]
        pts = (t[:, None, 0] + wi[None, :, None] * (t[:, None, 1] - t[:, None, 0])
               + wj[None, :, None] * (t[:, None, 2] - t[:, None, 0]))
        samples.append(pts.reshape(-1, 3))
        owners.append(np.repeat(sel, len(wi)))
        # A point of a lattice cell is within (longest cell edge) / sqrt(3) of a cell corner.
        cover = max(cover, float(longest[sel].max() / q) / np.sqrt(3.0))
    return np.concatenate(samples), np.concatenate(owners), cover


def points_to_triangles(points: np.ndarray, tri: np.ndarray, k: int = 16, chunk: int = 100_000) -> np.ndarray:
    """Exact distance from every point to the nearest of the triangles.

    points  : (p, 3) float
    tri     : (t, 3, 3) float  triangle corners
    returns : (p,) float

    A KD-tree over lattice samples of the triangles names candidates; a triangle none of whose
    samples is among a point's k nearest is at least (k-th sample distance - cover) away, so
    where the best exact distance is below that bound the answer is exact; the remaining points
    take every triangle with a sample inside the bound's ball.
    """
    points = np.asarray(points, float)
    tri = np.asarray(tri, float)
    if len(tri) == 0:
        return np.full(len(points), np.inf)
    samples, owner, cover = _triangle_samples(tri)
    tree = cKDTree(samples)
    k = min(k, len(samples))
    best = np.empty(len(points))
    for start in range(0, len(points), chunk):
        pts = points[start : start + chunk]
        dist, idx = tree.query(pts, k=k)
        dist, idx = dist.reshape(len(pts), k), idx.reshape(len(pts), k)
        # The triangles of the few nearest samples first: any other triangle is at least the next
        # sample's distance minus the cover away. The rest of the k only where that is not enough.
        ub = np.full(len(pts), np.inf)
        first = min(FIRST_CANDIDATES, k)
        _measure_candidates(pts, tri, owner[idx[:, :first]], np.arange(len(pts)), ub)
        if first < k:
            again = np.flatnonzero(ub > dist[:, first] - cover)
            if len(again):
                _measure_candidates(pts, tri, owner[idx[again, first:]], again, ub)
        bound = dist[:, -1] - cover  # no triangle outside the k candidates can be nearer
        unsure = np.flatnonzero(ub > bound)
        if len(unsure):
            lists = tree.query_ball_point(pts[unsure], ub[unsure] + cover, return_sorted=False)
            counts = np.fromiter((len(x) for x in lists), dtype=np.int64, count=len(lists))
            if counts.sum():
                flat = np.concatenate([np.asarray(x, dtype=np.int64) for x in lists])
                who = np.repeat(unsure, counts)
                pairs = np.unique(np.column_stack([who, owner[flat]]), axis=0)
                dd = _pair_distances(pts, tri, pairs[:, 0], pairs[:, 1])
                np.minimum.at(ub, pairs[:, 0], dd)
        best[start : start + chunk] = ub
    return best
