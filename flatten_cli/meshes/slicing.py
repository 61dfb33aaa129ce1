"""Plane sections of a triangle mesh, vectorised: edge-plane intersections with NumPy, chained
into polylines and loops by list ranking (pointer doubling), not by walking vertex after vertex.

A section at level L of the axis a is the set {x on the mesh : x . a = L}. Vertices with
x . a > L are "above", the others "below", so every crossing triangle has exactly two crossing
edges and each crossing edge is one point of the section, shared by the two triangles beside it.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

__all__ = ["Section", "MeshSlicer", "mesh_components", "chain_segments", "clip_beyond"]


@dataclass(eq=False)
class Section:
    """One connected piece of a plane section.

    points    : (k, 3) float  in order along the curve; a loop does not repeat its first point
    closed    : True for a loop
    component : the connected part of the mesh it lies on
    """

    points: np.ndarray
    closed: bool
    component: int

    @property
    def length(self) -> float:
        p = np.vstack([self.points, self.points[:1]]) if self.closed else self.points
        return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())


def mesh_components(n_vertices: int, faces: np.ndarray) -> tuple[int, np.ndarray, np.ndarray]:
    """Connected parts of a mesh (triangles sharing a vertex are connected).

    faces : (t, 3) int ; returns (count, vertex labels (n,), face labels (t,))
    """
    t = len(faces)
    rows = np.repeat(np.arange(t), 3)
    # vertices joined through their faces: components of the bipartite face-vertex graph
    both = coo_matrix((np.ones(3 * t, dtype=np.int8), (rows, t + faces.ravel())), shape=(t + n_vertices,) * 2)
    count, labels = connected_components(both, directed=False)
    face_labels = labels[:t]
    vertex_labels = labels[t:]
    # renumber to 0..k-1 over the faces only (unused vertices get -1)
    used, face_labels = np.unique(face_labels, return_inverse=True)
    lookup = np.full(count, -1, dtype=np.int64)
    lookup[used] = np.arange(len(used))
    return len(used), lookup[vertex_labels], face_labels


def chain_segments(src: np.ndarray, dst: np.ndarray, n: int) -> list[tuple[np.ndarray, bool]]:
    """Order directed segments src[k] -> dst[k] between n nodes into chains.

    returns [(nodes in order, closed)], one per chain; a closed chain does not repeat its first
    node. Each node has at most one outgoing and one incoming segment (a manifold section): every
    chain is a path or a loop, labelled by pointer doubling; with more (a rim touching itself) the
    chains are the components of all segments and extra segments are dropped.
    """
    if len(src) == 0:
        return []
    nxt = np.full(n, -1, dtype=np.int64)
    nxt[src] = dst
    prv = np.full(n, -1, dtype=np.int64)
    prv[dst] = src
    used = np.zeros(n, dtype=bool)
    used[src] = True
    used[dst] = True
    nodes = np.flatnonzero(used)
    rounds = int(np.ceil(np.log2(max(len(nodes), 2)))) + 1
    if np.bincount(src, minlength=n).max() > 1 or np.bincount(dst, minlength=n).max() > 1:
        label, is_open, loop_roots = _components_of_segments(src, dst, n, prv, nodes)
    else:
        label, is_open, loop_roots = _paths_and_loops(prv, nodes, rounds)
    succ = nxt.copy()
    succ[prv[loop_roots]] = -1  # cut each loop just before its root
    # list ranking: distance of every node to the end of its chain, by pointer doubling
    dist = np.where(succ >= 0, 1, 0)
    dist[~used] = 0
    s = succ.copy()
    for _ in range(rounds):
        on = s >= 0
        if not on.any():
            break
        dist[on] += dist[s[on]]
        s[on] = s[s[on]]
    order = nodes[np.lexsort((-dist[nodes], label[nodes]))]
    cut = np.flatnonzero(np.diff(label[order])) + 1
    return [(group, not bool(is_open[group[0]])) for group in np.split(order, cut)]


def _paths_and_loops(prv: np.ndarray, nodes: np.ndarray, rounds: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Chain labels (n,), open (n,) and loop roots where every node has one segment in and out: by
    pointer doubling backwards every node of an open chain reaches its first node, every node of a
    loop the loop's smallest node (its root)."""
    n = len(prv)
    back = np.where(prv >= 0, prv, np.arange(n))
    low = np.arange(n)
    for _ in range(rounds):
        low = np.minimum(low, low[back])
        back = back[back]
    is_open = prv[back] < 0
    return np.where(is_open, back, low), is_open, nodes[~is_open[nodes] & (low[nodes] == nodes)]


def _components_of_segments(src: np.ndarray, dst: np.ndarray, n: int, prv: np.ndarray, nodes: np.ndarray
                            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The same where a node has more segments (a rim touching itself): chains are the connected
    components of all segments; one with a node that has no predecessor is open, else a loop
    rooted at its smallest node."""
    count, label = connected_components(
        coo_matrix((np.ones(len(src), dtype=np.int8), (src, dst)), shape=(n, n)), directed=False)
    open_chain = np.zeros(count, dtype=bool)
    open_chain[label[nodes[prv[nodes] < 0]]] = True
    root = np.full(count, np.iinfo(np.int64).max)
    np.minimum.at(root, label[nodes], nodes)
    return label, open_chain[label], root[~open_chain & (root < n)]


class MeshSlicer:
    """Plane sections of one mesh perpendicular to one axis, at any level.

    vertices : (n, 3) float ; faces : (t, 3) int ; axis : (3,) unit vector
    heights  : (n,) the level of each vertex, where the sections are level sets of a field over
               the mesh (meshes/fields.py) rather than planes; x . axis by default
    Faces are bucketed by their level range, so a section only looks at the faces it can cross.
    """

    def __init__(self, vertices: np.ndarray, faces: np.ndarray, axis: np.ndarray,
                 face_component: np.ndarray | None = None, cache: int = 256, heights: np.ndarray | None = None):
        self.vertices = vertices
        self.faces = faces
        self.axis = np.asarray(axis, float) / np.linalg.norm(axis)
        self.h = vertices @ self.axis if heights is None else np.asarray(heights, float)
        hf = self.h[faces]
        lo, hi = hf.min(axis=1), hf.max(axis=1)
        self.lo, self.hi = lo, hi
        self.h_min, self.h_max = float(lo.min()), float(hi.max())
        self.face_component = face_component if face_component is not None else np.zeros(len(faces), np.int64)
        t = len(faces)
        self.n_bins = int(np.clip(t // 32, 1, 8192))
        span = max(self.h_max - self.h_min, 1e-300)
        self.bin_width = span / self.n_bins
        b0 = np.clip(((lo - self.h_min) / self.bin_width).astype(np.int64), 0, self.n_bins - 1)
        b1 = np.clip(((hi - self.h_min) / self.bin_width).astype(np.int64), 0, self.n_bins - 1)
        reps = b1 - b0 + 1
        face_of = np.repeat(np.arange(t, dtype=np.int64), reps)
        bins = np.repeat(b0, reps) + (np.arange(len(face_of)) - np.repeat(np.cumsum(reps) - reps, reps))
        order = np.argsort(bins, kind="stable")
        self._bucket_faces = face_of[order].astype(np.int64)
        self._bucket_start = np.searchsorted(bins[order], np.arange(self.n_bins + 1))
        self._cache: OrderedDict[float, list[Section]] = OrderedDict()
        self._cache_size = cache

    def _candidates(self, level: float) -> np.ndarray:
        k = int(np.clip((level - self.h_min) / self.bin_width, 0, self.n_bins - 1))
        return self._bucket_faces[self._bucket_start[k] : self._bucket_start[k + 1]]

    def sections(self, level: float) -> list[Section]:
        """Every connected piece of the section at this level (cached)."""
        level = float(level)
        found = self._cache.get(level)
        if found is not None:
            self._cache.move_to_end(level)
            return found
        found = self._compute(level)
        self._cache[level] = found
        if len(self._cache) > self._cache_size:
            self._cache.popitem(last=False)
        return found

    def _compute(self, level: float) -> list[Section]:
        cand = self._candidates(level)
        cand = cand[(self.lo[cand] <= level) & (self.hi[cand] > level)]
        if len(cand) == 0:
            return []
        f = self.faces[cand]  # (c, 3)
        above = self.h[f] > level  # (c, 3)
        crossing = above.any(axis=1) & ~above.all(axis=1)
        f, above, cand = f[crossing], above[crossing], cand[crossing]
        if len(f) == 0:
            return []
        # edges k: corner k -> corner k+1; exactly two of the three cross
        a_up = above
        b_up = np.roll(above, -1, axis=1)
        cross = a_up != b_up  # (c, 3)
        up = ~a_up & b_up  # crossing upwards along the face's winding
        i = f
        j = np.roll(f, -1, axis=1)
        nv = len(self.vertices)
        key = np.minimum(i, j) * nv + np.maximum(i, j)
        # the up-crossing edge and the down-crossing edge of each face
        k_up = np.argmax(cross & up, axis=1)
        k_dn = np.argmax(cross & ~up, axis=1)
        rows = np.arange(len(f))
        keys = np.concatenate([key[rows, k_dn], key[rows, k_up]])
        uniq, inverse = np.unique(keys, return_inverse=True)
        src, dst = inverse[: len(f)], inverse[len(f) :]
        ea, eb = uniq // nv, uniq % nv
        ha, hb = self.h[ea], self.h[eb]
        t = (level - ha) / (hb - ha)
        pts = self.vertices[ea] + t[:, None] * (self.vertices[eb] - self.vertices[ea])
        comp_of_node = np.empty(len(uniq), dtype=np.int64)
        comp_of_node[src] = self.face_component[cand]
        out = []
        for nodes, closed in chain_segments(src, dst, len(uniq)):
            p = pts[nodes]
            if len(p) < 2:
                continue
            out.append(Section(p, closed and len(p) >= 3, int(comp_of_node[nodes[0]])))
        return out


def clip_beyond(vertices: np.ndarray, faces: np.ndarray, axis: np.ndarray, level: float, upper: bool
                ) -> tuple[np.ndarray, np.ndarray]:
    """The mesh beyond the plane x . axis = level, cut exactly at it: an open mesh whose boundary
    is the section at that level (the same points MeshSlicer computes there).

    vertices : (n, 3) float ; faces : (t, 3) int ; axis : (3,) unit vector
    upper    : True keeps x . axis > level, False keeps the rest (the classification of MeshSlicer)
    returns  : (vertices (n', 3), faces (t', 3)) of the kept side, faces keeping their winding
    """
    h = vertices @ axis
    kept = (h[faces] > level) == upper  # (t, 3)
    n_kept = kept.sum(axis=1)
    whole = faces[n_kept == 3]
    crossing = (n_kept == 1) | (n_kept == 2)
    fc, kc = faces[crossing], kept[crossing]
    # turn every crossing face so that its lone corner (the one alone on its side) comes first
    alone = np.where((kc.sum(axis=1) == 1)[:, None], kc, ~kc)
    first = np.argmax(alone, axis=1)
    turned = fc[np.arange(len(fc))[:, None], (first[:, None] + np.arange(3)) % 3]
    a, b, c = turned[:, 0], turned[:, 1], turned[:, 2]
    # one point per crossing mesh edge, shared by the two faces beside it, by MeshSlicer's formula
    ends = np.sort(np.concatenate([np.column_stack([a, b]), np.column_stack([a, c])]), axis=1)
    edges, which = np.unique(ends, axis=0, return_inverse=True)
    which = which.reshape(-1)
    p, q = edges[:, 0], edges[:, 1]
    t = (level - h[p]) / (h[q] - h[p])
    points = vertices[p] + t[:, None] * (vertices[q] - vertices[p])
    n = len(vertices)
    on_ab, on_ac = n + which[: len(fc)], n + which[len(fc):]
    lone_kept = kc[np.arange(len(fc)), first]
    tips = np.column_stack([a, on_ab, on_ac])[lone_kept]  # the lone corner is kept: a triangle
    quads = np.column_stack([on_ab, b, c, on_ac])[~lone_kept]  # the other two are kept: a quad
    tri = np.vstack([whole, tips, quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]])
    used, tri = np.unique(tri, return_inverse=True)
    return np.vstack([vertices, points])[used], tri.reshape(-1, 3)
