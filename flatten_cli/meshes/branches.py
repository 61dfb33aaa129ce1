"""A body with branches (legs, ears, horns, a tail, a trunk) cut into regions, each a sphere, disk or
sleeve that a harmonic field stripes from one end to the other (fields.py).

The branches' tips are found by the mean distance over the surface to far-apart points (Hilaga et
al.'s average geodesic distance), least in the body's middle: its superlevel sets only split as
the level rises, and every part that reaches on for more than BRANCH_REACH beyond a split is a
branch, its farthest point a tip. What reaches less (a bump, a fold, scan noise) makes no tip.
A harmonic field, 0 in the middle and 1 at every tip, has no extremum besides those, so its
critical points inside are saddles, one where each branch leaves the body (a sphere's Euler
characteristic: tips - 1 of them). The mesh is cut along the level set through each saddle, the
figure eight where one loop becomes two, and nowhere else: the regions between are disks and
sleeves whose level sets are single loops. A cut splits the triangles along the level set and
doubles the vertices on it, so the regions are the connected parts of the cut mesh and both
sides of every seam run through the same 3D points.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix, csr_matrix
from scipy.sparse.csgraph import connected_components, dijkstra

from .edges import edge_graph
from .fields import harmonic_field

__all__ = ["cut_at_branches", "cut_each_part", "split_along_level", "cut_along_edges", "saddles"]

LEVELS = 128  # superlevel sets followed from the middle to the farthest point
BRANCH_REACH = 0.02  # of the farthest mean distance: a part reaching on less than this beyond a split is no branch
BRANCH_TOLERANCES = 3.0  # ... nor one reaching on less than this many tolerances (a bump, not a branch)
MAX_SADDLES = 40  # a part whose field has more saddles is not cut into regions


def _face_pairs(f: np.ndarray) -> np.ndarray:
    """(p, 2) the faces on either side of each interior edge."""
    a = np.sort(np.column_stack([f.reshape(-1), np.roll(f, -1, axis=1).reshape(-1)]), axis=1)
    owner = np.repeat(np.arange(len(f)), 3)
    key = a[:, 0] * (int(f.max()) + 1) + a[:, 1]
    order = np.argsort(key, kind="stable")
    same = np.flatnonzero(key[order][1:] == key[order][:-1])
    return np.column_stack([owner[order[same]], owner[order[same + 1]]])


SOURCES = 24  # far-apart vertices whose mean distance over the surface ranks its points from middle to tips


def _mean_distance(f: np.ndarray, graph: csr_matrix) -> np.ndarray:
    """(n,) the mean distance over the surface to SOURCES vertices spread by farthest-point sampling,
    less its minimum: least in the body's middle, rising out along every branch to its tip (Hilaga
    et al.'s average geodesic distance, here along edges)."""
    used = np.unique(f)
    source = int(used[0])
    nearest = np.full(graph.shape[0], np.inf)
    total = np.zeros(graph.shape[0])
    for _ in range(SOURCES):
        d = dijkstra(graph, directed=False, indices=source)
        d[~np.isfinite(d)] = 0.0
        total += d
        nearest = np.minimum(nearest, d)
        source = int(used[np.argmax(nearest[used])])
    g = total / SOURCES
    return g - float(g[used].min())


def _tips(f: np.ndarray, g: np.ndarray, reach: float) -> list[int]:
    """The farthest vertex of g (the body's far end) and of every part into which a superlevel
    set of g splits that reaches on by `reach` beyond the split: the tips of the branches."""
    pairs = _face_pairs(f)
    face_min = g[f].min(axis=1)
    face_max = g[f].max(axis=1)
    top = float(face_max.max())
    levels = top * np.arange(1, LEVELS) / LEVELS
    tips = {int(np.unique(f)[np.argmax(g[np.unique(f)])])}
    previous: np.ndarray | None = None
    for level in levels:
        above = face_min > level
        if not above.any():
            break
        live = above[pairs[:, 0]] & above[pairs[:, 1]]
        p = pairs[live]
        ids = np.flatnonzero(above)
        local = np.full(len(f), -1, dtype=np.int64)
        local[ids] = np.arange(len(ids))
        graph = coo_matrix((np.ones(len(p)), (local[p[:, 0]], local[p[:, 1]])), shape=(len(ids),) * 2)
        count, lab = connected_components(graph, directed=False)
        labels = np.full(len(f), -1, dtype=np.int64)
        labels[ids] = lab
        if previous is not None and count > 1:
            far = np.full(count, -np.inf)
            np.maximum.at(far, lab, face_max[ids])
            first = np.zeros(count, dtype=np.int64)
            first[lab[::-1]] = ids[::-1]  # a face of each part
            parent = previous[first]
            big = far - level >= reach  # (a part shorter than that never splits into parts longer)
            for q in np.unique(parent[big]):
                children = np.flatnonzero(big & (parent == q))
                if len(children) < 2:
                    continue
                for c in children:  # the part's farthest vertex
                    faces_c = ids[lab == c]
                    k = faces_c[np.argmax(face_max[faces_c])]
                    tips.add(int(f[k][np.argmax(g[f[k]])]))
        previous = labels
    return sorted(tips)


def split_along_level(v: np.ndarray, f: np.ndarray, g: np.ndarray, level: float, through: int | None = None
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The mesh with every triangle that crosses g = level split along it (one new vertex per
    crossing edge, shared by the faces on both sides, its g exactly the level), windings kept.
    through: a vertex on the level (a saddle): the faces whose other corners lie on either side are
    split from it to their opposite edge. returns (vertices, faces, g) ; old vertices keep their ids."""
    sign = np.where(g > level, 1, -1)
    if through is not None:
        sign[through] = 0
    s3 = sign[f]
    on = s3 == 0
    plain = ~on.any(axis=1) & (s3.min(axis=1) < 0) & (s3.max(axis=1) > 0)
    # a face with its corner on the level and the other two on either side: split from that corner
    fan = on.any(axis=1) & (s3.sum(axis=1) == 0) & (s3.min(axis=1) < 0)
    if not plain.any() and not fan.any():
        return v, f, g
    fc, sc = f[plain], s3[plain]
    alone = np.where((sc.sum(axis=1) > 0)[:, None], sc < 0, sc > 0)  # the corner alone on its side
    first = np.argmax(alone, axis=1)
    turned = fc[np.arange(len(fc))[:, None], (first[:, None] + np.arange(3)) % 3]
    a, b, c = turned[:, 0], turned[:, 1], turned[:, 2]
    ff = f[fan]
    first_on = np.argmax(on[fan], axis=1)
    fan_turned = ff[np.arange(len(ff))[:, None], (first_on[:, None] + np.arange(3)) % 3]
    o, p_, q_ = fan_turned[:, 0], fan_turned[:, 1], fan_turned[:, 2]
    ends = np.sort(np.concatenate([np.column_stack([a, b]), np.column_stack([a, c]), np.column_stack([p_, q_])]),
                   axis=1)
    edges, which = np.unique(ends, axis=0, return_inverse=True)
    which = which.reshape(-1)
    lo, hi = edges[:, 0], edges[:, 1]
    t = np.clip((level - g[lo]) / (g[hi] - g[lo]), 0.0, 1.0)
    points = v[lo] + t[:, None] * (v[hi] - v[lo])
    n = len(v)
    ab, ac, pq = n + which[: len(fc)], n + which[len(fc): 2 * len(fc)], n + which[2 * len(fc):]
    pieces = np.vstack([np.column_stack([a, ab, ac]), np.column_stack([ab, b, c]), np.column_stack([ab, c, ac]),
                        np.column_stack([o, p_, pq]), np.column_stack([o, pq, q_])])
    return (np.vstack([v, points]), np.vstack([f[~plain & ~fan], pieces]),
            np.concatenate([g, np.full(len(points), level)]))


def saddles(f: np.ndarray, field: np.ndarray) -> np.ndarray:
    """The vertices of a closed mesh where a level set of the field splits (or joins): those whose
    link holds two or more arcs of higher vertices (ties broken by vertex order)."""
    rank = np.empty(len(field), dtype=np.int64)
    rank[np.lexsort((np.arange(len(field)), field))] = np.arange(len(field))
    e = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    e = np.unique(e, axis=0)
    low_end = np.where(rank[e[:, 0]] < rank[e[:, 1]], e[:, 0], e[:, 1])
    higher = np.bincount(low_end, minlength=len(field))  # neighbours above each vertex
    degree = np.bincount(e.reshape(-1), minlength=len(field))
    r = rank[f]
    upper_edges = np.zeros(len(field), dtype=np.int64)
    for k in range(3):  # the link edge opposite corner k lies above it when both its ends do
        above = (r[:, (k + 1) % 3] > r[:, k]) & (r[:, (k + 2) % 3] > r[:, k])
        np.add.at(upper_edges, f[above, k], 1)
    arcs = higher - upper_edges
    return np.flatnonzero((arcs >= 2) & (higher < degree))


def _level_edges(f: np.ndarray, g: np.ndarray, level: float, start: int) -> np.ndarray:
    """(e, 2) the edges of the level set g = level (both ends on it) connected to vertex start."""
    e = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    e = np.unique(e, axis=0)
    e = e[(g[e[:, 0]] == level) & (g[e[:, 1]] == level)]
    if not len(e):
        return e
    nodes, inverse = np.unique(e, return_inverse=True)
    inverse = inverse.reshape(-1, 2)
    _, lab = connected_components(coo_matrix((np.ones(len(e)), (inverse[:, 0], inverse[:, 1])),
                                             shape=(len(nodes),) * 2), directed=False)
    k = np.searchsorted(nodes, start)
    if k >= len(nodes) or nodes[k] != start:
        return e[:0]
    return e[lab[inverse[:, 0]] == lab[k]]


def cut_along_edges(v: np.ndarray, f: np.ndarray, cut: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The mesh opened along the edges cut (e, 2) vertex pairs: every vertex gets one copy per
    wedge of its faces between cut edges (faces around a vertex stay together across an edge
    that is not cut). returns (vertices, faces); a copy has its original's coordinates."""
    t = len(f)
    corner_vertex = f.reshape(-1)
    # two corners of one vertex are joined where their faces share an edge through it that is not cut
    nxt = np.roll(f, -1, axis=1).reshape(-1)
    prv = np.roll(f, 1, axis=1).reshape(-1)
    face_of = np.repeat(np.arange(t), 3)
    nv = int(f.max()) + 1
    cut = np.sort(np.asarray(cut, dtype=np.int64).reshape(-1, 2), axis=1)
    cut_keys = cut[:, 0] * nv + cut[:, 1]
    # each corner (x in face F) lies on the edges (x, next) and (x, prev); match (x, y) half-edges of two faces
    half = np.concatenate([np.column_stack([corner_vertex, nxt]), np.column_stack([corner_vertex, prv])])
    corner = np.concatenate([np.arange(3 * t), np.arange(3 * t)])
    key = np.minimum(half[:, 0], half[:, 1]) * nv + np.maximum(half[:, 0], half[:, 1])
    # identify the pair (edge key, vertex x): two corners of x on the same edge in different faces
    pair_key = key * nv + half[:, 0]
    order = np.argsort(pair_key, kind="stable")
    same = np.flatnonzero(pair_key[order][1:] == pair_key[order][:-1])
    c1, c2 = corner[order[same]], corner[order[same + 1]]
    keep = ~np.isin(key[order[same]], cut_keys) & (face_of[c1] != face_of[c2])
    graph = coo_matrix((np.ones(int(keep.sum())), (c1[keep], c2[keep])), shape=(3 * t, 3 * t))
    _, wedge = connected_components(graph, directed=False)
    # one vertex per wedge; the first wedge of each vertex keeps its id
    uniq, first_corner = np.unique(wedge, return_index=True)
    owner = corner_vertex[first_corner]
    order = np.lexsort((first_corner, owner))
    copy_index = np.empty(len(uniq), dtype=np.int64)
    starts = np.r_[0, np.flatnonzero(np.diff(owner[order])) + 1]
    rank = np.arange(len(order)) - np.repeat(starts, np.diff(np.r_[starts, len(order)]))
    copy_index[order] = rank
    extra = np.flatnonzero(copy_index > 0)
    new_id = owner.copy()
    new_id[extra] = len(v) + np.arange(len(extra))
    vertices = np.vstack([v, v[owner[extra]]])
    lookup = np.empty(int(wedge.max()) + 1, dtype=np.int64)
    lookup[uniq] = new_id
    return vertices, lookup[wedge].reshape(-1, 3)


def cut_at_branches(v: np.ndarray, f: np.ndarray, tolerance: float) -> tuple[np.ndarray, np.ndarray, int] | None:
    """One closed connected part cut into regions at its branches: (vertices, faces, regions),
    each connected part of the result a disk or sleeve; None where it has no branch, or a rim."""
    pairs = _face_pairs(f)
    if 2 * len(pairs) != 3 * len(f):
        return None  # open, or an edge of more than two faces
    graph = edge_graph(v, f)
    g = _mean_distance(f, graph)
    used = np.unique(f)
    top = float(g[used].max())
    tips = _tips(f, g, max(BRANCH_REACH * top, BRANCH_TOLERANCES * tolerance))
    if len(tips) < 2:
        return None
    middle = int(used[np.argmin(g[used])])
    field = harmonic_field(v, f, np.array([middle]), np.array(tips))
    found = saddles(f, field)
    if len(found) > MAX_SADDLES:  # a porous part (each handle adds two): the facets serve it
        return None
    cuts = []
    for s in found[np.argsort(field[found])]:
        level = float(field[s])
        if not 0.0 < level < 1.0:
            continue
        # no other vertex exactly on the level: the only corner the cut runs through is the saddle
        near = (np.abs(field - level) <= 1e-12) & (np.arange(len(field)) != s)
        field = np.where(near, level - 2e-12, field)
        v, f, field = split_along_level(v, f, field, level, through=int(s))
        cuts.append(_level_edges(f, field, level, int(s)))
    if not cuts:
        return None
    v2, f2 = cut_along_edges(v, f, np.vstack(cuts))
    from .slicing import mesh_components

    return v2, f2, mesh_components(len(v2), f2)[0]


def cut_each_part(v: np.ndarray, f: np.ndarray, tolerance: float) -> tuple[np.ndarray, np.ndarray, int] | None:
    """cut_at_branches over every connected part of a mesh, the parts without branches kept whole:
    (vertices, faces, regions), or None where no part has a branch to cut at."""
    from .slicing import mesh_components

    count, _, face_part = mesh_components(len(v), f)
    vertices, faces, regions, cut_any = [v], [], 0, False
    total = len(v)
    for part in range(count):
        fp = f[face_part == part]
        found = cut_at_branches(v, fp, tolerance)
        if found is None:
            faces.append(fp)
            regions += 1
            continue
        v2, f2, k = found
        cut_any = True
        vertices.append(v2)
        faces.append(f2 + total)
        total += len(v2)
        regions += k
    if not cut_any:
        return None
    return np.vstack(vertices), np.vstack(faces), regions
