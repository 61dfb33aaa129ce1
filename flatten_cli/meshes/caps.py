"""Curved caps: where a run of a mesh ends in a face across its axis that is not flat (a saddle,
a cupped base, a tilted or wavy top), the planar piece closing the run's last section would be
out of tolerance. Such a cap goes through the same method along another axis: the mesh beyond
the run's last section is cut off exactly there (an open mesh whose boundary is that section),
divided into runs of sections along an axis in the cap's plane (bodies.mesh_runs) and flattened
in stripes like any band. Its pieces are sewn to the band along the rim: their sections end on
the band's last directrix, the thin planar lens between each stripe's side and the rim joins the
piece, and the band's edges take the sections' ends, so both sides of the seam have the same
vertices (SectionSurface.end_on, seal_to_rim, split_rim_edges); the sealed pieces are measured
again (measure_sealed).

A flat face stays one exact planar piece: a cap is curved when the mesh beyond the run's last
section stands out of that section's plane by more than CURVED_CAP_FRACTION of the tolerance.

Where a section reaches the rim at a slant, it turns to meet the rim square over its last
stretch (sections.squared_ends): each cap piece then has square corners at the rim instead of a
sharp one running on along it, and the outlines near those corners are cut into short edges
(seams.refine_near_junctions), so both sides of every seam have the same length near it.

Where the wall stands above the cap's level at an extreme of the cap along its slicing axis, the
cap's section there leaves the rim and comes back to the same point, a fold within one piece
with no seam of the band to match: its vertices near the rim are left out (sections._cleared_fold).

Limits: such a fold's stripe can miss the tolerance; where the wall stands above the cap's level
at both ends of the tip along two slopes (a top tilted in x and y), the last stripes there come
out thinner than a seam's reach.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from ..model import FlatPiece
from ..options import Metric, Options
from ..readers.base import MeshInput
from .directrices import closest_on_loop
from .slicing import clip_beyond

__all__ = ["CURVED_CAP_FRACTION", "SEAM_REACH", "standout", "faces_beyond_loop", "cap_region", "cap_axis",
           "in_plane_axes", "ends_height", "on_rim", "seal_to_rim", "split_rim_edges",
           "measure_sealed", "rim_gap"]

# The planar cap's deviation is at least the standout, and equals it where the face is a height
# field over the cap; the remaining tenth covers what the standout does not see (a face leaning
# out over its rim, the checker's sampling). Below it, one exact piece beats several stripes.
CURVED_CAP_FRACTION = 0.9
# A cap's section within this share of the tolerance of the rim runs along it: the tip of the cap
# there (SectionSurface.end_on), and the reach its ends turn square from (sections.squared_ends).
SEAM_REACH = 0.5


def standout(vertices: np.ndarray, faces: np.ndarray, axis: np.ndarray, level: float, upper: bool) -> float:
    """How far the mesh beyond the plane x . axis = level stands out of it.

    vertices : (n, 3) float ; faces : (t, 3) int, the part's ; axis : (3,) unit vector
    upper    : the cap lies at x . axis > level (else below)
    """
    h = vertices[np.unique(faces)] @ axis - level
    beyond = h if upper else -h
    return float(max(beyond.max(initial=0.0), 0.0))


def faces_beyond_loop(vertices: np.ndarray, faces: np.ndarray, axis: np.ndarray, level: float, upper: bool,
                      loop: np.ndarray) -> np.ndarray:
    """The faces (f, 3) of a part that reach beyond the level and are connected, beyond it, to the
    run's loop there (k, 3), or lie within its footprint: its cap, not the ends of other runs at
    the same level (the other foot of a pair of legs).

    faces : (t, 3) int, the part's ; axis : (3,) unit vector ; upper : beyond is x . axis > level
    """
    from scipy.spatial import cKDTree

    from .slicing import mesh_components

    h = vertices @ axis - level
    reach = (h[faces] > 0 if upper else h[faces] < 0).any(axis=1)
    region = faces[reach]
    if len(region) == 0:
        return region
    count, _, label = mesh_components(len(vertices), region)
    if count == 1:
        return region
    # the piece whose faces lie nearest the loop's points, and any other within the loop's
    # footprint across the axis (a scan's noise poking beyond the level in islands)
    centres = vertices[region].mean(axis=1)
    _, nearest = cKDTree(centres).query(loop)
    keep = np.zeros(count, dtype=bool)
    keep[np.bincount(label[nearest], minlength=count).argmax()] = True
    middle = loop.mean(axis=0)
    across = (centres - middle) - np.outer((centres - middle) @ axis, axis)
    radius = float(np.linalg.norm((loop - middle) - np.outer((loop - middle) @ axis, axis), axis=1).max())
    keep[np.unique(label[np.linalg.norm(across, axis=1) <= 1.5 * radius])] = True
    return region[keep[label]]


def cap_region(mesh: MeshInput, faces: np.ndarray, axis: np.ndarray, level: float, upper: bool) -> MeshInput | None:
    """The part of the mesh beyond the level, cut exactly at it, as an open mesh of its own, or
    None when it is not a disk (a handle beyond the level, a second loop): such a cap stays planar.

    faces : (t, 3) int, the faces of the mesh's connected part that the cap closes
    """
    v, f = clip_beyond(mesh.vertices, faces, axis, level, upper)
    if len(f) == 0:
        return None
    edges = np.unique(np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1), axis=0)
    if len(v) - len(edges) + len(f) != 1:  # Euler characteristic of a disk
        return None
    return MeshInput(mesh.path, "mesh", v, f, mesh.units)


def in_plane_axes(vertices: np.ndarray, faces: np.ndarray, axis: np.ndarray,
                  basis: tuple[np.ndarray, np.ndarray]) -> list[np.ndarray]:
    """The two candidate slicing axes of a cap, in the plane across the run's axis: the principal
    directions of the faces' area within that plane (second moment, exact for linear
    triangles), the longer first; for a round cap, whose two moments are within 10%, the plane's
    basis (the seam's side and the one across it).
    vertices : (n, 3) ; faces : (t, 3) int ; axis : (3,) ; basis : (e1, e2) of the run's plane
    """
    a, b, c = vertices[faces[:, 0]], vertices[faces[:, 1]], vertices[faces[:, 2]]
    w = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)
    centre = (w[:, None] * (a + b + c) / 3).sum(axis=0) / max(float(w.sum()), 1e-300)
    e1, e2 = basis
    uv = [np.stack([(p - centre) @ e1, (p - centre) @ e2], axis=-1) for p in (a, b, c)]
    s = uv[0] + uv[1] + uv[2]
    m = (np.einsum("t,ti,tj->ij", w, s, s) + sum(np.einsum("t,ti,tj->ij", w, q, q) for q in uv)) / 12.0
    vals, vecs = np.linalg.eigh(m)
    if vals[1] <= 1.1 * max(vals[0], 1e-300):
        return [e1, e2]
    return [vecs[0, 1] * e1 + vecs[1, 1] * e2, vecs[0, 0] * e1 + vecs[1, 0] * e2]


def ends_height(points: np.ndarray, height: np.ndarray, direction: np.ndarray, near: float = 0.02
                ) -> tuple[float, float]:
    """How high the points stand at the two extremes along a direction: the largest height among
    the points within `near` of the extent from either end (0: the extreme points themselves).
    points (p, 3), height (p,)"""
    x = points @ direction
    reach = near * max(float(np.ptp(x)), 1e-300)
    return float(height[x >= x.max() - reach].max()), float(height[x <= x.min() + reach].max())


def cap_axis(region: MeshInput, axis: np.ndarray, basis: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """The slicing axis of a curved cap, in the cap's plane (perpendicular to the run's axis):
    of the two in_plane_axes, the one whose extremes stand less above the cap's level (there the
    sections shrink to a point, not to a fold up a piece of wall); the first on a tie.
    region : the cap's open mesh ; axis : (3,) the run's axis ; basis : (e1, e2) of the run's plane
    """
    v = region.vertices
    candidates = in_plane_axes(v, region.faces, axis, basis)
    height = np.abs((v - v.mean(axis=0)) @ axis)
    height -= height.min()
    scores = [sum(ends_height(v, height, d)) for d in candidates]
    best = candidates[int(np.argmin(scores))]
    best = best / np.linalg.norm(best)
    return best if best[np.argmax(np.abs(best))] > 0 else -best


def rim_gap(vertices: np.ndarray, rim: np.ndarray, axis: np.ndarray) -> float:
    """How far a cap's own boundary lies from the rim its sections are made to end on (the band's
    last directrix, a resampled loop): the chord error the cap's stripes keep in reserve on top
    of their facets' own (interpolation_gap).
    vertices : (n, 3) the cap's mesh, its boundary at the rim's level ; rim : (k, 3) ; axis : (3,)
    """
    h = vertices @ axis
    boundary = vertices[np.abs(h - float(rim[0] @ axis)) <= 1e-9 * max(float(np.ptp(vertices, axis=0).max()), 1e-300)]
    return float(closest_on_loop(boundary, rim)[0].max()) if len(boundary) else 0.0


def _lens(corner_a: np.ndarray, corner_b: np.ndarray, arc: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """(m + 2, 2) the planar polygon corner_a, arc..., corner_b in coordinates along the chord
    (s) and across it within the plane of the given normal (t)."""
    u = corner_b - corner_a
    u = u / max(float(np.linalg.norm(u)), 1e-300)
    w = np.cross(normal, u)
    rel = np.vstack([corner_a, arc, corner_b]) - corner_a
    return np.column_stack([rel @ u, rel @ w])


def on_rim(corners: np.ndarray, rim: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Which points lie on the rim loop, and where: (on (p,) bool, position (p,) float in
    [0, k): segment + t along the rim, vertex (p,) int: the rim vertex a point is, or -1).

    corners : (p, 3) float ; rim : (k, 3) float, its first point not repeated
    """
    gap, segment, t = closest_on_loop(corners, rim)
    on = gap <= 1e-9 * max(float(np.ptp(rim, axis=0).max()), 1e-300)
    k = len(rim)
    vertex = np.where(t == 0.0, segment, np.where(t == 1.0, (segment + 1) % k, -1))
    return on, (segment + t) % k, np.where(on, vertex, -1)


def seal_to_rim(piece: FlatPiece, corners: np.ndarray, rim: np.ndarray, rim_ids: np.ndarray,
                normal: np.ndarray) -> FlatPiece:
    """The piece of a curved cap, sewn to the band along the rim.

    piece   : a piece of the cap's stripes, before layout; vertex_ids into the pattern's 3D table
    corners : (n, 3) float  the 3D point of each of the piece's vertices
    rim     : (k, 3) float  the band's last directrix, a loop (its first point not repeated); the
              cap's sections end exactly on it (SectionSurface.end_on)
    rim_ids : (k,) int  the band's vertex ids of the rim points
    normal  : (3,) the run's axis: the rim lies in a plane across it, counter-clockwise about it

    A stripe's side is a chord from one section's end to the next; between them the rim bulges
    out by up to the stripe's deviation. The thin planar lens between chord and rim (its points
    all lie in the rim's plane) is added to the piece, unrolled exactly against the chord's flat
    image, so the piece's boundary along the rim is the band's own vertices and the seam has the
    same length on both sides (the band takes the sections' ends in turn: split_rim_edges). The
    piece's vertices that are rim vertices take the band's vertex ids.
    """
    from .regions import triangulate_polygon

    on, position, vertex = on_rim(corners, rim)
    ids = np.asarray(piece.vertex_ids, dtype=np.int64).copy()
    ids[vertex >= 0] = rim_ids[vertex[vertex >= 0]]
    outline = np.asarray(piece.outline, dtype=np.int64)
    following = np.roll(outline, -1)
    k = len(rim)
    ahead = (position[following] - position[outline]) % k
    behind = (position[outline] - position[following]) % k
    span = np.minimum(ahead, behind)
    # rim vertices strictly between the two ends of each outline edge on the rim
    between = np.where(ahead <= behind, np.ceil(position[outline] + ahead) - np.floor(position[outline]),
                       np.ceil(position[following] + behind) - np.floor(position[following])) - 1
    chords = np.flatnonzero(on[outline] & on[following] & (span > 0) & (between > 0))
    if len(chords) == 0:
        return dataclasses.replace(piece, vertex_ids=ids)
    flat, tri = np.asarray(piece.flat, dtype=float), np.asarray(piece.triangles, dtype=np.int64)
    f2 = flat[tri]
    signed = (f2[:, 1, 0] - f2[:, 0, 0]) * (f2[:, 2, 1] - f2[:, 0, 1]) \
        - (f2[:, 1, 1] - f2[:, 0, 1]) * (f2[:, 2, 0] - f2[:, 0, 0])
    winding = 1.0 if signed.sum() >= 0 else -1.0
    new_ids, new_flat, new_tri = [ids], [flat], [tri]
    inserts: list[tuple[int, np.ndarray]] = []
    dropped: list[int] = []  # triangles replaced by their fans
    added = 0.0
    count = len(flat)
    for pos in chords:  # a stripe has a chord on either side of the rim at most
        ia, ib = int(outline[pos]), int(following[pos])
        forward = bool(ahead[pos] <= behind[pos])
        n = int(between[pos])
        arc_idx = (np.floor(position[ia]).astype(np.int64) + 1 + np.arange(n)) % k if forward \
            else (np.ceil(position[ia]).astype(np.int64) - 1 - np.arange(n)) % k
        st = _lens(corners[ia], corners[ib], rim[arc_idx], normal)
        has_ab = (tri == ia).any(axis=1) & (tri == ib).any(axis=1)
        if not has_ab.any():
            continue
        third = int(np.setdiff1d(tri[np.flatnonzero(has_ab)[0]], [ia, ib])[0])
        bulge = st[1:-1, 1]
        extreme = float(bulge[np.argmax(np.abs(bulge))])
        # the rim runs counter-clockwise about the normal: its inside is left of a forward chord
        inside = 1.0 if forward else -1.0
        flat_enough = 1e-9 * max(float(st[-1, 0]), 1e-300)
        if (np.abs(bulge) <= flat_enough).all():
            # the rim runs along the chord: its points (a junction's marks) split the edge, the
            # triangle on it a fan from its third corner, exact in the plane
            owner = int(np.flatnonzero(has_ab)[0])
            corner = tri[owner]
            at = int(np.flatnonzero(corner == ia)[0])
            index = count + np.arange(n)
            chain = np.concatenate([[ia], index, [ib]]) if corner[(at + 1) % 3] == ib \
                else np.concatenate([[ib], index[::-1], [ia]])
            dropped.append(owner)
            new_ids.append(rim_ids[arc_idx])
            new_flat.append(flat[ia] + st[1:-1, :1] * (flat[ib] - flat[ia]) / max(float(st[-1, 0]), 1e-300))
            new_tri.append(np.column_stack([chain[:-1], chain[1:], np.full(n + 1, third)]))
            inserts.append((int(pos) + 1, index))
            count += n
            continue
        if abs(extreme) <= flat_enough or extreme * inside >= 0 or (bulge * np.sign(extreme) < -flat_enough).any():
            continue  # the rim bends inwards or crosses the chord: left as is
        # the lens in the plane: along the chord's flat image, on the side away from the piece
        fa, fb = flat[ia], flat[ib]
        along = (fb - fa) / max(float(np.linalg.norm(fb - fa)), 1e-300)
        left = np.array([-along[1], along[0]])
        away = -np.sign(float((flat[third] - fa) @ left)) * np.sign(extreme)
        lens_flat = fa + st[:, :1] * along + st[:, 1:] * away * left
        local = triangulate_polygon(st)
        if len(np.unique(local)) != len(st):
            continue  # a lens that is no simple polygon: left as is (the checker will tell)
        lf = lens_flat[local]
        orient = (lf[:, 1, 0] - lf[:, 0, 0]) * (lf[:, 2, 1] - lf[:, 0, 1]) \
            - (lf[:, 1, 1] - lf[:, 0, 1]) * (lf[:, 2, 0] - lf[:, 0, 0])
        local = np.where((orient * winding < 0)[:, None], local[:, [0, 2, 1]], local)
        added += 0.5 * float(np.abs(orient).sum())
        index = np.concatenate([[ia], count + np.arange(n), [ib]])
        new_ids.append(rim_ids[arc_idx])
        new_flat.append(lens_flat[1:-1])
        new_tri.append(index[local])
        inserts.append((int(pos) + 1, count + np.arange(n)))
        count += n
    for place, extra in sorted(inserts, key=lambda item: -item[0]):
        outline = np.insert(outline, place, extra)
    stats = dataclasses.replace(piece.stats, area_3d=piece.stats.area_3d + added,
                                area_flat=piece.stats.area_flat + added)
    return dataclasses.replace(piece, vertex_ids=np.concatenate(new_ids), flat=np.vstack(new_flat),
                               triangles=np.delete(np.vstack(new_tri), dropped, axis=0), outline=outline, stats=stats)


def split_rim_edges(piece: FlatPiece, rim_ids: np.ndarray, segment: np.ndarray, t: np.ndarray,
                    ids: np.ndarray) -> FlatPiece:
    """A band's piece with the cap's section ends inserted into its rim edges, so both sides of
    the seam have the same vertices.

    rim_ids : (k,) int  the vertex ids of the band's last directrix (the rim), in order
    segment, t, ids : (m,) each  a point rim[segment] + t (rim[segment + 1] - rim[segment]),
              0 < t < 1, and its vertex id
    The points lie on the edges, so the fans they make (seams.split_outline_edges) lie in
    their triangles' planes and their flat images are exact.
    """
    from .seams import split_outline_edges

    vid = np.asarray(piece.vertex_ids, dtype=np.int64)
    outline = np.asarray(piece.outline, dtype=np.int64)
    g0, g1 = vid[outline], vid[np.roll(outline, -1)]
    k = len(rim_ids)
    splits = []
    for s in np.unique(segment):  # the rim edges holding a section's end (two per cap stripe)
        ra, rb = rim_ids[s], rim_ids[(s + 1) % k]
        hit = np.flatnonzero(((g0 == ra) & (g1 == rb)) | ((g0 == rb) & (g1 == ra)))
        if len(hit) != 1:
            continue  # not an edge of this piece's outline
        mine = np.flatnonzero(segment == s)
        mine = mine[np.argsort(t[mine])]
        params, point_ids = t[mine], ids[mine]
        if g0[hit[0]] != ra:  # the outline walks this edge from rb to ra
            params, point_ids = 1.0 - params[::-1], point_ids[::-1]
        splits.append((int(hit[0]), params, point_ids))
    return split_outline_edges(piece, splits) if splits else piece


def measure_sealed(pieces: list[FlatPiece], corners: list[np.ndarray], surface: Any, options: Options
                   ) -> list[FlatPiece]:
    """The cap's pieces with their deviation measured as sealed (seal_to_rim): the stripes were
    measured without their lenses, so the rim's bulge beyond each chord counted there.

    pieces  : the cap's pieces ; corners : per piece, (n, 3) the 3D point of each of its vertices
    surface : the cap's SectionSurface, whose slicer holds the cap's own mesh
    Both ways, like a stripe: the surface samples of the stripe's levels (sections by spacing, with
    their corners, and the mesh's vertices) to the stripe's pieces, and the pieces' vertices,
    triangle centroids and edge midpoints to the cap's mesh; the mean over the surface samples.
    """
    from ..distance import points_to_triangles

    mesh_v, mesh_f = surface.slicer.vertices, surface.slicer.faces
    mesh_tri = mesh_v[mesh_f]
    triangles = [c[np.asarray(p.triangles)] for p, c in zip(pieces, corners, strict=True)]
    out = []
    for piece, tri in zip(pieces, triangles, strict=True):
        vb, ve = piece.stats.v_range
        # the pieces a stripe was cut into share its surface samples
        mine = np.vstack([t for p, t in zip(pieces, triangles, strict=True) if p.stats.v_range == (vb, ve)])
        sections = surface.curves(np.linspace(vb, ve, options.stripes.deviation_levels))
        samples = np.vstack([c.points for c in sections])
        to_piece = points_to_triangles(samples, mine)
        edges = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]).mean(axis=1)
        on_piece = np.vstack([tri.reshape(-1, 3), tri.mean(axis=1), edges])
        to_surface = points_to_triangles(on_piece, mesh_tri)
        largest = float(max(to_piece.max(), to_surface.max()))
        mean = float(to_piece.mean())
        measured = largest if options.metric == Metric.max else mean
        stats = dataclasses.replace(piece.stats, max_deviation=largest, mean_deviation=mean,
                                    within_tolerance=measured <= options.tolerance)
        out.append(dataclasses.replace(piece, stats=stats))
    return out
