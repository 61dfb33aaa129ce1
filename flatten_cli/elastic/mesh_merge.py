"""Elastic pieces of any mesh: the exact pieces of its facets (meshes/), merged with neighbours
while the merged piece, flattened by libigl, stays within the strain.

The exact division serves every mesh a user brings (creases, limbs, handles, holes), so the
merged pieces do too: two neighbours are merged only across a crease-free common edge, only where
the union is a disc, and only while its flattening (LSCM, then ARAP, at the scale of its 3D area)
keeps every triangle within the target, its outline simple, and each of its seams the same flat
length on both sides within --max-ease. The longest common edges are tried first (the seams
saved). Pieces no neighbour could join stay exact.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..meshes.unfold import GrownPiece
from .flattening import flatten_disc
from .strain import StrainMeter, area

__all__ = ["merge_pieces"]

ROUNDS = 4  # the target lowered this often when the common scale pushes a piece over E


@dataclass
class _Piece:
    faces: np.ndarray  # facets
    vertices: np.ndarray  # facet vertices
    triangles: np.ndarray
    flat: np.ndarray
    strain: float


def _local(faces_of: np.ndarray, facets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    used, tri = np.unique(facets[faces_of], return_inverse=True)
    return used, tri.reshape(-1, 3)


def _is_disc(tri: np.ndarray, n: int) -> bool:
    directed = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]])
    key = np.minimum(directed[:, 0], directed[:, 1]) * n + np.maximum(directed[:, 0], directed[:, 1])
    _, inverse, counts = np.unique(key, return_inverse=True, return_counts=True)
    boundary = directed[counts[inverse] == 1]
    if len(boundary) == 0 or len(np.unique(boundary[:, 0])) != len(boundary):
        return False  # closed, or its rim touches itself
    if n - len(counts) + len(tri) != 1:
        return False  # a hole or a handle
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    on = np.unique(boundary)
    ring = coo_matrix((np.ones(len(boundary)), (np.searchsorted(on, boundary[:, 0]),
                                               np.searchsorted(on, boundary[:, 1]))), shape=(len(on), len(on)))
    return connected_components(ring, directed=False)[0] == 1


def _simple(flat: np.ndarray, tri: np.ndarray) -> bool:
    """Whether the flat piece's outline is a simple polygon (a flattening can wrap a long piece
    round onto itself without folding a triangle)."""
    import shapely

    from ..methods.common import boundary_loop

    try:
        loop = boundary_loop(tri, len(flat))
    except ValueError:
        return False
    return bool(shapely.Polygon(flat[loop]).exterior.is_simple)


class _Merger:
    def __init__(self, points: np.ndarray, facets: np.ndarray, neighbours: np.ndarray, crease: np.ndarray,
                 exact: list[GrownPiece], ease: float):
        self.points, self.facets, self.neighbours, self.crease = points, facets, neighbours, crease
        self.ease = ease
        self.exact = exact
        self.tried: dict[frozenset[int], _Piece | None] = {}  # a union of facets -> its flattening

    def flatten(self, faces_of: np.ndarray) -> _Piece | None:
        key = frozenset(faces_of.tolist())
        if key not in self.tried:
            used, tri = _local(faces_of, self.facets)
            found = None
            if _is_disc(tri, len(used)):
                try:
                    flat = flatten_disc(self.points[used], tri)
                    if _simple(flat, tri):
                        a3, a2 = area(self.points[used], tri), area(flat, tri)
                        strain = StrainMeter(self.points[used], tri).worst(flat * np.sqrt(a3 / max(a2, 1e-300)))
                        found = _Piece(faces_of, used, tri, flat, strain)
                except (RuntimeError, ValueError, np.linalg.LinAlgError):
                    found = None
            self.tried[key] = found
        return self.tried[key]

    def _edge_lengths(self, piece: _Piece, facets: np.ndarray, p: np.ndarray, q: np.ndarray) -> np.ndarray:
        """The flat length, in the piece, of the edge from facet vertex p to q of each of ``facets``
        (found by vertex: a piece's triangles need not list a facet's corners in its order)."""
        row = np.full(len(self.facets), -1, dtype=np.int64)
        row[piece.faces] = np.arange(len(piece.faces))
        tri = piece.triangles[row[facets]]  # (m, 3) local corners
        ids = piece.vertices[tri]  # (m, 3) their facet vertices
        at_p = tri[np.arange(len(tri)), np.argmax(ids == p[:, None], axis=1)]
        at_q = tri[np.arange(len(tri)), np.argmax(ids == q[:, None], axis=1)]
        return np.linalg.norm(piece.flat[at_p] - piece.flat[at_q], axis=1)

    def _eases_within(self, piece: _Piece, owner: np.ndarray, pieces: dict[int, _Piece], me: int,
                      ease: float) -> bool:
        """Whether every seam of the piece with its neighbours has the same flat length on both
        sides within ``ease`` of its 3D length (the ease a sewer can take up)."""
        nb = self.neighbours[piece.faces]
        rows, cols = np.nonzero(nb >= 0)  # across creases too: a crease is a seam to sew as well
        across = nb[rows, cols]
        others = owner[across]
        keep = others != me
        rows, cols, across, others = rows[keep], cols[keep], across[keep], others[keep]
        if not len(rows):
            return True
        facets = piece.faces[rows]
        p, q = self.facets[facets, cols], self.facets[facets, (cols + 1) % 3]
        mine = self._edge_lengths(piece, facets, p, q)
        length3 = np.linalg.norm(self.points[p] - self.points[q], axis=1)
        theirs = np.empty(len(rows))
        for other in np.unique(others):
            sel = others == other
            theirs[sel] = self._edge_lengths(pieces[int(other)], across[sel], p[sel], q[sel])
        for other in np.unique(others):
            sel = others == other
            if abs(mine[sel].sum() - theirs[sel].sum()) > ease * length3[sel].sum():
                return False
        return True

    def merge(self, target: float) -> list[_Piece]:
        owner = np.empty(len(self.facets), dtype=np.int64)
        pieces: dict[int, _Piece] = {}
        for k, p in enumerate(self.exact):
            owner[p.faces] = k
            tri = p.triangles
            pieces[k] = _Piece(p.faces, p.vertices, tri, p.flat, 0.0)
        failed: set[frozenset[int]] = set()
        while True:
            pairs = self._common_edges(owner)
            candidates = sorted(((length, a, b) for (a, b), length in pairs.items()
                                 if frozenset((a, b)) not in failed), reverse=True)
            merged = False
            for _, a, b in candidates:
                union = np.concatenate([pieces[a].faces, pieces[b].faces])
                found = self.flatten(np.sort(union))
                if found is not None and found.strain <= target and self._eases_within(
                        found, np.where(np.isin(owner, (a, b)), a, owner), pieces, a, self.ease):
                    pieces[a] = found
                    del pieces[b]
                    owner[found.faces] = a
                    failed = {f for f in failed if a not in f and b not in f}
                    merged = True
                    break
                failed.add(frozenset((a, b)))
            if not merged:
                return list(pieces.values())

    def _common_edges(self, owner: np.ndarray) -> dict[tuple[int, int], float]:
        """(piece, piece) -> the length of their crease-free common edges."""
        nb = self.neighbours
        live = (nb >= 0) & ~self.crease
        rows, cols = np.nonzero(live)
        a, b = owner[rows], owner[nb[rows, cols]]
        other = a < b
        rows, cols, a, b = rows[other], cols[other], a[other], b[other]
        ends = self.facets[rows, cols], self.facets[rows, (cols + 1) % 3]
        length = np.linalg.norm(self.points[ends[0]] - self.points[ends[1]], axis=1)
        out: dict[tuple[int, int], float] = {}
        if len(a):
            keys, inverse = np.unique(np.stack([a, b], 1), axis=0, return_inverse=True)
            sums = np.bincount(inverse.reshape(-1), weights=length)
            out = {(int(p), int(q)): float(w) for (p, q), w in zip(keys, sums, strict=True)}
        return out


def merge_pieces(points: np.ndarray, facets: np.ndarray, neighbours: np.ndarray, crease: np.ndarray,
                 exact: list[GrownPiece], strain: float, ease: float) -> list[GrownPiece]:
    """The exact pieces over the facets merged within the strain, after one common scale made the
    flat area the 3D area (the target lowered where that scale pushed a piece over E)."""
    from ..methods.common import boundary_loop

    merger = _Merger(points, facets, neighbours, crease, exact, ease)
    target = strain
    chosen: tuple[list[_Piece], float, float] | None = None
    for _ in range(ROUNDS):
        found = merger.merge(target)
        a3 = sum(area(points[p.vertices], p.triangles) for p in found)
        a2 = sum(area(p.flat, p.triangles) for p in found)
        scale = float(np.sqrt(a3 / max(a2, 1e-300)))
        worst = max(StrainMeter(points[p.vertices], p.triangles).worst(p.flat * scale) for p in found)
        if chosen is None or (worst <= strain, -len(found)) > (chosen[2] <= strain, -len(chosen[0])):
            chosen = (found, scale, worst)
        if worst <= strain:
            break
        target -= (worst - strain) + 1e-3 * strain
    assert chosen is not None
    found, scale, _ = chosen
    return [GrownPiece(p.faces, p.vertices, p.flat * scale, p.triangles, boundary_loop(p.triangles, len(p.vertices)))
            for p in found]
