"""Elastic pieces of any mesh: bands of a distance over the simplified facets, each as wide as the
strain allows.

The distance runs from one end of each part (the facets' guide field). A band is every facet
between two of its levels; its connected pieces (limbs, a handle's two sides; never across a
crease) are each flattened by libigl. A ring around a limb or a body is cut open along the
shortest path between its two rims first; a piece that is neither a disc nor a ring is split at
its middle level until it is. Bands are grown from the start by bisection on their last level,
the target strain lowered where the common scale (flat area = 3D area) pushes a piece over E.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..meshes.unfold import GrownPiece, guide_field
from .flattening import flatten_disc
from .strain import StrainMeter

__all__ = ["mesh_bands"]

LEVELS = 160  # the band ends are chosen among this many levels of the distance (its quantiles)
ROUNDS = 5  # the target lowered this often when the common scale pushes a piece over E


@dataclass
class _Flat:
    """One flattened piece: its facets, its vertices (into the facets' vertices, a cut's vertex
    twice), the triangles into those, and the flat positions."""

    faces: np.ndarray
    vertices: np.ndarray
    triangles: np.ndarray
    flat: np.ndarray
    strain: float
    meter: StrainMeter


def _components(faces_in: np.ndarray, neighbours: np.ndarray, crease: np.ndarray) -> list[np.ndarray]:
    """The connected pieces of a set of facets (across edges that are not creases)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    inside = np.zeros(len(neighbours), dtype=bool)
    inside[faces_in] = True
    local = np.full(len(neighbours), -1, dtype=np.int64)
    local[faces_in] = np.arange(len(faces_in))
    nb = neighbours[faces_in]
    ok = (nb >= 0) & ~crease[faces_in]
    ok[ok] = inside[nb[ok]]
    rows = np.repeat(np.arange(len(faces_in)), 3)[ok.ravel()]
    cols = local[nb[ok]]
    graph = coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(len(faces_in), len(faces_in)))
    count, label = connected_components(graph, directed=False)
    order = np.argsort(label, kind="stable")
    return np.split(faces_in[order], np.cumsum(np.bincount(label, minlength=count))[:-1])


def _boundary_loops(tri: np.ndarray, n: int) -> tuple[np.ndarray, int, int]:
    """Directed boundary edges (b, 2), the number of boundary loops and the Euler characteristic."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    directed = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]])
    key = np.minimum(directed[:, 0], directed[:, 1]) * n + np.maximum(directed[:, 0], directed[:, 1])
    _, inverse, counts = np.unique(key, return_inverse=True, return_counts=True)
    boundary = directed[counts[inverse] == 1]
    euler = n - len(counts) + len(tri)
    if len(boundary) == 0:
        return boundary, 0, euler
    on = np.unique(boundary)
    graph = coo_matrix((np.ones(len(boundary)), (np.searchsorted(on, boundary[:, 0]),
                                                np.searchsorted(on, boundary[:, 1]))), shape=(len(on), len(on)))
    loops, _ = connected_components(graph, directed=False)
    return boundary, int(loops), int(euler)


def _opened(vertices: np.ndarray, tri: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """(source vertex of each new vertex, triangles) of a piece made a disc: a ring cut along the
    shortest path between its rims. None for any other topology (or a rim touching itself)."""
    n = len(vertices)
    boundary, loops, euler = _boundary_loops(tri, n)
    if loops == 1 and euler == 1 and len(np.unique(boundary[:, 0])) == len(boundary):
        return np.arange(n), tri
    if not (loops == 2 and euler == 0):
        return None
    import igl
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components, dijkstra

    on = np.unique(boundary)
    ring = coo_matrix((np.ones(len(boundary)), (np.searchsorted(on, boundary[:, 0]),
                                               np.searchsorted(on, boundary[:, 1]))), shape=(len(on), len(on)))
    _, rim = connected_components(ring, directed=False)
    first, second = on[rim == 0], on[rim == 1]
    a = tri.reshape(-1)
    b = np.roll(tri, -1, axis=1).reshape(-1)
    weight = np.linalg.norm(vertices[a] - vertices[b], axis=1) + 1e-300
    graph = coo_matrix((weight, (a, b)), shape=(n, n)).tocsr()
    dist, pred, source = dijkstra(graph, directed=False, indices=first, min_only=True, return_predecessors=True)
    end = int(second[np.argmin(dist[second])])
    if not np.isfinite(dist[end]):
        return None
    path = [end]
    while pred[path[-1]] >= 0:
        path.append(int(pred[path[-1]]))
    if len(path) < 2:
        return None
    steps = {(min(p, q), max(p, q)) for p, q in zip(path[:-1], path[1:], strict=True)}
    edge_min, edge_max = np.minimum(tri, np.roll(tri, -1, axis=1)), np.maximum(tri, np.roll(tri, -1, axis=1))
    keys = edge_min * n + edge_max
    cut = np.isin(keys, np.array([p * n + q for p, q in steps], dtype=np.int64))
    try:
        _, new_tri, source_of = igl.cut_mesh(np.ascontiguousarray(vertices, dtype=float),
                                             np.ascontiguousarray(tri, dtype=np.int64), cut)
    except (RuntimeError, ValueError):
        return None
    new_tri, source_of = np.asarray(new_tri, dtype=np.int64), np.asarray(source_of, dtype=np.int64)
    _, loops, euler = _boundary_loops(new_tri, len(source_of))
    return (source_of, new_tri) if loops == 1 and euler == 1 else None


class _Bands:
    """Bands of a mesh between levels of a field at its vertices; cuts: the levels bands may end at.
    A band is every triangle the level lines' strip touches, so that the pieces cut out of it
    along the lines later lie inside its flattening."""

    def __init__(self, vertices: np.ndarray, faces: np.ndarray, neighbours: np.ndarray, crease: np.ndarray,
                 field: np.ndarray, cuts: np.ndarray):
        self.vertices, self.faces, self.neighbours, self.crease = vertices, faces, neighbours, crease
        corner = field[faces]
        self.low, self.high = corner.min(axis=1), corner.max(axis=1)
        self.level = corner.mean(axis=1)
        self.cuts = cuts
        self.known: dict[tuple[int, int], list[_Flat] | None] = {}

    def band(self, a: int, b: int) -> np.ndarray:
        return np.flatnonzero((self.high > self.cuts[a]) & (self.low < self.cuts[b]))

    def flatten(self, faces_in: np.ndarray) -> _Flat | None:
        """One connected piece flattened (None: it is not a disc or a ring)."""
        vertices_in, tri = np.unique(self.faces[faces_in], return_inverse=True)
        tri = tri.reshape(-1, 3)
        opened = _opened(self.vertices[vertices_in], tri)
        if opened is None:
            return None
        source, tri = opened
        ids = vertices_in[source]
        points = self.vertices[ids]
        meter = StrainMeter(points, tri)
        try:
            flat = flatten_disc(points, tri)
        except (RuntimeError, ValueError, np.linalg.LinAlgError):
            return None
        t3, t2 = points[tri], flat[tri]
        a3 = float(0.5 * np.linalg.norm(np.cross(t3[:, 1] - t3[:, 0], t3[:, 2] - t3[:, 0]), axis=1).sum())
        e1, e2 = t2[:, 1] - t2[:, 0], t2[:, 2] - t2[:, 0]
        a2 = float(np.abs(0.5 * (e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])).sum())
        return _Flat(faces_in, ids, tri, flat, meter.worst(flat * np.sqrt(a3 / max(a2, 1e-300))), meter)

    def pieces(self, a: int, b: int) -> list[_Flat] | None:
        """The flattened pieces of the band between levels a and b, None where one is neither a
        disc nor a ring (cached: the rounds ask again)."""
        if (a, b) not in self.known:
            out: list[_Flat] | None = []
            for part in _components(self.band(a, b), self.neighbours, self.crease):
                done = self.flatten(part)
                if done is None:
                    out = None
                    break
                out.append(done)
            self.known[(a, b)] = out
        return self.known[(a, b)]

    def split(self, faces_in: np.ndarray) -> list[_Flat]:
        """A piece that is neither disc nor ring, split at its middle level until its parts are."""
        done = self.flatten(faces_in)
        if done is not None:
            return [done]
        if len(faces_in) == 1:  # one facet is always a disc; only a flattening failure ends here
            return []
        level = self.level[faces_in]
        middle = np.median(level)
        low = faces_in[level <= middle] if (level <= middle).sum() < len(faces_in) else faces_in[: len(faces_in) // 2]
        high = np.setdiff1d(faces_in, low)
        out = []
        for half in (low, high):
            for part in _components(half, self.neighbours, self.crease):
                out += self.split(part)
        return out

    def grow(self, target: float) -> list[tuple[int, int]]:
        """The bands (first and last cut) from the start, each the widest whose pieces fit the target."""
        def fits(found: list[_Flat] | None) -> bool:
            return found is not None and all(p.strain <= target for p in found)

        bands: list[tuple[int, int]] = []
        a, last = 0, len(self.cuts) - 1
        while a < last:
            lo, hi, best = a + 1, last, a + 1
            if not fits(self.pieces(a, a + 1)):
                # a thin band can pinch (a level line through a saddle of the field) where a wider one is
                # a disc or a ring: the first wider one that fits, if any, bounds the search from below
                wider = next((b for b in _doubling(a + 2, last) if fits(self.pieces(a, b))), None)
                if wider is None:
                    bands.append((a, a + 1))
                    a += 1
                    continue
                lo, best = wider + 1, wider
            while lo <= hi:
                mid = (lo + hi) // 2
                if fits(self.pieces(a, mid)):
                    best, lo = mid, mid + 1
                else:
                    hi = mid - 1
            bands.append((a, best))
            a = best
        return bands

    def band_pieces(self, a: int, b: int) -> list[_Flat]:
        """The pieces of one band, split where they are neither discs nor rings."""
        found = self.pieces(a, b)
        if found is not None:
            return found
        return [q for part in _components(self.band(a, b), self.neighbours, self.crease) for q in self.split(part)]


def _doubling(start: int, last: int) -> list[int]:
    """start, start + 1, start + 3, start + 7, ... and last."""
    out, step = [], 1
    while start < last:
        out.append(start)
        start += step
        step *= 2
    return out + [last]


def _vertex_field(vertices: np.ndarray, faces: np.ndarray, component: np.ndarray) -> np.ndarray:
    """The distance over the surface from one end of each part (the lowest point along its longest
    principal axis) at each vertex, by libigl's heat method: its level lines, which become the
    pieces' outlines, are smooth, where shortest paths along edges zig-zag them by up to an edge."""
    import igl

    vertex_part = np.full(len(vertices), -1, dtype=np.int64)
    vertex_part[faces.reshape(-1)] = np.repeat(component, 3)
    sources = []
    for part in range(int(component.max()) + 1):
        ids = np.flatnonzero(vertex_part == part)
        centred = vertices[ids] - vertices[ids].mean(axis=0)
        axis = np.linalg.svd(centred, full_matrices=False)[2][0]
        sources.append(int(ids[np.argmin(centred @ axis)]))
    try:
        data = igl.HeatGeodesicsData()
        igl.heat_geodesics_precompute(np.ascontiguousarray(vertices, dtype=float),
                                      np.ascontiguousarray(faces, dtype=np.int64), data)
        field = np.asarray(igl.heat_geodesics_solve(data, np.array(sources, dtype=np.int64)), dtype=float)
        if np.all(np.isfinite(field)):
            return field
    except (RuntimeError, ValueError):
        pass
    field = np.zeros(len(vertices))  # where the heat method fails, shortest paths along edges
    field[faces.reshape(-1)] = guide_field(vertices, faces, component).reshape(-1)
    return field


def _between(levels: np.ndarray, field: np.ndarray) -> np.ndarray:
    """Each level moved to the middle of the gap between the two vertex values around it, so no
    level line passes through a vertex (that would leave triangles of no area)."""
    values = np.unique(field)
    out = []
    for level in levels:
        k = int(np.clip(np.searchsorted(values, level), 1, len(values) - 1))
        out.append(0.5 * (values[k - 1] + values[k]))
    return np.unique(out)


def _inherited(cut_v: np.ndarray, cut_f: np.ndarray, parent: np.ndarray, faces: np.ndarray, vertices: np.ndarray,
               flats: list[_Flat]) -> list[_Flat]:
    """The cut triangles (cut_v, cut_f; parent: their facet) of one band as pieces of the band's
    flattened facets: each takes its facet's affine map, so it strains exactly as its facet does,
    and its outline is the level lines."""
    out = []
    for piece in flats:
        row = np.full(len(faces), -1, dtype=np.int64)
        row[piece.faces] = np.arange(len(piece.faces))
        mine = np.flatnonzero(row[parent] >= 0)
        if len(mine) == 0:
            continue
        facet = row[parent[mine]]
        corners3 = vertices[faces[piece.faces[facet]]]  # (m, 3, 3) the facet in 3D
        corners2 = piece.flat[piece.triangles[facet]]  # (m, 3, 2) and flat
        x = cut_v[cut_f[mine]]  # (m, 3, 3) the cut triangle's corners on it
        e1, e2 = corners3[:, 1] - corners3[:, 0], corners3[:, 2] - corners3[:, 0]
        gram = np.stack([np.stack([np.einsum("ij,ij->i", e1, e1), np.einsum("ij,ij->i", e1, e2)], -1),
                         np.stack([np.einsum("ij,ij->i", e1, e2), np.einsum("ij,ij->i", e2, e2)], -1)], -2)
        rel = x - corners3[:, :1]
        rhs = np.stack([np.einsum("ikj,ij->ik", rel, e1), np.einsum("ikj,ij->ik", rel, e2)], -1)  # (m, 3, 2)
        w = np.linalg.solve(gram[:, None], rhs[..., None])[..., 0]  # (m, 3, 2) barycentric w1, w2
        f1, f2 = corners2[:, 1] - corners2[:, 0], corners2[:, 2] - corners2[:, 0]
        flat = corners2[:, :1] + w[..., :1] * f1[:, None] + w[..., 1:] * f2[:, None]  # (m, 3, 2)
        # one vertex per cut vertex and place (a cut of the band's ring gives a vertex two places)
        size = float(np.ptp(flat.reshape(-1, 2), axis=0).max()) or 1.0
        key = np.column_stack([cut_f[mine].reshape(-1), np.round(flat.reshape(-1, 2) / (1e-7 * size)).astype(np.int64)])
        uniq, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
        tri = inverse.reshape(-1, 3)
        ids = uniq[:, 0]
        points = flat.reshape(-1, 2)[first]
        for part in _triangle_parts(tri):
            used, local = np.unique(tri[part], return_inverse=True)
            local = local.reshape(-1, 3)
            meter = StrainMeter(cut_v[ids[used]], local)
            out.append(_Flat(mine[part], ids[used], local, points[used], meter.worst(points[used]), meter))
    return out


def _triangle_parts(tri: np.ndarray) -> list[np.ndarray]:
    """The edge-connected groups of triangles (t, 3)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    directed = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]])
    n = int(tri.max()) + 1
    key = np.minimum(directed[:, 0], directed[:, 1]) * n + np.maximum(directed[:, 0], directed[:, 1])
    owner = np.tile(np.arange(len(tri)), 3)
    order = np.argsort(key, kind="stable")
    same = key[order][1:] == key[order][:-1]
    a, b = owner[order][:-1][same], owner[order][1:][same]
    graph = coo_matrix((np.ones(len(a)), (a, b)), shape=(len(tri), len(tri)))
    count, label = connected_components(graph, directed=False)
    return [np.flatnonzero(label == k) for k in range(count)]


def _subdivided(vertices: np.ndarray, faces: np.ndarray, crease: np.ndarray, component: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Each facet split in four at its edges' midpoints (the same surface): a band then takes in
    only a quarter facet beyond its level lines."""
    from ..meshes.clean import edge_table

    a, b, c = faces[:, 0], faces[:, 1], faces[:, 2]
    edges = np.concatenate([np.stack([a, b], 1), np.stack([b, c], 1), np.stack([c, a], 1)])
    unique, inverse = np.unique(np.sort(edges, axis=1), axis=0, return_inverse=True)
    mid = len(vertices) + inverse.reshape(3, -1)
    m_ab, m_bc, m_ca = mid[0], mid[1], mid[2]
    points = np.vstack([vertices, 0.5 * (vertices[unique[:, 0]] + vertices[unique[:, 1]])])
    children = np.concatenate([np.stack([a, m_ab, m_ca], 1), np.stack([m_ab, b, m_bc], 1),
                               np.stack([m_ca, m_bc, c], 1), np.stack([m_ab, m_bc, m_ca], 1)])
    t = len(faces)
    fold = np.zeros((4 * t, 3), dtype=bool)  # a child's edge on a crease of its facet
    fold[:t, 0], fold[:t, 2] = crease[:, 0], crease[:, 2]
    fold[t:2 * t, 0], fold[t:2 * t, 1] = crease[:, 0], crease[:, 1]
    fold[2 * t:3 * t, 1], fold[2 * t:3 * t, 2] = crease[:, 1], crease[:, 2]
    _, _, neighbours = edge_table(children)
    return points, children, neighbours, fold, np.tile(component, 4)


def mesh_bands(vertices: np.ndarray, faces: np.ndarray, neighbours: np.ndarray, crease: np.ndarray,
               component: np.ndarray, strain: float) -> tuple[np.ndarray, np.ndarray, list[GrownPiece], list[float]]:
    """Elastic pieces over the facets (vertices (n, 3), faces (t, 3)): bands chosen and flattened on
    the facets, then cut out of them along the bands' level lines.

    returns the cut mesh (vertices, faces) the pieces index, the pieces, and each one's strain
    after one common scale made the flat area the 3D area."""
    from .level_cut import cut_along_levels

    vertices, faces, neighbours, crease, component = _subdivided(vertices, faces, crease, component)
    field = _vertex_field(vertices, faces, component)
    inner = _between(np.quantile(field, np.linspace(0.0, 1.0, LEVELS + 1))[1:-1], field)
    cuts = np.concatenate([[field.min() - 1.0], inner, [field.max() + 1.0]])
    coarse = _Bands(vertices, faces, neighbours, crease, field, cuts)
    target = strain
    chosen: tuple[tuple[np.ndarray, np.ndarray], list[_Flat], float, float] | None = None
    for _ in range(ROUNDS):
        bands = coarse.grow(target)
        ends = np.array([cuts[b] for _, b in bands[:-1]])
        cut_v, cut_f, parent, cut_field = cut_along_levels(vertices, faces, field, ends)
        which = np.searchsorted(ends, cut_field[cut_f].mean(axis=1))
        found = []
        for k, (a, b) in enumerate(bands):
            mine = np.flatnonzero(which == k)
            pieces = _inherited(cut_v, cut_f[mine], parent[mine], faces, vertices, coarse.band_pieces(a, b))
            for p in pieces:
                p.faces = mine[p.faces]
            found += pieces
        a3 = sum(_area(cut_v[p.vertices][p.triangles]) for p in found)
        a2 = sum(_area(p.flat[p.triangles]) for p in found)
        scale = float(np.sqrt(a3 / max(a2, 1e-300)))
        worst = max((p.meter.worst(p.flat * scale) for p in found), default=0.0)
        if chosen is None or (worst <= strain) > (chosen[3] <= strain) or (
                (worst <= strain) == (chosen[3] <= strain) and len(found) < len(chosen[1])):
            chosen = ((cut_v, cut_f), found, scale, worst)
        if worst <= strain:
            break
        target -= (worst - strain) + 1e-3 * strain
        if target <= 0.2 * strain:
            break
    assert chosen is not None
    (cut_v, cut_f), found, scale, _ = chosen
    out, strains = [], []
    for p in found:
        flat = p.flat * scale
        out.append(GrownPiece(p.faces, p.vertices, flat, p.triangles, _outline(p.triangles, len(p.vertices))))
        strains.append(p.meter.worst(flat))
    return cut_v, cut_f, out, strains


def _outline(tri: np.ndarray, n: int) -> np.ndarray:
    from ..methods.common import boundary_loop

    return boundary_loop(tri, n)


def _area(tri: np.ndarray) -> float:
    if tri.shape[-1] == 2:
        e1, e2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
        return float(np.abs(0.5 * (e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])).sum())
    return float(0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1).sum())
