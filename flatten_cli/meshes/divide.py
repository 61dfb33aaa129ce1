"""A mesh divided into pieces of flat facets: cleaned, simplified within the tolerance, cut at
creases, and grown into exactly developable pieces (unfold.py) that meet along shared edges.

This serves any mesh: limbs, handles, holes, open boundaries, creases and noise need no special
case, because every piece is a set of the simplified mesh's own facets, unrolled edge to edge;
neighbouring pieces share the facets' vertices along their seams.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

from ..distance import TriangleSearch, farthest_on_triangles, lattice_points, surface_samples
from ..errors import InputError
from ..model import FlatPiece, PieceStats
from ..options import Options
from .clean import CleanMesh, clean_mesh, collapse_short_edges, edge_table, stitch_cracks
from .simplify import SAMPLE_SPACING, Simplified, rim_edges, simplify_within
from .unfold import GrownPiece, crease_edges, grow_pieces, guide_field

__all__ = ["FacetDivision", "divide_into_facets", "facet_pieces", "sections_may_serve", "slivers", "BAND_EDGES"]

MAX_FACETS = 150_000  # pieces are grown facet by facet: beyond this a run would take minutes
CRACK_FRACTION = 0.25  # boundary vertices closer than this share of the tolerance are one (an unwelded seam)
SHORT_EDGE_FRACTION = 0.1  # edges shorter than this share of the tolerance are collapsed (sliver strips)
CHAIN_FRACTION = 0.4  # ... and a chain of them (a rounded edge's arc) where it moves the surface at most this share
CREASE_SCALE = 4.0  # creases are judged between the input's mean normals over this many tolerances
ROOT_FRACTION = 0.1  # a part's rim corner this share of the tolerance from another part's facet edge goes into it
SPIKE_FRACTION = 0.055  # a facet whose two new outline edges run this share of the tolerance apart joins no piece so
# (a little over the seam check's reach of 1/20: a coarse mesh's fair triangles stay joinable)
RIM_HUG_FRACTION = 0.1  # of the tolerance: an inner corner this near a shared rim's edge is moved onto it
BAND_EDGES = 2.0  # how far along the guide a piece reaches, in spans of a facet along it (90th percentile)


@dataclass
class FacetDivision:
    """The simplified facets, their creases, and (grown when first asked for) the pieces over them.
    Where sections serve a mesh, no piece is ever grown."""

    mesh: CleanMesh  # the input, its cracks stitched: what the facets simplify
    facets: Simplified
    creases: int  # crease edges of the facets (seams by the crease angle)
    parts: int  # connected parts of the facets
    crease_mask: np.ndarray  # (t, 3) bool: edge k of each facet is a crease
    component: np.ndarray  # (t,) int: the connected part of each facet
    reference: CleanMesh  # the input as read (welded only where vertices coincide): what pieces are measured to
    neighbours: np.ndarray  # (t, 3) int: the facet across each edge, or -1
    cut_mask: np.ndarray | None = None  # (t, 3) bool: edge k lies on a style line (--cuts), or no cuts
    spike_reach: float = 0.0  # a facet whose two new outline edges would run this near each other does not join so

    @property
    def blocked(self) -> np.ndarray:
        """(t, 3) bool: the edges no piece crosses: creases and cuts."""
        return self.crease_mask if self.cut_mask is None else self.crease_mask | self.cut_mask

    @cached_property
    def pieces(self) -> list[GrownPiece]:
        v, f = self.facets.vertices, self.facets.faces
        guide = guide_field(v, f, self.component)
        spread = guide.max(axis=1) - guide.min(axis=1)
        return grow_pieces(v, f, self.neighbours, self.blocked, guide,
                           BAND_EDGES * float(np.quantile(spread, 0.9)), self.spike_reach, fans=self.cut_mask is None)


def divide_into_facets(vertices: np.ndarray, faces: np.ndarray, options: Options, path: str = "",
                       shared_rim: bool = False) -> FacetDivision:
    """Clean, simplify within the tolerance and find the creases (the pieces grow on demand).

    vertices (n, 3), faces (t, 3): the mesh as read. shared_rim: its rim's points are shared with
    what lies beyond it (a STEP face's neighbours), so no rim edge is split.
    """
    from .slicing import mesh_components

    reference = clean_mesh(vertices, faces)
    if len(reference.faces) == 0:
        raise InputError(path, "no triangle of the mesh has any area")
    mesh = stitch_cracks(reference, CRACK_FRACTION * options.tolerance)
    # (not with style lines: there it made a grazing seam on the pebble's belt fail the shared checker)
    # (nor on a STEP face: its rim's points are its neighbours' too)
    short = 0.0 if options.cuts or shared_rim else SHORT_EDGE_FRACTION * options.tolerance
    mesh, moved = collapse_short_edges(mesh, short,
                                       chain_reach=CHAIN_FRACTION * options.tolerance)
    facets = simplify_within(mesh, options.tolerance, moved=moved, shared_rim=shared_rim)
    if len(facets.faces) > MAX_FACETS:
        from ..errors import BudgetError

        smallest = options.tolerance * len(facets.faces) / MAX_FACETS  # facets grow about as 1 / tolerance
        raise BudgetError(f"a tolerance of {options.tolerance:g} keeps {len(facets.faces)} facets of the mesh "
                          f"(at most {MAX_FACETS} are cut into pieces); try -t {smallest:.3g} or more")
    rooted = rims_into_edges(facets.vertices, facets.faces, ROOT_FRACTION * options.tolerance)
    if rooted is not facets.faces:
        facets = Simplified(facets.vertices, rooted, facets.deviation, facets.to_surface, facets.from_surface)
    if shared_rim:
        moved_v, kept_f = corners_onto_rim(facets.vertices, facets.faces, RIM_HUG_FRACTION * options.tolerance)
        if kept_f is not facets.faces:
            moved_by = RIM_HUG_FRACTION * options.tolerance  # (at most: the facets' own distances grow no more)
            facets = Simplified(moved_v, kept_f, facets.deviation + moved_by, facets.to_surface + moved_by,
                                facets.from_surface + moved_by)
    v, f = facets.vertices, facets.faces
    edges, face_edges, neighbours = edge_table(f)
    steep = crease_edges(v, f, neighbours, options.crease_angle)
    # a sliver's normal is no direction of the surface: its edges are judged by its neighbours only
    p = v[f]
    height = np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1) / np.maximum(
        np.linalg.norm(np.roll(p, -1, axis=1) - p, axis=2).max(axis=1), 1e-300)
    solid = height >= 0.25 * options.tolerance
    steep &= solid[:, None] & solid[np.where(neighbours >= 0, neighbours, 0)]
    judged = _input_creases(mesh, v, f, steep, options.crease_angle, CREASE_SCALE * options.tolerance)
    on_edge = np.zeros(len(edges), dtype=bool)
    on_edge[face_edges[judged]] = True  # both facets of an edge see the same crease
    creases = on_edge[face_edges] & (neighbours >= 0)
    count, _, component = mesh_components(len(v), f)
    return FacetDivision(mesh, facets, int(creases.sum()) // 2, count, creases, component, reference, neighbours,
                         spike_reach=SPIKE_FRACTION * options.tolerance)


def rims_into_edges(v: np.ndarray, f: np.ndarray, reach: float) -> np.ndarray:
    """Faces (t', 3) with each rim corner that lies within ``reach`` of the inside of a facet edge
    far from it along the surface (more than two edges away) put into that edge (both its facets
    split in a fan), or f itself.

    A part standing on another (a fin's open root on a fuselage) has its rim along the other's
    surface without a vertex in common: a seam of the other part that runs under the rim would lie
    along the rim's edges without sharing a point. Put into that edge, the rim's corners split
    it into the rim's own edges (edges of three facets, which no piece crosses): the seam is one.
    """
    out = f
    for _ in range(3 if reach > 0 else 0):  # (a facet with two such edges is split by one a round)
        split = _rims_into_edges_once(v, out, reach)
        if split is out:
            break
        out = split
    return out


def corners_onto_rim(v: np.ndarray, f: np.ndarray, reach: float) -> tuple[np.ndarray, np.ndarray]:
    """Vertices and faces with each inner corner that lies within reach of a rim edge moved onto it
    (onto the edge's end where its foot lies within reach of that end: the two are one vertex then),
    the facets left without area there dropped; or v and f themselves. A corner that would turn a
    facet over, or give an edge three facets, stays.

    On a STEP face the rim is its neighbours' edge too, often long (a loft's straight foot: 93 mm
    between two points); a facet with an inner corner 1 mm from it is a needle whose inner side runs
    within a seam check's reach of the neighbour's seam for half its length, so the face's side of
    that seam counts 38 mm more than the neighbour's (and a blend meeting a plane tangentially has
    a row of corners 0.06 mm inside its rim). Moved onto the rim, a corner splits the rim edge (the
    faces' sewing puts it into the neighbour's edge too), and the needle is gone."""
    from scipy.spatial import cKDTree

    rim = rim_edges(f)
    if not len(rim) or not reach > 0:
        return v, f
    on_rim = np.zeros(len(v), dtype=bool)
    on_rim[rim.ravel()] = True
    inner = np.setdiff1d(np.unique(f), np.flatnonzero(on_rim))
    if not len(inner):
        return v, f
    a, b = v[rim[:, 0]], v[rim[:, 1]]
    length = np.linalg.norm(b - a, axis=1)
    count = np.ceil(length / reach).astype(np.int64) + 1
    edge = np.repeat(np.arange(len(rim)), count)
    first = np.concatenate([[0], np.cumsum(count)[:-1]])
    t = (np.arange(len(edge)) - np.repeat(first, count)) / np.repeat(count - 1, count)
    samples = a[edge] + t[:, None] * (b - a)[edge]
    near = 4
    dist, found = cKDTree(samples).query(v[inner], k=near, distance_upper_bound=2.0 * reach)
    best_gap = np.full(len(inner), np.inf)
    best_edge = np.zeros(len(inner), dtype=np.int64)
    best_s = np.zeros(len(inner))
    for j in range(near):
        hit = np.flatnonzero(np.isfinite(dist[:, j]))
        e = edge[np.minimum(found[hit, j], len(edge) - 1)]
        p, ea, eb = v[inner[hit]], a[e], b[e]
        s = np.clip(np.einsum("ij,ij->i", p - ea, eb - ea) / np.maximum(length[e] ** 2, 1e-300), 0.0, 1.0)
        gap = np.linalg.norm(p - (ea + s[:, None] * (eb - ea)), axis=1)
        better = gap < best_gap[hit]
        rows = hit[better]
        best_gap[rows], best_edge[rows], best_s[rows] = gap[better], e[better], s[better]
    move = best_gap <= reach
    if not move.any():
        return v, f
    along = best_s * length[best_edge]
    # a foot within reach of an edge's end: that end
    to_start = along <= reach
    to_end = ~to_start & ((length[best_edge] - along) <= reach)
    target = np.where(to_start, rim[best_edge, 0], np.where(to_end, rim[best_edge, 1], -1))
    foot = a[best_edge] + best_s[:, None] * (b - a)[best_edge]
    before = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    for _ in range(4):
        moved = v.copy()
        slide = move & (target < 0)
        moved[inner[slide]] = foot[slide]
        index = np.arange(len(v))
        merge = move & (target >= 0)
        index[inner[merge]] = target[merge]
        g = index[f]
        after = np.cross(moved[g[:, 1]] - moved[g[:, 0]], moved[g[:, 2]] - moved[g[:, 0]])
        scale = np.linalg.norm(moved[g] - np.roll(moved[g], -1, axis=1), axis=2).max(axis=1) ** 2
        gone = (np.linalg.norm(after, axis=1) <= 1e-9 * np.maximum(scale, 1e-300)) | (g[:, 0] == g[:, 1]) | (
            g[:, 1] == g[:, 2]) | (g[:, 2] == g[:, 0])
        bad = ~gone & (np.einsum("ij,ij->i", before, after) <= 0.0)
        kept = g[~gone]
        kept_sides = np.sort(kept[:, [[0, 1], [1, 2], [2, 0]]].reshape(-1, 2), axis=1)
        side_keys, side_uses = np.unique(kept_sides, axis=0, return_counts=True)
        crowded = side_keys[side_uses > 2].ravel()
        if not bad.any() and not len(crowded):
            return moved, kept
        stay = np.isin(inner, f[bad].ravel()) | np.isin(inner, crowded) | np.isin(index[inner], crowded)
        if not (move & stay).any():
            break
        move &= ~stay
        if not move.any():
            break
    return v, f


def _rims_into_edges_once(v: np.ndarray, f: np.ndarray, reach: float) -> np.ndarray:
    from scipy.sparse import coo_matrix
    from scipy.spatial import cKDTree

    from .clean import edge_table

    edges, face_edges, neighbours = edge_table(f)
    rim_face, rim_corner = np.nonzero(neighbours < 0)
    if len(rim_face) == 0:
        return f
    rim = np.unique(np.concatenate([f[rim_face, rim_corner], f[rim_face, (rim_corner + 1) % 3]]))
    n = len(v)
    ring = coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(n, n)).tocsr()
    ring = ring + ring.T
    ring2 = (ring + ring @ ring).tocsr()  # the vertices two edges away or nearer
    pa, pb = v[edges[:, 0]], v[edges[:, 1]]
    length = np.linalg.norm(pb - pa, axis=1)
    step = np.maximum(np.ceil(length / reach).astype(np.int64), 1)
    if step.sum() > 5_000_000:
        return f
    edge_of = np.repeat(np.arange(len(edges)), step + 1)
    t = np.concatenate([np.linspace(0.0, 1.0, s + 1) for s in step])
    hits = cKDTree(pa[edge_of] + t[:, None] * (pb - pa)[edge_of]).query_ball_point(v[rim], r=1.5 * reach)
    cut: dict[int, list[tuple[float, int]]] = {}
    for w, found in zip(rim, hits, strict=True):
        best: tuple[float, int, float] | None = None  # (off, edge, s): the nearest such edge only
        for e in set(edge_of[found].tolist()):
            near_by = ring2.indices[ring2.indptr[w]:ring2.indptr[w + 1]]
            if np.isin(edges[e], near_by).any():
                continue  # (the part's own neighbourhood: a rim of another part is far along the surface)
            d = pb[e] - pa[e]
            s = float((v[w] - pa[e]) @ d) / max(float(d @ d), 1e-300)
            off = float(np.linalg.norm(v[w] - (pa[e] + s * d)))
            near = min(float(np.linalg.norm(v[w] - pa[e])), float(np.linalg.norm(v[w] - pb[e])))
            if 0.0 < s < 1.0 and off <= reach and near > 2 * max(off, reach) and (best is None or off < best[0]):
                best = (off, int(e), s)
        if best is not None:
            cut.setdefault(best[1], []).append((best[2], int(w)))
    if not cut:
        return f
    keep = np.ones(len(f), dtype=bool)
    extra: list[tuple[int, int, int]] = []
    for e, on in cut.items():
        x, y = (int(c) for c in edges[e])
        chain = [x] + [w for _, w in sorted(set(on))] + [y]
        sides = list(zip(*np.nonzero(face_edges == e), strict=True))
        if not all(keep[g] for g, _ in sides):
            continue  # (a facet with two such edges: the next round splits the other, on both sides)
        for g, k in sides:
            keep[g] = False
            z = int(f[g, (k + 2) % 3])
            run = chain if int(f[g, k]) == x else chain[::-1]
            extra.extend((p, q, z) for p, q in zip(run[:-1], run[1:], strict=True))
    return np.vstack([f[keep], np.array(extra, dtype=np.int64)])


def sections_may_serve(division: FacetDivision, axis: np.ndarray, seam: np.ndarray) -> bool:
    """Whether plane sections across the axis can divide this mesh: run on its facets (a coarse
    copy, cheap to slice), they leave no slab uncovered, and every crease runs across the axis
    (the rim of an end face), not along it for more than a tenth of the diagonal."""
    from ..readers.base import MeshInput
    from .bodies import mesh_runs

    v, f = division.facets.vertices, division.facets.faces
    face, corner = np.nonzero(division.crease_mask)
    if len(face):  # (each crease edge is seen from both its facets)
        d = v[f[face, (corner + 1) % 3]] - v[f[face, corner]]
        length = np.linalg.norm(d, axis=1)
        along = np.abs(d @ axis) > 0.3 * length
        if length[along].sum() > 2 * 0.1 * division.mesh.diagonal:
            return False
    runs, plan = mesh_runs(MeshInput("facets", "mesh", v, f, None), axis, seam, division.facets.deviation + 1e-9)
    return bool(runs) and not plan.get("not_covered")


def _input_creases(mesh: CleanMesh, v: np.ndarray, f: np.ndarray, steep: np.ndarray, angle: float | None,
                   radius: float) -> np.ndarray:
    """(t, 3) bool: which steep facet edges are creases of the input itself: the input's mean
    normals near the edge's middle, inside each of its two facets, differ by more than the angle.

    Coarse facets meet at steep angles over smooth curvature too, and scan noise tilts single
    triangles; only a sharp edge of the input keeps its angle between means taken over a
    neighbourhood of the given radius (a few tolerances) on either side.
    """
    out = np.zeros(f.shape, dtype=bool)
    face, corner = np.nonzero(steep)
    if angle is None or len(face) == 0:
        return out
    from scipy.spatial import cKDTree

    mv, mf = mesh.vertices, mesh.faces
    weighted = np.cross(mv[mf[:, 1]] - mv[mf[:, 0]], mv[mf[:, 2]] - mv[mf[:, 0]])  # area times normal
    tree = cKDTree(mv[mf].mean(axis=1))
    a, b = v[f[face, corner]], v[f[face, (corner + 1) % 3]]
    middle = 0.5 * (a + b)
    _, _, nb = edge_table(f)
    means = []
    for g in (face, nb[face, corner]):
        inward = v[f[g]].mean(axis=1) - middle
        span = np.linalg.norm(inward, axis=1, keepdims=True)
        reach = np.minimum(0.5 * radius, 0.7 * span)  # stay inside the facet
        point = middle + inward / np.maximum(span, 1e-300) * reach
        balls = tree.query_ball_point(point, r=radius / 3)
        sums = np.array([weighted[k].sum(axis=0) if len(k) else np.zeros(3) for k in balls])
        means.append(sums / np.maximum(np.linalg.norm(sums, axis=1, keepdims=True), 1e-300))
    sharp = np.einsum("ij,ij->i", means[0], means[1]) < np.cos(np.radians(angle))
    out[face[sharp], corner[sharp]] = True
    return out


def _stats(piece: GrownPiece, v3: np.ndarray, to_surface: np.ndarray, cover: np.ndarray, options: Options,
           level: float) -> PieceStats:
    tri3 = v3[piece.vertices][piece.triangles]
    tri2 = piece.flat[piece.triangles]
    area3 = float(0.5 * np.linalg.norm(np.cross(tri3[:, 1] - tri3[:, 0], tri3[:, 2] - tri3[:, 0]), axis=1).sum())
    e1, e2 = tri2[:, 1] - tri2[:, 0], tri2[:, 2] - tri2[:, 0]
    area2 = float(np.abs(0.5 * (e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])).sum())
    pairs = ((0, 1), (1, 2), (2, 0))
    l3 = np.concatenate([np.linalg.norm(tri3[:, i] - tri3[:, j], axis=1) for i, j in pairs])
    l2 = np.concatenate([np.linalg.norm(tri2[:, i] - tri2[:, j], axis=1) for i, j in pairs])
    strain = float(np.max(np.abs(l2 - l3) / np.maximum(l3, 1e-300)))
    hug = float(to_surface[piece.faces].max())
    covered = float(cover.max()) if len(cover) else 0.0
    deviation = max(hug, covered)
    within = deviation <= options.tolerance
    figures = None
    if options.max_strain > 0:
        from ..elastic.strain import strain_figures

        grain = None if options.grain is None else np.asarray(options.grain, dtype=float)
        figures = strain_figures(tri3, tri2, grain).as_dict()
        within = within and figures["max"] <= options.max_strain * (1 + 1e-9)
    return PieceStats(v_range=(level, level), max_deviation=deviation,
                      mean_deviation=float(cover.mean()) if len(cover) else 0.0, area_3d=area3, area_flat=area2,
                      max_edge_strain=strain, developability=0.0, diagonal_strain=0.0,
                      within_tolerance=within, rulings=len(piece.faces) - 1, strain=figures)


def _interior_edges(piece: GrownPiece) -> np.ndarray:
    """(r, 2) the edges inside the piece (its bend lines), into the piece's vertices."""
    tri = piece.triangles
    e = np.sort(np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]), axis=1)
    keys, counts = np.unique(e[:, 0] * (len(piece.vertices) + 1) + e[:, 1], return_counts=True)
    inner = keys[counts == 2]
    return np.column_stack([inner // (len(piece.vertices) + 1), inner % (len(piece.vertices) + 1)])


def facet_pieces(division: FacetDivision, options: Options, offset: int = 0, prefix: str = "",
                 grown: list[GrownPiece] | None = None, names: list[str] | None = None
                 ) -> tuple[np.ndarray, list[FlatPiece], dict[str, Any]]:
    """The division's pieces (or the given ones, over its facets) as FlatPieces, each measured both
    ways against the cleaned mesh; with --max-strain, their strain too.

    returns (the facets' vertices (n, 3), the pieces, the report's division block)
    """
    mesh, facets = division.reference, division.facets
    v3, f3 = facets.vertices, facets.faces
    order = 3
    per = (order + 1) * (order + 2) // 2
    lattice = lattice_points(v3, f3, order)
    surface = TriangleSearch(mesh.vertices[mesh.faces])
    to_surface = farthest_on_triangles(surface, v3, f3, SAMPLE_SPACING * options.tolerance, order)
    # every point of the input to the facets: its distance, and the piece of the nearest facet
    probe = surface_samples(mesh.vertices, mesh.faces, SAMPLE_SPACING * options.tolerance)
    cover = TriangleSearch(v3[f3]).distances(probe)
    from scipy.spatial import cKDTree

    grown = division.pieces if grown is None else grown
    piece_of_face = np.empty(len(f3), dtype=np.int64)
    for k, piece in enumerate(grown):
        piece_of_face[piece.faces] = k
    _, nearest = cKDTree(lattice).query(probe)
    piece_of_probe = piece_of_face[nearest // per]
    by_piece = np.argsort(piece_of_probe, kind="stable")  # each piece's probes in their order, in one run
    bounds = np.searchsorted(piece_of_probe[by_piece], np.arange(len(grown) + 1))
    cover = cover[by_piece]
    width = max(2, len(str(len(grown))))
    pieces = []
    for k, piece in enumerate(grown):  # v_range: the piece's place in the order it was grown
        stats = _stats(piece, v3, to_surface, cover[bounds[k]:bounds[k + 1]], options, float(k))
        name = names[k] if names is not None else f"P{k + 1:0{width}d}"
        pieces.append(FlatPiece(f"{prefix}{name}", offset + piece.vertices, piece.flat.copy(),
                                piece.triangles.copy(), piece.outline.copy(), _interior_edges(piece), stats))
    block = {
        "method": "facets",
        "facets": {"triangles": int(len(f3)), "vertices": int(len(v3)), "input_triangles": int(len(mesh.faces)),
                   "deviation": facets.deviation, "to_surface": facets.to_surface,
                   "from_surface": facets.from_surface},
        "crease_angle": options.crease_angle, "crease_edges": division.creases, "parts": division.parts,
        "pieces": [p.id for p in pieces],
    }
    return v3, pieces, block


def slivers(points_3d: np.ndarray, pieces: list[FlatPiece], reach: float, rim: np.ndarray | None = None) -> set[int]:
    """The pieces narrower than reach on the whole (flat area under reach times half the outline)
    whose every corner lies within reach of the other pieces (or of the rim, (r, 2, 3) segments where
    others' pieces lie beyond: a STEP face's edges): slivers of near-degenerate triangles along a
    thin edge (a "bad" STL's wing: 16.8 mm long, 0.0006 mm wide, its two sides on one neighbour's
    seam, so a seam check counted that seam twice). What they cover lies within their width of the
    rest, so they can go. points_3d: the table the pieces' vertex_ids index."""
    thin = []
    for k, p in enumerate(pieces):
        ring = points_3d[p.vertex_ids[p.outline]]
        half_outline = 0.5 * float(np.linalg.norm(np.roll(ring, -1, axis=0) - ring, axis=1).sum())
        if p.stats.area_flat < reach * half_outline:
            thin.append(k)
    if not thin or len(thin) == len(pieces):
        return set()
    thin_set = set(thin)
    rest = np.vstack([points_3d[p.vertex_ids][p.triangles] for k, p in enumerate(pieces) if k not in thin_set])
    corners = points_3d[np.concatenate([pieces[k].vertex_ids for k in thin])]
    gap = TriangleSearch(rest).distances(corners)  # every thin piece's corners in one query
    if rim is not None and len(rim):
        gap = np.minimum(gap, _to_segments(corners, rim))
    worst = np.maximum.reduceat(gap, np.cumsum([0] + [len(pieces[k].vertex_ids) for k in thin[:-1]]))
    return {k for k, w in zip(thin, worst, strict=True) if w <= reach}


def _to_segments(points: np.ndarray, segments: np.ndarray) -> np.ndarray:
    """(p,) each point's distance to the nearest of the segments (s, 2, 3), a few thousand at a time."""
    a, ab = segments[:, 0], segments[:, 1] - segments[:, 0]
    square = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300)
    out = np.empty(len(points))
    step = max(1, 2_000_000 // max(len(segments), 1))
    for start in range(0, len(points), step):
        p = points[start:start + step, None, :] - a[None]
        t = np.clip(np.einsum("pij,ij->pi", p, ab) / square, 0.0, 1.0)
        out[start:start + step] = np.linalg.norm(p - t[..., None] * ab[None], axis=2).min(axis=1)
    return out
