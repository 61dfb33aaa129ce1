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
    def __init__(self, vertices: np.ndarray, faces: np.ndarray, neighbours: np.ndarray, crease: np.ndarray,
                 component: np.ndarray):
        self.vertices, self.faces, self.neighbours, self.crease = vertices, faces, neighbours, crease
        self.level = guide_field(vertices, faces, component).mean(axis=1)
        self.cuts = np.unique(np.quantile(self.level, np.linspace(0.0, 1.0, LEVELS + 1)))
        self.known: dict[tuple[int, int], list[_Flat] | None] = {}

    def band(self, a: int, b: int) -> np.ndarray:
        lo, hi = self.cuts[a], self.cuts[b]
        inside = (self.level >= lo) & ((self.level < hi) if b < len(self.cuts) - 1 else (self.level <= hi))
        return np.flatnonzero(inside)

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

    def grow(self, target: float) -> list[_Flat]:
        def fits(found: list[_Flat] | None) -> bool:
            return found is not None and all(p.strain <= target for p in found)

        pieces: list[_Flat] = []
        a, last = 0, len(self.cuts) - 1
        while a < last:
            lo, hi, best_b = a + 1, last, None
            while lo <= hi:
                mid = (lo + hi) // 2
                if fits(self.pieces(a, mid)):
                    best_b, lo = mid, mid + 1
                else:
                    hi = mid - 1
            if best_b is None:  # one level does not fit: its pieces as they come, split where not discs
                best_b = a + 1
                found = self.pieces(a, best_b)
                if found is None:
                    found = [q for part in _components(self.band(a, best_b), self.neighbours, self.crease)
                             for q in self.split(part)]
                pieces += found
            else:
                pieces += self.pieces(a, best_b) or []
            a = best_b
        return pieces


def mesh_bands(vertices: np.ndarray, faces: np.ndarray, neighbours: np.ndarray, crease: np.ndarray,
               component: np.ndarray, strain: float) -> tuple[list[GrownPiece], list[float]]:
    """Elastic pieces over the facets (vertices (n, 3), faces (t, 3)) and each one's strain, after
    one common scale made the flat area the 3D area."""
    bands = _Bands(vertices, faces, neighbours, crease, component)
    target = strain
    chosen: tuple[list[_Flat], float, float] | None = None
    for _ in range(ROUNDS):
        found = bands.grow(target)
        a3 = sum(_area(vertices[p.vertices][p.triangles]) for p in found)
        a2 = sum(_area(p.flat[p.triangles]) for p in found)
        scale = float(np.sqrt(a3 / max(a2, 1e-300)))
        worst = max((p.meter.worst(p.flat * scale) for p in found), default=0.0)
        if chosen is None or (worst <= strain) > (chosen[2] <= strain) or (
                (worst <= strain) == (chosen[2] <= strain) and len(found) < len(chosen[0])):
            chosen = (found, scale, worst)
        if worst <= strain:
            break
        target -= (worst - strain) + 1e-3 * strain
        if target <= 0.2 * strain:
            break
    assert chosen is not None
    found, scale, _ = chosen
    out, strains = [], []
    for p in found:
        flat = p.flat * scale
        out.append(GrownPiece(p.faces, p.vertices, flat, p.triangles, _outline(p.triangles, len(p.vertices))))
        strains.append(p.meter.worst(flat))
    return out, strains


def _outline(tri: np.ndarray, n: int) -> np.ndarray:
    from ..methods.common import boundary_loop

    return boundary_loop(tri, n)


def _area(tri: np.ndarray) -> float:
    if tri.shape[-1] == 2:
        e1, e2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
        return float(np.abs(0.5 * (e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])).sum())
    return float(0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1).sum())
