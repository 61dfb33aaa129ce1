"""The mesh simplified as far as the tolerance allows: quadric edge collapse (fast-simplification),
the amount found by bisection on the measured deviation, both ways, with exact point-to-triangle
distances. Its triangles are the flat facets the pieces are made of, so this deviation is the
pattern's deviation.

Scan noise, bumps and tiny handles smaller than the tolerance are collapsed away here: they
make no piece of their own, and the facets over them are measured against them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..distance import TriangleSearch, farthest_on_triangles, lattice_points, lattice_weights, surface_samples
from .clean import CleanMesh

__all__ = ["Simplified", "simplify_within", "rim_edges", "split_peaks", "flip_slivers", "drop_rim_slivers",
           "snap_to_rim", "snap_to_tips", "BUDGET", "SAMPLE_SPACING"]

RIM_FRACTION = 0.25  # a facets' rim corner farther than this share of the tolerance out past the input's rim goes on it
_RIM_STEPS = np.array([1.0, 0.75, 0.5, 0.25])  # shares of the way a corner is moved, tried in turn
RIM_NEAR = 1.1  # ... where the input's rim is at most this many times as far as the input itself
TIP_FRACTION = 0.25  # an input vertex this share of the tolerance off the facets ...
TIP_ISOLATION = 1.5  # ... and this many times as far as each of its neighbours is a tip (a horn's point)
TIP_TOP = 0.75  # ... if it is at least this share of the farthest (the deviation's points: a corner moved elsewhere
#   on a thin part made two sheets' facets cross, the mannequin-devil at 0.5 % failed the seam test)
RIM_SLIVER_FRACTION = 0.1  # a facet along the rim lower than this share of the tolerance is dropped
SLIVER_FRACTION = 0.25  # a facet lower than this share of the tolerance is flipped (the seam check's reach is 1/20)
FLAT_SLIVER_FRACTION = 0.005  # where flipping those leaves the budget, only facets lower than this share are flipped
SAMPLE_SPACING = 0.25  # the input is measured at points this share of the tolerance apart (and its vertices)
BUDGET = 0.8  # share of the tolerance the facets may use; the rest covers what sampling misses
_PRE_SIMPLIFY = (200_000, 40_000)  # a larger mesh is first simplified to these sizes, each measured once
BOUNDARY_WEIGHT = 100.0  # VTK's weight of an open boundary's constraint planes (1 lets a scan's rim erode)
SCAN_FACES = 5_000  # ... if it has this many (a 2.5k-triangle CAD export got long rim facets the seam check failed)
STUCK_SHARE = 0.2  # an open mesh keeping more of its triangles is tried with boundary constraints
ISLAND_FACES = 200  # a part of the mesh with fewer triangles (and under ISLAND_SHARE of them) is not simplified
ISLAND_SHARE = 0.01  # (a model built of small parts, a low-poly ant's legs, is simplified as a whole)
_PROBE = 120_000  # points of the input measured during the bisection (all of them at the end)
_TIP_ROUNDS = 4  # rounds of corners put on tips (a tip's neighbour can be the next tip once it is met)
_FLIP_ROUNDS = 8  # rounds of sliver flips (a flip can leave a sliver beside it, flipped the next round)
_FLIP_FACING = 0.5  # a flip of a non-convex quadrangle: both new facets within 60 degrees of the neighbour's normal
PEAK_SHARE = 0.8  # a facet (or input triangle) farther off than this share of the deviation ...
PEAK_COUNT = 8  # ... in fewer than this many places is a lonely peak, split at its farthest point (a sampling
#   check misses one facet's peak: head.ply at 0.5 % reported 0.066 where random samples found 0.046)
PEAK_MARGIN = 0.05  # ... if it stands out by this share of the tolerance too (below, what it hides is negligible)
_PEAK_ROUNDS = 3
_PEAK_CANDIDATES = 64  # facets measured finely for their peak (the farthest by the coarse lattice)
_PEAK_POINTS = 2000  # more input points than this near the largest distance: no lonely peak
_PEAK_EDGE = 0.1  # a peak this close (barycentric) to a facet's edge splits the edge and both its facets


@dataclass(frozen=True)
class Simplified:
    """vertices (n, 3), faces (t, 3); deviation: the largest distance measured both ways."""

    vertices: np.ndarray
    faces: np.ndarray
    deviation: float
    to_surface: float  # largest distance of the facets' samples to the input
    from_surface: float  # largest distance of the input's points to the facets


def _both_ways(search: TriangleSearch, points: np.ndarray, v: np.ndarray, f: np.ndarray,
               tolerance: float) -> tuple[float, float]:
    """(facets to surface, surface to facets): the largest distance of the facets (v, f) to the input
    held by search, and of the input's points to the facets."""
    to_surface = float(farthest_on_triangles(search, v, f, SAMPLE_SPACING * tolerance).max(initial=0.0))
    return to_surface, float(TriangleSearch(v[f]).distances(points).max())


def _onto_tips(v: np.ndarray, f: np.ndarray, fixed: np.ndarray, deviation: tuple[float, float], mesh: CleanMesh,
               search: TriangleSearch, points: np.ndarray, tolerance: float
               ) -> tuple[np.ndarray, tuple[float, float], np.ndarray, bool]:
    """One round of facet corners put on the input's tips (snap_to_tips, not the ``fixed`` corners), kept
    only where the deviation (to surface, from surface) falls: (v, deviation, fixed, whether any moved)."""
    tipped = snap_to_tips(v, f, mesh, TIP_FRACTION * tolerance, fixed)
    if tipped is v:
        return v, deviation, fixed, False
    after = _both_ways(search, points, tipped, f, tolerance)
    if max(after) >= max(deviation):
        return v, deviation, fixed, False
    return tipped, after, fixed | (tipped != v).any(axis=1), True


def _corners_and_centres(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    return np.vstack([v, v[f].mean(axis=1)])


def _surface_points(mesh: CleanMesh, tolerance: float) -> np.ndarray:
    return surface_samples(mesh.vertices, mesh.faces, SAMPLE_SPACING * tolerance)


def _islands(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    """(t,) bool: the faces of parts under ISLAND_FACES triangles and ISLAND_SHARE of the mesh."""
    from .slicing import mesh_components

    _, _, part = mesh_components(len(v), f)
    return (np.bincount(part) < min(ISLAND_FACES, ISLAND_SHARE * len(f)))[part]


def _collapse(v: np.ndarray, f: np.ndarray, keep: int, island: np.ndarray,
              open_mesh: bool = False, keep_rim: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """About ``keep`` triangles by quadric edge collapse. Parts of the mesh with fewer than
    ISLAND_FACES triangles and ISLAND_SHARE of all (a scan's debris) are kept as they are: a collapse over the whole
    mesh deletes them, and then no reduction at all meets the deviation budget.

    open_mesh: VTK's quadric decimation with boundary constraints (measured on a range scan: 10k
    facets within 0.38 mm where fast-simplification, which erodes the rim's spikes, leaves 5.5 mm;
    5x slower, and its long facets along a rim can part from a neighbour's at a grazing angle);
    keep_rim: VTK's vertex decimation, which never deletes a rim vertex (a STEP face's rim is its
    neighbours' too: a coarser one would meet theirs in only some of its points);
    else fast-simplification."""
    from .clean import clean_mesh

    reduction = 1.0 - keep / max(len(f), 1)
    if reduction <= 0:
        return v, f
    bulk = f[~island]
    reduction = 1.0 - max(keep - int(island.sum()), 4) / max(len(bulk), 1)
    if reduction <= 0 or len(bulk) == 0:
        return v, f
    if keep_rim:
        import pyvista as pv

        poly = pv.PolyData(v, np.hstack([np.full((len(bulk), 1), 3), bulk]).ravel())
        out = poly.decimate_pro(float(reduction), preserve_topology=True, boundary_vertex_deletion=False,
                                splitting=False)
        v2, f2 = np.asarray(out.points, dtype=float), np.asarray(out.faces, dtype=np.int64).reshape(-1, 4)[:, 1:]
    elif open_mesh:
        import pyvista as pv

        poly = pv.PolyData(v, np.hstack([np.full((len(bulk), 1), 3), bulk]).ravel())
        out = poly.decimate(float(reduction), boundary_constraints=True, boundary_weight=BOUNDARY_WEIGHT)
        v2, f2 = np.asarray(out.points, dtype=float), np.asarray(out.faces, dtype=np.int64).reshape(-1, 4)[:, 1:]
    else:
        import fast_simplification

        v2, f2 = fast_simplification.simplify(v, bulk, target_reduction=float(reduction), agg=7)
        v2, f2 = np.asarray(v2, dtype=float), np.asarray(f2, dtype=np.int64)
    if len(f2) == 0:  # (a part a few facets large at a tolerance as large as itself: collapsed to nothing)
        return v, f
    if island.any():
        f2 = np.vstack([f2, f[island] + len(v2)])
        v2 = np.vstack([v2, v])
    # collapses can leave two vertices on one point, or a facet with no area: welded and dropped
    out = clean_mesh(v2, f2)
    return out.vertices, out.faces


def flip_slivers(v: np.ndarray, f: np.ndarray, min_height: float) -> np.ndarray:
    """Faces (t, 3) with every sliver (a facet whose corner lies within min_height of its longest
    edge) flipped with its neighbour across that edge, where the flip makes both facets taller.

    Such a corner moves less than min_height off the surface, but its two short edges would run
    along the neighbour's edge a hair apart: no seam could be sewn there. All slivers are judged
    at once; where two flips want one facet (or make one edge), the thinner sliver's flip goes
    first and the other waits for the next round (were both to wait, they would wait for ever).

    The flip may not fold the facets over: the quadrangle is convex in its mean plane, or the two
    new facets face the way the neighbour does (a sliver standing up from the neighbour along a
    scan's rim, folded back over it, makes no convex quadrangle, but its flip lays two facets
    beside its corner in the neighbour's plane).
    """
    from .clean import edge_table

    f = f.copy()
    n = len(v) + 1
    for _ in range(_FLIP_ROUNDS):
        p = v[f]
        lengths = np.linalg.norm(np.roll(p, -1, axis=1) - p, axis=2)  # edge k: corner k -> k + 1
        area2 = np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1)
        longest = lengths.argmax(axis=1)
        height = area2 / np.maximum(lengths.max(axis=1), 1e-300)
        sliver = np.flatnonzero(height < min_height)
        if len(sliver) == 0:
            break
        edges, _, nb = edge_table(f)
        k = longest[sliver]
        g = nb[sliver, k]
        sliver, k, g = sliver[g >= 0], k[g >= 0], g[g >= 0]
        a, b, c = f[sliver, k], f[sliver, (k + 1) % 3], f[sliver, (k + 2) % 3]
        other = f[g]
        d = other[np.arange(len(g)), np.argmax((other != a[:, None]) & (other != b[:, None]), axis=1)]
        existing = edges[:, 0] * n + edges[:, 1]  # sorted pairs, each once
        key = np.minimum(c, d) * n + np.maximum(c, d)
        first = np.array([[a, d, c], [d, b, c]]).transpose(2, 0, 1)  # (m, 2, 3)
        q = v[first]
        normal = np.cross(q[..., 1, :] - q[..., 0, :], q[..., 2, :] - q[..., 0, :])  # (m, 2, 3)
        longest = np.linalg.norm(np.roll(q, -1, axis=2) - q, axis=-1).max(axis=-1)
        new_height = np.linalg.norm(normal, axis=-1) / np.maximum(longest, 1e-300)  # (0 where two corners are one)
        unit = normal / np.maximum(np.linalg.norm(normal, axis=-1, keepdims=True), 1e-300)
        pg = v[other]
        ng = np.cross(pg[:, 1] - pg[:, 0], pg[:, 2] - pg[:, 0])
        ng /= np.maximum(np.linalg.norm(ng, axis=1, keepdims=True), 1e-300)
        facing = (np.einsum("ij,ij->i", unit[:, 0], ng) > _FLIP_FACING) & (
            np.einsum("ij,ij->i", unit[:, 1], ng) > _FLIP_FACING)
        ok = ~np.isin(key, existing) & (_convex(v[a], v[d], v[b], v[c]) | facing)
        ok &= new_height.min(axis=1) > height[sliver]
        # one flip per facet and per new edge: the thinnest sliver first (ties by its index)
        rank = np.empty(len(sliver), dtype=np.int64)
        rank[np.lexsort((sliver, height[sliver]))] = np.arange(len(sliver))
        big = np.iinfo(np.int64).max
        claim = np.full(len(f), big, dtype=np.int64)
        cand = np.flatnonzero(ok)
        np.minimum.at(claim, sliver[cand], rank[cand])
        np.minimum.at(claim, g[cand], rank[cand])
        ok &= (claim[sliver] == rank) & (claim[g] == rank)
        cand = np.flatnonzero(ok)
        if len(cand):
            ukey, inverse = np.unique(key[cand], return_inverse=True)
            key_claim = np.full(len(ukey), big, dtype=np.int64)
            np.minimum.at(key_claim, inverse, rank[cand])
            ok[cand] = key_claim[inverse] == rank[cand]
        if not ok.any():
            break
        f[sliver[ok]] = first[ok, 0]
        f[g[ok]] = first[ok, 1]
    return f


def drop_rim_slivers(v: np.ndarray, f: np.ndarray, min_height: float) -> np.ndarray:
    """Faces (t', 3) without the slivers along the rim: a facet whose longest edge is on the rim,
    whose corner opposite lies within min_height of that edge, and whose two other edges are
    inside the facets (the corner then joins the rim: a facet does not hang by one corner).

    Such a sliver has no neighbour to flip with, and as a piece of its own its outline's long
    side runs a hair from its two short ones, along the neighbouring piece's outline: no seam
    could be sewn (CGAL's ALSTOM_TEST4 at 1 %: a 17 mm sliver 0.04 mm high). What it covered
    lies within min_height of its neighbours' edges.
    """
    from .clean import edge_table

    p = v[f]
    lengths = np.linalg.norm(np.roll(p, -1, axis=1) - p, axis=2)  # edge k: corner k -> k + 1
    height = np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1) / np.maximum(
        lengths.max(axis=1), 1e-300)
    longest = lengths.argmax(axis=1)
    _, _, nb = edge_table(f)
    rows = np.arange(len(f))
    sliver = (height < min_height) & (nb[rows, longest] < 0)
    sliver &= (nb[rows, (longest + 1) % 3] >= 0) & (nb[rows, (longest + 2) % 3] >= 0)
    if not sliver.any():
        return f
    rim = np.zeros(len(v), dtype=bool)
    rim[f[nb < 0]] = rim[np.roll(f, -1, axis=1)[nb < 0]] = True  # (both ends of each rim edge k)
    sliver &= ~rim[f[rows, (longest + 2) % 3]]  # (else its corner would be on the rim twice)
    # two slivers side by side: the thinner goes, the other is judged again next time
    ok = sliver.copy()
    for k in (1, 2):
        beside = nb[rows, (longest + k) % 3]
        thinner = (height[beside] < height) | ((height[beside] == height) & (beside < rows))
        ok &= ~(sliver[beside] & thinner)
    return f if not ok.any() else f[~ok]


def snap_to_rim(v: np.ndarray, f: np.ndarray, mesh: CleanMesh, search: TriangleSearch, reach: float) -> np.ndarray:
    """Vertices (n, 3): each corner on the facets' rim that lies farther than ``reach`` from the
    input, out past the input's rim (its nearest point of the input is on that rim), moved to
    that nearest point; v itself where none moves.

    A quadric collapse with boundary constraints places a ragged scan rim's corners where the
    constraint planes of its spikes meet: up to most of the budget out in the air, on corners
    that hold a square millimetre of facets between them. The pattern's largest deviation is
    then a point that surface sampling rarely comes near (a range scan at 0.5 %: 0.96 mm exact,
    0.65 to 0.82 mm by 200k samples, by the seed). A corner moved back on the rim leaves its
    facets nearer the input; where a facet would turn over, its corners stay.
    """
    from scipy.spatial import cKDTree

    rim = rim_edges(f)
    ring = rim_edges(mesh.faces)
    if len(rim) == 0 or len(ring) == 0:
        return v
    corner = np.unique(rim)
    gap = search.distances(v[corner])
    corner, gap = corner[gap > reach], gap[gap > reach]
    if len(corner) == 0:
        return v
    a, b = mesh.vertices[ring[:, 0]], mesh.vertices[ring[:, 1]]
    k = min(16, len(ring))
    _, idx = cKDTree(0.5 * (a + b)).query(v[corner], k=k)
    idx = idx.reshape(len(corner), k)
    best, target = np.full(len(corner), np.inf), v[corner].copy()
    for j in range(k):
        p, q = a[idx[:, j]], b[idx[:, j]]
        t = np.clip(np.einsum("ij,ij->i", v[corner] - p, q - p) / np.maximum(np.einsum("ij,ij->i", q - p, q - p),
                                                                             1e-300), 0.0, 1.0)
        point = p + t[:, None] * (q - p)
        dist = np.linalg.norm(v[corner] - point, axis=1)
        nearer = dist < best
        best[nearer], target[nearer] = dist[nearer], point[nearer]
    on_rim = best <= RIM_NEAR * gap  # the input's nearest point is on its rim, or just inside it
    corner, target = corner[on_rim], target[on_rim]
    if len(corner) == 0:
        return v
    # each corner goes as far toward its point as no facet of it turns by 60 degrees or more
    before = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    before /= np.maximum(np.linalg.norm(before, axis=1, keepdims=True), 1e-300)
    step = np.zeros(len(v), dtype=np.int64)  # into _RIM_STEPS, per vertex
    share = np.append(_RIM_STEPS, 0.0)
    while True:  # (a facet turns only by a corner that moves, and every round one moves less)
        out = v.copy()
        out[corner] += share[step[corner]][:, None] * (target - v[corner])
        after = np.cross(out[f[:, 1]] - out[f[:, 0]], out[f[:, 2]] - out[f[:, 0]])
        after /= np.maximum(np.linalg.norm(after, axis=1, keepdims=True), 1e-300)
        turned = np.einsum("ij,ij->i", before, after) < 0.5
        if not turned.any():
            break
        back = np.zeros(len(v), dtype=bool)
        back[f[turned].ravel()] = True
        back[corner] &= step[corner] < len(_RIM_STEPS)
        if not back[corner].any():  # (a facet of no area turns by itself)
            break
        step[back] += 1
    if not (step[corner] < len(_RIM_STEPS)).any():
        return v
    return out


def snap_to_tips(v: np.ndarray, f: np.ndarray, mesh: CleanMesh, reach: float,
                 fixed: np.ndarray | None = None) -> np.ndarray:
    """Vertices (n, 3): for each tip of the input (a vertex farther than ``reach`` from the facets,
    at least TIP_TOP of the farthest, and more than TIP_ISOLATION times as far as each of its
    neighbours), the facets' nearest corner moved onto
    it (not a ``fixed`` corner: one put on a tip before); v itself where none moves.

    The facets cut a sharp tip off (a horn's point): the pattern's largest deviation is then one
    input vertex whose neighbours lie near the facets, a point on a few square tenths of a
    millimetre that surface sampling rarely comes near (CGAL's mannequin-devil at 0.5 %: 0.188
    exact, 0.131 by the shared checker's samples). A facet corner on the tip leaves the facets
    nearer the input there; each corner goes as far toward its tip as no facet of it turns by 60
    degrees or more.
    """
    from scipy.spatial import cKDTree

    from .clean import edge_table

    mv = mesh.vertices
    gap = TriangleSearch(v[f]).distances(mv)
    edges, _, _ = edge_table(mesh.faces)
    around = np.zeros(len(mv))
    np.maximum.at(around, edges[:, 0], gap[edges[:, 1]])
    np.maximum.at(around, edges[:, 1], gap[edges[:, 0]])
    tips = np.flatnonzero((gap > max(reach, TIP_TOP * float(gap.max()))) & (gap > TIP_ISOLATION * around))
    if len(tips) == 0:
        return v
    tips = tips[np.argsort(-gap[tips])]
    free = np.flatnonzero(np.ones(len(v), dtype=bool) if fixed is None else ~fixed)
    if len(free) == 0:
        return v
    _, nearest = cKDTree(v[free]).query(mv[tips])
    corner = free[nearest]
    corner, first = np.unique(corner, return_index=True)  # (the farthest tip of each corner)
    tips = tips[first]
    before = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    before /= np.maximum(np.linalg.norm(before, axis=1, keepdims=True), 1e-300)
    out = v.copy()
    for share in _RIM_STEPS:  # each corner as far toward its tip as no facet of it turns by 60 degrees
        trial = out.copy()
        trial[corner] = v[corner] + share * (mv[tips] - v[corner])
        after = np.cross(trial[f[:, 1]] - trial[f[:, 0]], trial[f[:, 2]] - trial[f[:, 0]])
        after /= np.maximum(np.linalg.norm(after, axis=1, keepdims=True), 1e-300)
        turned = np.zeros(len(v), dtype=bool)
        turned[f[np.einsum("ij,ij->i", before, after) < 0.5].ravel()] = True
        go = ~turned[corner]
        out[corner[go]] = trial[corner[go]]
        corner, tips = corner[~go], tips[~go]
        if len(corner) == 0:
            break
    return out if (out != v).any() else v


def split_peaks(v: np.ndarray, f: np.ndarray, mesh: CleanMesh, search: TriangleSearch,
                tolerance: float, shared_rim: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """(vertices, faces) with each lonely peak of the deviation split at its farthest point, both ways.

    Where fewer than PEAK_COUNT facets (or input triangles) come within PEAK_SHARE of the largest
    distance, and it stands out by PEAK_MARGIN of the tolerance, the largest is one spot that a
    check by random samples misses, and the deviation reported would look overstated: a facet's
    farthest point gets the input's nearest point as a new corner, and an input point farthest
    from the facets becomes a corner of its nearest facet. With shared_rim no rim edge is split.
    Returns v, f themselves where there is no such peak.
    """
    from .clean import edge_table

    out_v, out_f = v, f
    # the input's corners and centres: a point inside a long triangle split in made spikes (a teapot at 1 %)
    points = _corners_and_centres(mesh.vertices, mesh.faces)
    for _ in range(_PEAK_ROUNDS):
        if len(out_f) <= PEAK_COUNT:
            break
        margin = PEAK_MARGIN * tolerance
        splits = _input_peaks(out_v, out_f, points, margin) + _facet_peaks(out_v, out_f, mesh, search, margin)
        if not splits:
            break
        _, _, neighbours = edge_table(out_f)
        out_v, out_f = _split_at(out_v, out_f, neighbours, splits, shared_rim)
    return out_v, out_f


def _lonely(per: np.ndarray, margin: float) -> np.ndarray:
    """Indices of the values that stand out: above 1 / PEAK_SHARE of the PEAK_COUNT-th largest, and
    above it by margin."""
    if len(per) <= PEAK_COUNT:
        return np.zeros(0, dtype=np.int64)
    ref = float(np.partition(per, -PEAK_COUNT)[-PEAK_COUNT])
    return np.flatnonzero(per > max(ref / PEAK_SHARE, ref + margin))


def _facet_peaks(v: np.ndarray, f: np.ndarray, mesh: CleanMesh, search: TriangleSearch, margin: float) -> list:
    """(facet, point, barycentric) for each facet whose farthest point from the input is a lonely peak:
    the point is the input's nearest point to it."""
    coarse = search.distances(lattice_points(v, f)).reshape(len(f), -1).max(axis=1)
    top = np.argsort(coarse)[::-1][:_PEAK_CANDIDATES]
    order = 12
    lattice = lattice_points(v, f[top], order).reshape(len(top), -1, 3)
    fine = search.distances(lattice.reshape(-1, 3)).reshape(len(top), -1)
    per = coarse.copy()
    per[top] = np.maximum(coarse[top], fine.max(axis=1))
    peaks = [(int(t), int(np.flatnonzero(top == t)[0])) for t in _lonely(per, margin) if (top == t).any()]
    if not peaks:
        return []
    farthest = [lattice[row, int(np.argmax(fine[row]))] for _, row in peaks]
    weights = lattice_weights(order)
    _, on_input = _NearestTriangles(mesh.vertices[mesh.faces]).nearest(np.array(farthest))
    return [(t, point, weights[int(np.argmax(fine[row]))]) for (t, row), point in zip(peaks, on_input, strict=True)]


def _input_peaks(v: np.ndarray, f: np.ndarray, points: np.ndarray, margin: float) -> list:
    """(facet, point, barycentric) for the input's points farthest from the facets, where they are a
    lonely peak: the farthest point near each of the few facets they are nearest, put in it.
    points: the input's points to measure."""
    d = TriangleSearch(v[f]).distances(points)
    top = float(d.max())
    near = np.flatnonzero(d >= min(PEAK_SHARE * top, top - margin))
    if top <= margin or len(near) > _PEAK_POINTS:
        return []
    near = near[np.argsort(d[near])[::-1]]
    tri = v[f]
    facets, closest = _NearestTriangles(tri).nearest(points[near])
    found: dict[int, tuple[np.ndarray, np.ndarray]] = {}
    for k, facet, c in zip(near, facets, closest, strict=True):
        if facet not in found:
            a, b, cc = tri[facet]
            w12 = np.linalg.lstsq(np.column_stack([b - a, cc - a]), c - a, rcond=None)[0]
            found[int(facet)] = (points[k], np.array([1.0 - w12.sum(), w12[0], w12[1]]))
        if len(found) >= PEAK_COUNT:
            return []
    return [(facet, point, weights) for facet, (point, weights) in found.items()]


class _NearestTriangles:
    """The nearest of some triangles (m, 3, 3) to points, among those with the nearest centroids: a
    few points' exact nearest points, without the hierarchy TriangleSearch builds for many."""

    def __init__(self, tri: np.ndarray):
        from scipy.spatial import cKDTree

        self.tri = tri
        self.tree = cKDTree(tri.mean(axis=1))

    def nearest(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(k,) the triangle nearest each point (k, 3), and (k, 3) its nearest point there."""
        from ..distance import closest_points_on_triangles

        k = min(_PEAK_CANDIDATES, len(self.tri))
        _, near = self.tree.query(points, k=k)
        near = np.asarray(near).reshape(len(points), k)
        p = np.repeat(points, k, axis=0)
        t = self.tri[near.reshape(-1)]
        c = closest_points_on_triangles(p, t[:, 0], t[:, 1], t[:, 2]).reshape(len(points), k, 3)
        best = np.argmin(np.linalg.norm(c - points[:, None], axis=2), axis=1)
        rows = np.arange(len(points))
        return near[rows, best], c[rows, best]


def _split_at(v: np.ndarray, f: np.ndarray, neighbours: np.ndarray, splits: list,
              shared_rim: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Each (facet, point, weights) made a new corner: in the facet (three facets) or, near an edge, in
    the edge (its two facets two each); a facet wanted twice is split once this round."""
    touched = np.zeros(len(f), dtype=bool)
    keep = np.ones(len(f), dtype=bool)
    points: list[np.ndarray] = []
    extra: list[tuple[int, int, int]] = []
    for t, point, weights in splits:
        k = int(np.argmin(weights))  # the corner the point lies farthest from
        edge = (k + 1) % 3  # the edge opposite that corner: corner k + 1 -> k + 2
        near_edge = weights[k] < _PEAK_EDGE
        g = int(neighbours[t, edge]) if near_edge else -1
        if near_edge and g < 0 and shared_rim:
            continue  # (the rim's points are shared with what lies beyond it: a STEP face's neighbours)
        if touched[t] or (g >= 0 and touched[g]) or weights.max() > 1.0 - _PEAK_EDGE:
            continue  # (a point at a corner would make facets of no area: the corner is the peak's)
        n = len(v) + len(points)
        points.append(point)
        a, b, c = (int(x) for x in f[t])
        touched[t], keep[t] = True, False
        if weights[k] >= _PEAK_EDGE:
            extra += [(a, b, n), (b, c, n), (c, a, n)]
            continue
        x, y, z = (int(f[t, (k + i) % 3]) for i in (1, 2, 0))  # the edge x -> y, z opposite
        extra += [(x, n, z), (n, y, z)]
        if g >= 0:
            touched[g], keep[g] = True, False
            w = int(next(c for c in f[g] if c != x and c != y))
            extra += [(y, n, w), (n, x, w)]
    if not points:
        return v, f
    return np.vstack([v, np.array(points)]), np.vstack([f[keep], np.array(extra, dtype=np.int64)])


def rim_edges(f: np.ndarray) -> np.ndarray:
    """(e, 2) the edges of only one facet."""
    e = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    n = int(f.max()) + 1
    key, counts = np.unique(e[:, 0] * n + e[:, 1], return_counts=True)
    key = key[counts == 1]
    return np.column_stack([key // n, key % n])


def _convex(a: np.ndarray, d: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """(m,) bool: whether each quadrangle a, d, b, c (m, 3 each; in this order around) is convex in
    its mean plane: its diagonals a-b and d-c cross."""
    nrm = np.cross(b - a, d - c)
    size = np.linalg.norm(nrm, axis=1)
    e1 = (b - a) / np.maximum(np.linalg.norm(b - a, axis=1, keepdims=True), 1e-300)
    e2 = np.cross(nrm / np.maximum(size, 1e-300)[:, None], e1)

    def xy(p: np.ndarray) -> np.ndarray:
        return np.column_stack([np.einsum("ij,ij->i", p - a, e1), np.einsum("ij,ij->i", p - a, e2)])

    pa, pb, pc, pd = xy(a), xy(b), xy(c), xy(d)

    def side(p: np.ndarray, q: np.ndarray, r: np.ndarray) -> np.ndarray:
        return (q[:, 0] - p[:, 0]) * (r[:, 1] - p[:, 1]) - (q[:, 1] - p[:, 1]) * (r[:, 0] - p[:, 0])

    return (size > 0) & (side(pa, pb, pc) * side(pa, pb, pd) < 0) & (side(pc, pd, pa) * side(pc, pd, pb) < 0)


def _deviation(v: np.ndarray, f: np.ndarray, probe: np.ndarray, search: TriangleSearch) -> tuple[float, float]:
    """(facets to surface, surface probe points to facets)."""
    if len(f) == 0:
        return np.inf, np.inf
    # a fine mesh is sampled at its corners and centres; coarse facets need the lattice inside them
    samples = _corners_and_centres(v, f) if len(f) > 20_000 else lattice_points(v, f)
    to_surface = float(search.distances(samples).max())
    from_surface = float(TriangleSearch(v[f]).distances(probe).max())
    return to_surface, from_surface


def simplify_within(mesh: CleanMesh, tolerance: float, moved: float = 0.0, shared_rim: bool = False) -> Simplified:
    """The coarsest quadric simplification found whose deviation is within BUDGET * tolerance,
    less ``moved`` (how far the mesh was already moved from the input).

    Bisection on the number of triangles kept (on a log scale); a result is accepted only by its
    measured deviation, so the answer is never worse than the budget, and the input itself
    (deviation 0) is the fallback. An open scan (SCAN_FACES or more) that keeps more than STUCK_SHARE of its triangles
    so (fast-simplification erodes a ragged scan's rim) is simplified again with VTK's boundary
    constraints, and the one with fewer facets is kept.
    shared_rim: the rim's points are shared with what lies beyond it (a STEP face's neighbours): no
    peak splits a rim edge.
    """
    from .clean import edge_table

    v, f = mesh.vertices, mesh.faces
    search = TriangleSearch(v[f])  # the input as measured by both passes
    points = _surface_points(mesh, tolerance)  # what the facets are accepted by
    corners = _corners_and_centres(v, f)  # what the bisection steers by (it is measured again on points)
    rng = np.random.default_rng(0)
    probe = corners if len(corners) <= _PROBE else corners[rng.choice(len(corners), _PROBE, replace=False)]
    import copy

    found = _simplify(mesh, tolerance, moved, False, search, points, probe, copy.deepcopy(rng), shared_rim)
    if (not shared_rim and len(f) >= SCAN_FACES and len(found.faces) > STUCK_SHARE * len(f)
            and (edge_table(f)[2] < 0).any()):
        constrained = _simplify(mesh, tolerance, moved, True, search, points, probe, rng, shared_rim)
        if len(constrained.faces) < len(found.faces):
            return constrained
    return found


def _simplify(mesh: CleanMesh, tolerance: float, moved: float, open_mesh: bool, search: TriangleSearch,
              points: np.ndarray, probe: np.ndarray, rng: np.random.Generator, shared_rim: bool = False) -> Simplified:
    budget = BUDGET * tolerance - moved
    v, f = mesh.vertices, mesh.faces
    base_v, base_f, spent = v, f, 0.0
    for size in _PRE_SIMPLIFY:  # collapse the bulk first, measured, then bisect on the smaller mesh
        if len(base_f) <= 2 * size:
            continue
        pv_, pf = _collapse(base_v, base_f, size, _islands(base_v, base_f), open_mesh, shared_rim)
        t, s = _deviation(pv_, pf, probe, search)
        if max(t, s) >= 0.25 * budget:
            break
        base_v, base_f, spent = pv_, pf, max(t, s)
    best: tuple[np.ndarray, np.ndarray, float, float] = (v, f, 0.0, 0.0)
    lo, hi = 4.0, float(len(base_f))  # triangles kept: hi is known good
    base_search = search if base_f is f else TriangleSearch(base_v[base_f])
    base_probe = probe if base_f is f else _corners_and_centres(base_v, base_f)
    if len(base_probe) > _PROBE:
        base_probe = base_probe[rng.choice(len(base_probe), _PROBE, replace=False)]
    if base_f is not f:
        best = (base_v, base_f, spent, spent)
    base_island = _islands(base_v, base_f)
    for _ in range(14):
        if hi / lo < 1.08:
            break
        keep = int(round(np.sqrt(lo * hi)))
        v2, f2 = _collapse(base_v, base_f, keep, base_island, open_mesh, shared_rim)
        t, s = _deviation(v2, f2, base_probe, base_search)
        if max(t, s) + spent <= budget:
            hi = float(keep)
            best = (v2, f2, t + spent, s + spent)
        else:
            lo = float(keep)
    v2, f2 = best[0], best[1]
    if f2 is not f:  # the whole input measured, against the input itself
        to_surface, from_surface = _both_ways(search, points, v2, f2, tolerance)
        if max(to_surface, from_surface) > budget and base_f is not f and max(best[2], best[3]) <= budget:
            v2, f2 = base_v, base_f
            to_surface, from_surface = _both_ways(search, points, v2, f2, tolerance)
        if max(to_surface, from_surface) > tolerance:  # the bisection's probe missed something: keep the input
            v2, f2, to_surface, from_surface = v, f, 0.0, 0.0
    else:
        to_surface = from_surface = 0.0
    if f2 is not f:  # corners out past the input's rim put back on it: measured again
        snapped = snap_to_rim(v2, f2, mesh, search, RIM_FRACTION * tolerance)
        if snapped is not v2:
            after = _both_ways(search, points, snapped, f2, tolerance)
            if max(after) <= max(to_surface, from_surface):  # else the facets stay as they were measured
                v2, (to_surface, from_surface) = snapped, after
    fixed = np.zeros(len(v2), dtype=bool)
    if shared_rim and len(f2):  # (a rim corner is a neighbour's too: it stays where it is)
        fixed[rim_edges(f2).ravel()] = True
    deviation = (to_surface, from_surface)
    for _ in range(_TIP_ROUNDS if f2 is not f else 0):  # facet corners put on the input's tips: measured again
        v2, deviation, fixed, moved = _onto_tips(v2, f2, fixed, deviation, mesh, search, points, tolerance)
        if not moved:
            break
    to_surface, from_surface = deviation
    if f2 is not f:  # lonely peaks of the deviation split at their farthest points: measured again
        peaked_v, peaked_f = split_peaks(v2, f2, mesh, search, tolerance, shared_rim)
        if peaked_f is not f2:
            after = _both_ways(search, points, peaked_v, peaked_f, tolerance)
            if max(after) <= max(to_surface, from_surface):  # else the facets stay as they were measured
                v2, f2, (to_surface, from_surface) = peaked_v, peaked_f, after
    # slivers flipped with their neighbours: measured again. The input's own only where all but flat (a CAD
    # export's facet of no area along a face's edge, left in a piece beside it, is a flap folded back on its
    # outline; flipping a STEP part's thin facets along its fillets cut its faces up: SOD_323 at 1 % failed)
    heights = (SLIVER_FRACTION, FLAT_SLIVER_FRACTION) if f2 is not f else (FLAT_SLIVER_FRACTION,)
    for height in heights:  # (all slivers, else only the all but flat ones)
        flipped = flip_slivers(v2, f2, height * tolerance)
        if np.array_equal(flipped, f2):
            break
        after = _both_ways(search, points, v2, flipped, tolerance)
        # (facets kept over budget, within the tolerance, need not get worse to be flipped)
        if max(after) <= max(budget, to_surface, from_surface):  # else they stay as they were measured
            f2, (to_surface, from_surface) = flipped, after
            break
    if f2 is not f:
        dropped = f2 if shared_rim else drop_rim_slivers(v2, f2, RIM_SLIVER_FRACTION * tolerance)
        if dropped is not f2:  # slivers along the rim dropped: measured again
            after = _both_ways(search, points, v2, dropped, tolerance)
            if max(after) <= max(budget, to_surface, from_surface):
                f2, (to_surface, from_surface) = dropped, after
    if f2 is not f:  # the splits and flips can leave a tip cut off again: one more round, measured again
        # (the peaks' splits add corners after the old ones, never on a shared rim)
        fixed = np.concatenate([fixed, np.zeros(len(v2) - len(fixed), dtype=bool)])
        v2, (to_surface, from_surface), _, _ = _onto_tips(v2, f2, fixed, (to_surface, from_surface), mesh,
                                                          search, points, tolerance)
    used, f2 = np.unique(f2, return_inverse=True)
    return Simplified(v2[used], f2.reshape(-1, 3), max(to_surface, from_surface), to_surface, from_surface)
