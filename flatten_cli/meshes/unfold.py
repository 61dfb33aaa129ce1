"""Pieces grown over the facets of the simplified mesh, each unrolled exactly as it grows.

A piece starts from one facet laid in the plane and takes, one at a time, the facet across one of
its boundary edges, laid beside that edge with its three 3D edge lengths. A facet joins only
when its new corner is a new vertex of the piece (so every corner stays on the outline and the
piece is a triangulated polygon: its flat image is exact and unique), or when it closes a notch
whose two sides meet exactly in the plane (a flat vertex, the inside of a planar face). It never
joins across a crease, a boundary or an edge of three facets, and never where its flat image would
overlap the piece. The facets are taken lowest first along a guiding field (a distance over the
surface from one end of each part), so pieces peel the surface in bands, like stripes.
"""

from __future__ import annotations

import heapq
from dataclasses import dataclass

import numpy as np

from ..distance import facet_normals

__all__ = ["GrownPiece", "grow_pieces", "crease_edges", "guide_field"]

_SLIVER_ROUNDS = 64  # rounds of facets given away from the ends of spikes and slivers (one facet a round each)
NEEDLE_DEGREES = 15.0  # a facet's tip this sharp at the end of a piece goes to a neighbour
FAN_APARTS = 20.0  # ... and on a facet longer than this many spike reaches (1.1 tolerances) is grown with its fan first
FAN_DEGREES = 1.0  # ... where the needles beside each other lie in one plane to within this (a CAD face's fan)
_FAN_COS = float(np.cos(np.radians(FAN_DEGREES)))
TOUCH_SHARE = 1e-6  # of a new facet's two new edges: nearer than this to the rest of its piece, it touches it


@dataclass
class GrownPiece:
    """One piece: faces (f,) into the facets; vertices (n,) into the facets' vertices; flat (n, 2);
    triangles (f, 3) into the piece's vertices, counter-clockwise; outline (k,) into them."""

    faces: np.ndarray
    vertices: np.ndarray
    flat: np.ndarray
    triangles: np.ndarray
    outline: np.ndarray


def crease_edges(vertices: np.ndarray, faces: np.ndarray, neighbours: np.ndarray,
                 angle_deg: float | None) -> np.ndarray:
    """(t, 3) bool: the edges whose two facets' normals differ by more than angle_deg."""
    if angle_deg is None:
        return np.zeros(neighbours.shape, dtype=bool)
    n = np.cross(vertices[faces[:, 1]] - vertices[faces[:, 0]], vertices[faces[:, 2]] - vertices[faces[:, 0]])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
    other = np.where(neighbours >= 0, neighbours, 0)
    cosine = np.einsum("ij,ikj->ik", n, n[other])
    return (neighbours >= 0) & (cosine < np.cos(np.radians(angle_deg)))


def guide_field(vertices: np.ndarray, faces: np.ndarray, component: np.ndarray) -> np.ndarray:
    """(t, 3) a distance over the surface (shortest paths along edges) from the lowest vertex of
    each part along its longest principal axis, at each facet's corners."""
    from scipy.sparse.csgraph import dijkstra

    from .edges import edge_graph

    n = len(vertices)
    graph = edge_graph(vertices, faces)
    sources = []
    vertex_part = np.full(n, -1, dtype=np.int64)
    vertex_part[faces.reshape(-1)] = np.repeat(component, 3)
    for part in range(int(component.max()) + 1):
        ids = np.flatnonzero(vertex_part == part)
        p = vertices[ids]
        centred = p - p.mean(axis=0)
        axis = np.linalg.svd(centred, full_matrices=False)[2][0]
        sources.append(int(ids[np.argmin(centred @ axis)]))
    dist = dijkstra(graph, directed=False, indices=sources, min_only=True)
    dist = np.where(np.isfinite(dist), dist, 0.0)
    return dist[faces]


def _apex(pa: np.ndarray, pb: np.ndarray, lac: float, lbc: float) -> np.ndarray:
    """The point at distances lac from pa and lbc from pb, to the right of pa -> pb (NaN where pa
    and pb are one point: a facet across an edge of no length has no place)."""
    d = pb - pa
    length = float(np.hypot(d[0], d[1]))
    if not length > 0:
        return np.full(2, np.nan)
    x = (lac * lac - lbc * lbc + length * length) / (2 * length)
    y = np.sqrt(max(lac * lac - x * x, 0.0))
    ex = d / length
    ey = np.array([-ex[1], ex[0]])  # left of a -> b
    return pa + x * ex - y * ey


def _overlaps(tri: np.ndarray, others: np.ndarray) -> bool:
    """Whether triangle tri (3, 2), shrunk a little about its centroid, meets any of others (k, 3, 2)."""
    if len(others) == 0:
        return False
    centre = tri.mean(axis=0)
    t = centre + (tri - centre) * (1 - 1e-6)
    polys = np.concatenate([np.broadcast_to(t, others.shape)[:, None], others[:, None]], axis=1)  # (k, 2, 3, 2)
    edges = np.roll(polys, -1, axis=2) - polys  # (k, 2, 3, 2)
    axes = np.stack([-edges[..., 1], edges[..., 0]], axis=-1).reshape(len(others), 6, 2)
    proj_t = np.einsum("kad,vd->kav", axes, t)  # (k, 6, 3)
    proj_o = np.einsum("kad,kvd->kav", axes, others)
    separated = (proj_t.max(axis=2) <= proj_o.min(axis=2)) | (proj_o.max(axis=2) <= proj_t.min(axis=2))
    return bool((~separated.any(axis=1)).any())


def _segment_distance(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distances (m, s) of points (m, 2) to the segments a -> b, each (s, 2)."""
    d = b - a
    t = np.einsum("msd,sd->ms", points[:, None] - a[None], d) / np.maximum(np.einsum("sd,sd->s", d, d), 1e-300)
    foot = a[None] + np.clip(t, 0.0, 1.0)[..., None] * d[None]
    return np.linalg.norm(points[:, None] - foot, axis=-1)


def _spike(p: np.ndarray, r: np.ndarray, q: np.ndarray, apart: float) -> bool:
    """Whether the middle of edge p-r lies within apart of edge r-q and the middle of r-q within
    apart of p-r (3D): the two edges run along each other."""
    def off(m: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
        d = b - a
        t = min(max(float((m - a) @ d) / max(float(d @ d), 1e-300), 0.0), 1.0)
        return float(np.linalg.norm(m - a - t * d))

    return off(0.5 * (p + r), r, q) <= apart and off(0.5 * (r + q), p, r) <= apart


def _touches(p: np.ndarray, r: np.ndarray, q: np.ndarray, others: np.ndarray, reach: float) -> bool:
    """Whether the new corner r, laid on the outline edge p -> q, comes within reach of the piece's
    other triangles (k, 3, 2): r on or near one of their edges, or one of their corners (other than p
    and q) on or near the new edges p -> r, r -> q. The outline would touch itself there (a piece
    wrapping round a hole in a flat face closes on itself exactly)."""
    if len(others) == 0:
        return False
    starts = others.reshape(-1, 2)
    ends = np.roll(others, -1, axis=1).reshape(-1, 2)
    if _segment_distance(r[None], starts, ends).min() <= reach:
        return True
    corners = starts[(np.linalg.norm(starts - p, axis=1) > reach) & (np.linalg.norm(starts - q, axis=1) > reach)]
    if len(corners) == 0:
        return False
    return bool(_segment_distance(corners, np.array([p, r]), np.array([r, q])).min() <= reach)


class _Cells:
    """A uniform grid of cells holding the flat triangles of one piece, for overlap queries;
    triangles spanning very many cells are kept aside and always returned."""

    def __init__(self, size: float):
        self.size = size
        self.cells: dict[tuple[int, int], list[int]] = {}
        self.big: list[int] = []
        self.triangles: list[np.ndarray] = []

    def _range(self, tri: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        lo = np.floor(tri.min(axis=0) / self.size).astype(np.int64)
        hi = np.floor(tri.max(axis=0) / self.size).astype(np.int64)
        return lo, hi

    def add(self, tri: np.ndarray) -> None:
        k = len(self.triangles)
        self.triangles.append(tri)
        lo, hi = self._range(tri)
        if (hi - lo + 1).prod() > 256:
            self.big.append(k)
            return
        for i in range(lo[0], hi[0] + 1):
            for j in range(lo[1], hi[1] + 1):
                self.cells.setdefault((i, j), []).append(k)

    def near(self, tri: np.ndarray) -> np.ndarray:
        found: set[int] = set(self.big)
        lo, hi = self._range(tri)
        if (hi - lo + 1).prod() > 256:
            found.update(range(len(self.triangles)))
        else:
            for i in range(lo[0], hi[0] + 1):
                for j in range(lo[1], hi[1] + 1):
                    found.update(self.cells.get((i, j), ()))
        if not found:
            return np.zeros((0, 3, 2))
        return np.array([self.triangles[k] for k in found])


def grow_pieces(vertices: np.ndarray, faces: np.ndarray, neighbours: np.ndarray, blocked: np.ndarray,
                guide: np.ndarray, band: float = np.inf, apart: float = 0.0, fans: bool = True) -> list[GrownPiece]:
    """Every facet in exactly one piece.

    vertices (n, 3), faces (t, 3) oriented outward, neighbours (t, 3) the facet across edge k
    (corner k to k + 1) or -1, blocked (t, 3) bool edges no piece crosses (creases), guide (t, 3)
    the guiding field at each facet's corners: facets are taken by its mean, and a piece takes only
    facets starting (by their lowest corner) within band of its first facet's lowest corner, so
    pieces run along the guide's level curves. A facet whose two new outline edges would each have
    its middle within ``apart`` of the other (a sliver taken by its short edge: a spike between two
    other pieces, its sides along both of theirs) does not join that way while a facet beside one
    of those edges is not yet in a piece (the piece that takes it takes the sliver along its side).
    fans: a piece that takes a long needle takes the needles beside it first (_long_needles); not
    where style lines cut the facets, whose strips along a line are the designer's seams.
    """
    t = len(faces)
    owner = np.full(t, -1, dtype=np.int64)
    edge_len = np.linalg.norm(vertices[np.roll(faces, -1, axis=1)] - vertices[faces], axis=2)  # (t, 3)
    cell = float(np.median(edge_len)) or 1.0
    pieces: list[GrownPiece] = []
    open_nb = np.where(blocked, -1, neighbours)
    low = guide.min(axis=1)
    order = guide.mean(axis=1)
    fan = _long_needles(vertices, faces, edge_len, apart) if apart > 0 and fans else None
    normals = facet_normals(vertices, faces) if fan is not None else None
    for seed in np.argsort(order, kind="stable"):
        if owner[seed] >= 0:
            continue
        pieces.append(_grow(int(seed), len(pieces), vertices, faces, open_nb, edge_len, order, low, owner, cell,
                            float(low[seed]) + band, apart, neighbours, fan, normals))
    if apart > 0:
        _hand_over_slivers(pieces, owner, vertices, faces, open_nb, neighbours, apart)
    return pieces


def _long_needles(vertices: np.ndarray, faces: np.ndarray, edge_len: np.ndarray, apart: float) -> np.ndarray | None:
    """(t,) bool: facets with a tip sharper than NEEDLE_DEGREES and an edge longer than FAN_APARTS
    spike reaches, or None where there is none. A CAD export lays a long planar face as a fan of such
    needles from one corner (br38x4: 57 needles up to 1056 mm long, 0.4 mm high). A piece that takes
    one takes the needles beside it across their long sides first, beyond its band, where the two lie
    in one plane to within FAN_DEGREES (across a low-poly figure's curves such fans made Sweet Home
    3D's bulldog fail). Grown as the others, each needle went by its short side to the piece beyond
    it, a spike along the next needle's piece, and two outlines ran a hair apart for hundreds of mm."""
    needles = _needle_corners(vertices, faces).any(axis=1) & (edge_len.max(axis=1) > FAN_APARTS * apart)
    return needles if needles.any() else None


def _hand_over_slivers(pieces: list[GrownPiece], owner: np.ndarray, vertices: np.ndarray, faces: np.ndarray,
                       open_nb: np.ndarray, neighbours: np.ndarray, apart: float) -> None:
    """Spikes and slivers of pieces given away, facet by facet from their ends, to the pieces along
    their sides where they lay flat without overlap; pieces left empty are dropped.

    A spike (a facet whose two long sides run within ``apart`` of each other) left at the end of a
    piece or as a piece of its own by the order of growth, or a piece narrower than twice that (a
    strip of needles across a thin blade's trailing edge) would leave the pieces along its two sides
    with outlines a hair apart that share no point: neither seam could be sewn, and no one can cut a
    0.1 mm wide strip. In the pieces along its sides it is part of their surface. So does a needle (a
    facet whose tip is sharper than NEEDLE_DEGREES) at the end of a piece.
    """
    across = np.where(neighbours >= 0, owner[np.maximum(neighbours, 0)], -1)  # (t, 3) the piece across each edge
    # spiked[t, j]: facet t is a spike with its tip at corner j (the edges j - 1 and j run along each other),
    # or a needle there
    spiked = np.column_stack([_spikes(vertices[faces[:, (j - 1) % 3]], vertices[faces[:, j]],
                                      vertices[faces[:, (j + 1) % 3]], apart) for j in range(3)])
    spiked |= _needle_corners(vertices, faces)
    moved = False
    width = np.array([_width(piece) for piece in pieces])  # (kept up to date for the pieces a round changes)
    for _ in range(_SLIVER_ROUNDS):
        inside = (across == owner[:, None]) & (neighbours >= 0)
        thin = width < 2 * apart
        changed: set[int] = set()
        ends = inside.sum(axis=1) <= 1
        ends &= thin[owner] | spiked.any(axis=1)
        progress = False
        for g in map(int, np.flatnonzero(ends)):
            home = pieces[int(owner[g])]
            alone = len(home.faces) == 1
            # its tip r: the corner opposite its one edge inside the piece (any corner of a lone facet)
            inner = np.flatnonzero((across[g] == owner[g]) & (neighbours[g] >= 0))
            if len(inner) > 1:
                continue  # (a facet beside it was given away this round: an edge more is inside now)
            tips = range(3) if alone else [(int(inner[0]) + 2) % 3]
            for j in tips:
                if not thin[owner[g]] and not spiked[g, j]:
                    continue
                r = int(faces[g, j])
                if not alone and np.count_nonzero(faces[home.faces] == r) != 1:
                    continue  # (r is a corner of other facets of its piece: the facet is no end of it)
                target = next((int(across[g, side]) for side in ((j - 1) % 3, j)
                               if across[g, side] >= 0 and across[g, side] != owner[g] and open_nb[g, side] >= 0
                               and _take_spike(pieces[int(across[g, side])], g, faces[g], side, vertices)), -1)
                if target >= 0:
                    _drop_spike(home, g, r)
                    changed.update((int(owner[g]), target))
                    owner[g] = target
                    beside = neighbours[g][neighbours[g] >= 0]
                    across[beside] = np.where(neighbours[beside] == g, target, across[beside])
                    moved = progress = True
                    break
        if not progress:
            break
        for k in changed:
            width[k] = _width(pieces[k])
    if moved:
        pieces[:] = [piece for piece in pieces if len(piece.faces)]


def _spikes(p: np.ndarray, r: np.ndarray, q: np.ndarray, apart: float) -> np.ndarray:
    """(m,) bool: _spike row by row, for corners p, r, q (m, 3) each."""
    def off(m: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        d = b - a
        t = np.clip(np.einsum("ij,ij->i", m - a, d) / np.maximum(np.einsum("ij,ij->i", d, d), 1e-300), 0.0, 1.0)
        return np.linalg.norm(m - a - t[:, None] * d, axis=1)

    return (off(0.5 * (p + r), r, q) <= apart) & (off(0.5 * (r + q), p, r) <= apart)


def _needle_corners(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(t, 3) bool: the facet's angle at corner j is under NEEDLE_DEGREES. At the end of a piece
    such a tip runs thinner than a seam's reach along its neighbours for a reach over the sine of
    its angle (a 1 degree tip: 57 reaches), where a seam measured edge by edge counts it on both
    of its sides."""
    p = vertices[faces]
    u = np.roll(p, -1, axis=1) - p  # corner j -> j + 1
    w = np.roll(p, 1, axis=1) - p  # corner j -> j - 1
    cos = np.einsum("tjd,tjd->tj", u, w) / np.maximum(np.linalg.norm(u, axis=2) * np.linalg.norm(w, axis=2), 1e-300)
    return cos > np.cos(np.radians(NEEDLE_DEGREES))


def _width(piece: GrownPiece) -> float:
    """Twice the flat area over the outline's length: a strip's width."""
    loop = piece.flat[piece.outline]
    x, y = loop[:, 0], loop[:, 1]
    area = 0.5 * abs(float(x @ np.roll(y, -1) - y @ np.roll(x, -1)))
    length = float(np.linalg.norm(np.roll(loop, -1, axis=0) - loop, axis=1).sum())
    return 2 * area / max(length, 1e-300)


def _take_spike(piece: GrownPiece, g: int, corners: np.ndarray, side: int, vertices: np.ndarray) -> bool:
    """Lay facet g (corners) beside the piece along the facet's edge ``side`` (its outline edge x -> y,
    the facet on its right); False where its third corner is in the piece already or it would overlap."""
    x, y = int(corners[(side + 1) % 3]), int(corners[side])  # the facet runs y -> x; the piece x -> y
    z = int(corners[(side + 2) % 3])
    at_x, at_y = np.flatnonzero(piece.vertices == x), np.flatnonzero(piece.vertices == y)
    if (piece.vertices == z).any() or len(at_x) == 0 or len(at_y) == 0:
        return False
    lx, ly = int(at_x[0]), int(at_y[0])
    at = np.flatnonzero(piece.outline == lx)
    if len(at) != 1 or piece.outline[(at[0] + 1) % len(piece.outline)] != ly:
        return False
    lxz, lyz = (float(np.linalg.norm(vertices[z] - vertices[w])) for w in (x, y))
    if not np.hypot(*(piece.flat[ly] - piece.flat[lx])) > 0:
        return False
    pz = _apex(piece.flat[lx], piece.flat[ly], lxz, lyz)
    others = piece.flat[piece.triangles]
    if _overlaps(np.array([piece.flat[lx], pz, piece.flat[ly]]), others) or _touches(
            piece.flat[lx], pz, piece.flat[ly], others, TOUCH_SHARE * (lxz + lyz)):
        return False
    n = len(piece.vertices)
    piece.faces = np.append(piece.faces, g)
    piece.vertices = np.append(piece.vertices, z)
    piece.flat = np.vstack([piece.flat, pz])
    piece.triangles = np.vstack([piece.triangles, [[ly, lx, n]]])  # (y, x, z) counter-clockwise
    piece.outline = np.insert(piece.outline, at[0] + 1, n)
    return True


def _drop_spike(piece: GrownPiece, g: int, r: int) -> None:
    """Take facet g and its tip r (a corner of no other facet of the piece) out of the piece."""
    keep = piece.faces != g
    if not keep.any():
        piece.faces = piece.faces[keep]
        return
    lr = int(np.flatnonzero(piece.vertices == r)[0])
    piece.faces = piece.faces[keep]
    renumber = np.arange(len(piece.vertices)) - (np.arange(len(piece.vertices)) > lr)
    piece.triangles = renumber[piece.triangles[keep]]
    piece.outline = renumber[piece.outline[piece.outline != lr]]
    piece.vertices = np.delete(piece.vertices, lr)
    piece.flat = np.delete(piece.flat, lr, axis=0)


def _grow(seed: int, label: int, vertices: np.ndarray, faces: np.ndarray, open_nb: np.ndarray,
          edge_len: np.ndarray, order: np.ndarray, low: np.ndarray, owner: np.ndarray, cell: float,
          reach: float, apart: float = 0.0, neighbours: np.ndarray | None = None,
          fan: np.ndarray | None = None, normals: np.ndarray | None = None) -> GrownPiece:
    a, b, c = (int(x) for x in faces[seed])
    lab, lbc, lca = edge_len[seed]
    pa = np.zeros(2)
    pb = np.array([lab, 0.0])
    pc = _apex(pb, pa, lbc, lca)  # right of b -> a = left of a -> b: counter-clockwise
    flat: dict[int, np.ndarray] = {a: pa, b: pb, c: pc}
    nxt = {a: b, b: c, c: a}
    prv = {b: a, c: b, a: c}
    cells = _Cells(cell)
    cells.add(np.array([pa, pb, pc]))
    owner[seed] = label
    members = [seed]
    tris = [(a, b, c)]
    heap: list[tuple[float, int, int, int]] = []  # (guide, facet, its edge index, tie-break)
    counter = 0

    def push(face: int) -> None:
        nonlocal counter
        for k in range(3):
            g = int(open_nb[face, k])
            if g < 0 or owner[g] >= 0:
                continue
            if (fan is not None and normals is not None and fan[face] and fan[g]
                    and float(normals[face] @ normals[g]) > _FAN_COS):  # a needle beside one in its plane: first
                counter += 1
                heapq.heappush(heap, (-np.inf, face, k, counter))
            elif low[g] <= reach:
                counter += 1
                heapq.heappush(heap, (float(order[g]), face, k, counter))

    push(seed)
    while heap:
        _, face, k, _ = heapq.heappop(heap)
        g = int(open_nb[face, k])
        if owner[g] >= 0:
            continue
        p, q = int(faces[face, k]), int(faces[face, (k + 1) % 3])  # the piece's boundary edge p -> q
        if nxt.get(p) != q:
            continue
        corners = [int(x) for x in faces[g]]
        kk = next(i for i in range(3) if corners[i] == q and corners[(i + 1) % 3] == p)
        r = corners[(kk + 2) % 3]
        # facet g runs q -> p -> r: its edge kk + 1 is p -> r, its edge kk + 2 is r -> q
        lpr, lrq = edge_len[g, (kk + 1) % 3], edge_len[g, (kk + 2) % 3]
        pr = _apex(flat[p], flat[q], lpr, lrq)
        if np.isnan(pr[0]):
            continue
        if r in flat:
            closes = (nxt.get(q) == r) != (prv.get(p) == r)  # both: the last hole of a closed part
            gap = float(np.hypot(*(flat[r] - pr)))
            if not closes or gap > 1e-9 * max(lpr, lrq):
                continue
            if nxt.get(q) == r and not _open_between(faces, open_nb, owner, label, g, q, r):
                continue
            if prv.get(p) == r and not _open_between(faces, open_nb, owner, label, g, r, p):
                continue
            notch = np.array([flat[p], pr, flat[q]])
            if _overlaps(notch, cells.near(notch)):
                continue  # (a piece wrapped round a sheet's thin rim: the notch's far side holds another layer)
            if nxt.get(q) == r:  # fills the notch at q: p -> r
                del prv[q], nxt[q]
                nxt[p], prv[r] = r, p
            else:  # fills the notch at p: r -> q
                del prv[p], nxt[p]
                nxt[r], prv[q] = q, r
        else:
            if (apart > 0 and neighbours is not None
                    and any(x >= 0 and owner[x] < 0 for x in (neighbours[g, (kk + 1) % 3], neighbours[g, (kk + 2) % 3]))
                    and _spike(vertices[p], vertices[r], vertices[q], apart)):
                continue  # (a facet not yet taken beside it takes it along a long edge; else it stays a spike)
            new = np.array([flat[p], pr, flat[q]])
            near = cells.near(new)
            if _overlaps(new, near) or _touches(flat[p], pr, flat[q], near, TOUCH_SHARE * (lpr + lrq)):
                continue
            flat[r] = pr
            nxt[p], nxt[r] = r, q
            prv[r], prv[q] = p, r
        cells.add(np.array([flat[p], flat[r], flat[q]]))
        owner[g] = label
        members.append(g)
        tris.append((q, p, r))
        push(g)
    ids = np.array(sorted(flat), dtype=np.int64)
    local = {v: i for i, v in enumerate(ids)}
    start = next(iter(nxt))
    loop = [start]
    v = nxt[start]
    while v != start:
        loop.append(v)
        v = nxt[v]
    # (q, p, r) with r right of p -> q is counter-clockwise in the plane, as the seed (a, b, c) is
    triangles = np.array([[local[x] for x in tri] for tri in tris], dtype=np.int64)
    outline = np.array([local[x] for x in loop], dtype=np.int64)
    return GrownPiece(np.array(members, dtype=np.int64), ids, np.array([flat[v] for v in ids]), triangles, outline)


def _open_between(faces: np.ndarray, open_nb: np.ndarray, owner: np.ndarray, label: int, g: int, x: int,
                  y: int) -> bool:
    """Whether facet g may join along its edge x-y: the facet of this piece on the other side is
    its open neighbour there (not across a crease)."""
    corners = [int(c) for c in faces[g]]
    for k in range(3):
        if {corners[k], corners[(k + 1) % 3]} == {x, y}:
            other = int(open_nb[g, k])
            return other >= 0 and owner[other] == label
    return False
