"""A mesh as users bring it, made fit to divide: coincident vertices welded (STL stores every
triangle's corners apart), degenerate and repeated triangles dropped, and the edges two triangles
share found once (an edge of three or more triangles joins none of them)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["CleanMesh", "clean_mesh", "collapse_short_edges", "edge_table", "stitch_cracks", "weld_points"]


@dataclass(frozen=True)
class CleanMesh:
    """vertices (n, 3) float, faces (t, 3) int, diagonal of the bounding box."""

    vertices: np.ndarray
    faces: np.ndarray
    diagonal: float


def clean_mesh(vertices: np.ndarray, faces: np.ndarray, crack: float = 0.0) -> CleanMesh:
    """Weld vertices closer than 1e-9 of the bounding-box diagonal, and boundary vertices closer
    than `crack` to another boundary vertex (the two sides of an unwelded seam); drop triangles
    that lose their area or repeat another one; drop unused vertices.

    vertices : (n, 3) float ; faces : (t, 3) int
    """
    v = np.asarray(vertices, dtype=float)
    f = np.asarray(faces, dtype=np.int64)
    diag = float(np.linalg.norm(v.max(axis=0) - v.min(axis=0))) or 1.0
    first, inverse = weld_points(v)
    f = inverse[f]
    v = v[first]
    if crack > 0:
        v, f = _stitch_cracks(v, f, crack)
        f = f[(f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2])]
        f = _zip_t_junctions(v, f, crack)
    f = f[(f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2])]
    area2 = np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1)
    f = f[area2 > 1e-14 * diag * diag]
    keep, _ = _unique_rows(np.sort(f, axis=1))
    f = f[np.sort(keep)]
    used, f = np.unique(f, return_inverse=True)
    return CleanMesh(v[used], orient_consistently(f.reshape(-1, 3)), diag)


def stitch_cracks(mesh: CleanMesh, crack: float) -> CleanMesh:
    """clean_mesh's crack stitching on a mesh clean_mesh made: the mesh itself where no crack or
    T-junction is found (cleaning it again changes nothing, and on a 1.3M-triangle scan costs 3 s)."""
    v, f = _stitch_cracks(mesh.vertices, mesh.faces, crack)
    if v is mesh.vertices and f is mesh.faces and _zip_t_junctions(v, f, crack) is f:
        return mesh
    return clean_mesh(mesh.vertices, mesh.faces, crack=crack)


def orient_consistently(faces: np.ndarray) -> np.ndarray:
    """The faces turned so that every two sharing an edge run it in opposite directions, where the
    surface allows (a Moebius band does not); each connected part keeps the orientation most of its
    faces had, so pieces are not mirrored. Exports with faces flipped at random would otherwise meet
    along no edge at all (CGAL's bull with 30 % flipped: 646 pieces against 139)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import breadth_first_order, connected_components

    t = len(faces)
    if t == 0:
        return faces
    a = faces.reshape(-1)
    b = np.roll(faces, -1, axis=1).reshape(-1)
    key = np.minimum(a, b) * (int(faces.max()) + 1) + np.maximum(a, b)
    _, edge_of, counts = np.unique(key, return_inverse=True, return_counts=True)
    order = np.argsort(edge_of, kind="stable")
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    pair = np.flatnonzero(counts == 2)
    h0, h1 = order[starts[pair]], order[starts[pair] + 1]
    same = a[h0] == a[h1]
    if not same.any():
        return faces
    f0, f1 = h0 // 3, h1 // 3
    graph = coo_matrix((np.ones(len(f0)), (f0, f1)), shape=(t, t)).tocsr()
    parts, label = connected_components(graph, directed=False)
    # one search from a virtual root joined to the first face of every part
    firsts = np.unique(label, return_index=True)[1]
    rows = np.concatenate([f0, np.full(parts, t)])
    cols = np.concatenate([f1, firsts])
    tree = coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(t + 1, t + 1)).tocsr()
    _, parent = breadth_first_order(tree, t, directed=False, return_predecessors=True)
    parent = parent[:t]
    parent[firsts] = firsts
    # whether each face runs a shared edge the same way as its parent in the search
    mark = np.where(same, 4.0, 1.0)  # summed where two faces share two edges: 4 or more has a same-way one
    flag = coo_matrix((np.concatenate([mark, mark]), (np.concatenate([f0, f1]), np.concatenate([f1, f0]))),
                      shape=(t, t)).tocsr()
    kids = np.flatnonzero(parent != np.arange(t))
    flip = np.zeros(t, dtype=bool)
    flip[kids] = np.asarray(flag[kids, parent[kids]]).ravel() >= 4
    # each face's parity to its part's first face: pointer doubling up the search tree
    up = parent.copy()
    for _ in range(int(np.ceil(np.log2(max(t, 2)))) + 1):
        flip ^= flip[up] & (up != np.arange(t))
        up = up[up]
    flipped_share = np.bincount(label, weights=flip, minlength=parts) / np.bincount(label, minlength=parts)
    flip ^= flipped_share[label] > 0.5
    out = faces.copy()
    out[flip] = out[flip][:, ::-1]
    return out


VANISHED_SHARE = 4.0  # of the short-edge length: how far from every vertex left a vertex lost its part


def collapse_short_edges(mesh: CleanMesh, length: float, passes: int = 3,
                         chain_reach: float = 0.0) -> tuple[CleanMesh, float]:
    """The mesh with every cluster of vertices joined by edges shorter than ``length`` merged at
    its mean, again while merging leaves such edges (at most ``passes`` times), and how far that
    moved the surface at most.

    Marching cubes and CAD tessellators leave strips of slivers a few hundredths of a millimetre
    wide; no simplification collapses them (a collapse there flips a sliver's normal), so they
    would become pieces' tongues that narrow, or pieces of one sliver. A cluster reaching farther
    than ``length`` from its mean (a chain of short edges) is merged only within ``chain_reach``,
    and only where the merged surface is measured within it of the surface before, both ways: a
    blade's rounded edge, 18 short edges round a 0.45 mm arc, becomes the sharp edge it is at a
    tolerance of 1.3 mm (its strips of needles made pieces 0.03 mm wide), where a thin tube's loops
    merged to points would leave no surface there at all and are kept.
    """
    out = mesh
    for _ in range(passes):
        out, merged = _collapse_once(out, length, length)
        if merged is None:
            break
    moved = 0.0
    if out is not mesh:
        from scipy.spatial import cKDTree

        shift = cKDTree(out.vertices).query(mesh.vertices)[0]
        # a merge moves a vertex at most ``length``; one farther than a few of those from every vertex left
        # lost its surface with its part, thinner than ``length`` all over (a STEP model's lead drawn as a
        # wire 0.001 mm across and 0.1 mm long; a tip of a few short edges only moves about ``length``)
        gone = shift > VANISHED_SHARE * length
        if gone.any():
            return _with_parts_kept(mesh, gone, length, passes, chain_reach)
        moved = float(shift.max())
    if chain_reach > length:
        chained, merged = _collapse_once(out, length, chain_reach)
        if merged is not None:
            gap = _moved_surface(out, chained, merged)
            if gap <= chain_reach:
                out, moved = chained, max(moved, gap)
    return out, moved


def _with_parts_kept(mesh: CleanMesh, gone: np.ndarray, length: float, passes: int, chain_reach: float
                     ) -> tuple[CleanMesh, float]:
    """collapse_short_edges of the mesh's other parts, with the parts holding the ``gone`` vertices (n,)
    bool kept as they are: merged, they would leave no surface there to flatten or to cover."""
    from .slicing import mesh_components

    _, vertex_part, face_part = mesh_components(len(mesh.vertices), mesh.faces)
    kept = np.isin(face_part, np.unique(vertex_part[gone & (vertex_part >= 0)]))
    rest, moved = collapse_short_edges(_sub_mesh(mesh, ~kept), length, passes, chain_reach)
    parts = _sub_mesh(mesh, kept)
    return CleanMesh(np.vstack([rest.vertices, parts.vertices]),
                     np.vstack([rest.faces, parts.faces + len(rest.vertices)]), mesh.diagonal), moved


def _sub_mesh(mesh: CleanMesh, faces: np.ndarray) -> CleanMesh:
    """The mesh's faces where ``faces`` (t,) bool, with only the vertices they use."""
    used, f = np.unique(mesh.faces[faces], return_inverse=True)
    return CleanMesh(mesh.vertices[used], f.reshape(-1, 3), mesh.diagonal)


def _moved_surface(before: CleanMesh, after: CleanMesh, merged: np.ndarray) -> float:
    """How far the triangles at merged vertices (n,) bool of ``before`` moved, both ways: their points to
    ``after``'s surface, and the points of ``after``'s triangles at the merged points to ``before``'s."""
    from scipy.spatial import cKDTree

    from ..distance import TriangleSearch, lattice_points

    if len(after.faces) == 0:
        return np.inf
    old = before.faces[merged[before.faces].any(axis=1)]
    fresh = cKDTree(before.vertices).query(after.vertices)[0] > 0  # the clusters' means
    new = after.faces[fresh[after.faces].any(axis=1)]
    gap = float(TriangleSearch(after.vertices[after.faces]).distances(lattice_points(before.vertices, old)).max())
    if len(new):
        gap = max(gap, float(TriangleSearch(before.vertices[before.faces]).distances(
            lattice_points(after.vertices, new)).max()))
    return gap


def _collapse_once(mesh: CleanMesh, length: float, reach_limit: float) -> tuple[CleanMesh, np.ndarray | None]:
    """The mesh with its clusters of edges shorter than ``length`` merged where they reach at most
    ``reach_limit`` from their mean, and which vertices were merged (None where none was)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    v, f = mesh.vertices, mesh.faces
    if length <= 0 or len(f) == 0:
        return mesh, None
    edges, _, _ = edge_table(f)
    short = np.linalg.norm(v[edges[:, 1]] - v[edges[:, 0]], axis=1) < length
    if not short.any():
        return mesh, None
    i, j = edges[short, 0], edges[short, 1]
    n = len(v)
    _, label = connected_components(coo_matrix((np.ones(len(i)), (i, j)), shape=(n, n)), directed=False)
    size = np.bincount(label)
    sums = np.zeros((len(size), 3))
    np.add.at(sums, label, v)
    mean = sums / size[:, None]
    reach = np.zeros(len(size))
    np.maximum.at(reach, label, np.linalg.norm(v - mean[label], axis=1))
    merged = (size > 1) & (reach <= reach_limit)
    if not merged.any():
        return mesh, None
    target = np.where(merged[label], label + n, np.arange(n))  # merged clusters get new indices
    out = clean_mesh(np.vstack([v, mean]), target[f])
    return CleanMesh(out.vertices, out.faces, mesh.diagonal), merged[label]


def weld_points(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(first, inverse) of the points (n, 3) welded where they coincide to 1e-9 of their
    bounding-box diagonal: the index of each kept point, and for every point its kept one."""
    diag = float(np.linalg.norm(points.max(axis=0) - points.min(axis=0))) or 1.0
    return _unique_rows(np.round((points - points.min(axis=0)) / (1e-9 * diag)).astype(np.int64))


def _unique_rows(rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(first, inverse) of the distinct rows of an (n, 3) int array: the index of each distinct
    row's first occurrence, and for every row the number of its distinct row (a lexicographic
    sort, several times faster than np.unique(axis=0))."""
    order = np.lexsort((rows[:, 2], rows[:, 1], rows[:, 0]))
    sorted_rows = rows[order]
    starts = np.ones(len(rows), dtype=bool)
    starts[1:] = (sorted_rows[1:] != sorted_rows[:-1]).any(axis=1)
    group = np.cumsum(starts) - 1
    inverse = np.empty(len(rows), dtype=np.int64)
    inverse[order] = group
    return order[starts], inverse  # lexsort is stable: a group's first row comes first


def _stitch_cracks(v: np.ndarray, f: np.ndarray, gap: float) -> tuple[np.ndarray, np.ndarray]:
    """Boundary vertices within `gap` of each other merged in pairs at their mean position, where they
    lie on two sides of a crack (on different boundary loops, or at least 4 x gap apart along one: a
    finely sampled rim has its neighbours within the gap too, and stays as it is; never where a vertex
    would be left with no face) and each is the other's nearest such vertex."""
    from scipy.spatial import cKDTree

    single, loop_of, arc, loop_length, _, _ = _rim_loops(v, f)
    if len(single) < 2:
        return v, f
    rim = np.flatnonzero(loop_of >= 0)
    pairs = cKDTree(v[rim]).query_pairs(gap, output_type="ndarray")
    if len(pairs) == 0:
        return v, f
    i, j = rim[pairs[:, 0]], rim[pairs[:, 1]]
    along = np.abs(arc[i] - arc[j])
    along = np.minimum(along, loop_length[loop_of[i]] - along)
    crack = (loop_of[i] != loop_of[j]) | (along > 4 * gap)
    i, j = i[crack], j[crack]
    if len(i) == 0:
        return v, f
    # each vertex with its nearest partner only, where that one's nearest is it too: a finely sampled
    # crack pairs every vertex with several across, and those chains would merge a whole seam into
    # one point (a CAD export's triangle lost 3.4 mm from the pieces)
    a, b = np.concatenate([i, j]), np.concatenate([j, i])
    order = np.lexsort((np.linalg.norm(v[a] - v[b], axis=1), a))
    a, b = a[order], b[order]
    first = np.ones(len(a), dtype=bool)
    first[1:] = a[1:] != a[:-1]
    nearest = np.full(len(v), -1, dtype=np.int64)
    nearest[a[first]] = b[first]
    pair = (nearest[i] == j) & (nearest[j] == i)
    i, j = i[pair], j[pair]
    if len(i) == 0:
        return v, f
    # a merge that leaves a vertex with no face at all is no crack's: the two ends of an edge, and beyond
    # them what only their triangles held (a figure's finger of two triangles on a 0.34 mm edge, its tip
    # 1.6 mm away); those pairs stay apart
    label = np.arange(len(v))
    label[j] = i
    merged = label[f]
    dead = (merged[:, 0] == merged[:, 1]) | (merged[:, 1] == merged[:, 2]) | (merged[:, 0] == merged[:, 2])
    orphan = (np.bincount(f.ravel(), minlength=len(v)) > 0) & (np.bincount(f[~dead].ravel(), minlength=len(v)) == 0)
    if orphan.any():
        apart = np.zeros(len(v), dtype=bool)
        apart[f[dead & orphan[f].any(axis=1)].ravel()] = True
        keep = ~(apart[i] | apart[j])
        i, j = i[keep], j[keep]
        label = np.arange(len(v))
        label[j] = i
    # (i < j: j goes into i; the vertices j are left unused, and clean_mesh drops them)
    out = v.copy()
    out[i] = 0.5 * (v[i] + v[j])
    return out, label[f]


def _rim_loops(v: np.ndarray, f: np.ndarray) -> tuple[np.ndarray, ...]:
    """The boundary half-edges (their indices into the faces' corners) and, per vertex, its boundary loop (-1
    off the boundary) and arc length along it; each loop's length; each corner's edge from, to."""
    from .edges import boundary_half_edges
    from .slicing import chain_segments

    a, b, single = boundary_half_edges(f, len(v))
    loop_of = np.full(len(v), -1, dtype=np.int64)
    arc = np.zeros(len(v))
    loop_length = []
    for k, (nodes, closed) in enumerate(chain_segments(a[single], b[single], len(v))):
        steps = np.linalg.norm(np.diff(v[nodes], axis=0), axis=1)
        loop_of[nodes] = k
        arc[nodes] = np.concatenate([[0.0], np.cumsum(steps)])
        total = float(steps.sum()) + (float(np.linalg.norm(v[nodes[0]] - v[nodes[-1]])) if closed else np.inf)
        loop_length.append(total)
    return single, loop_of, arc, np.array(loop_length + [np.inf]), a, b


def _zip_t_junctions(v: np.ndarray, f: np.ndarray, gap: float) -> np.ndarray:
    """Faces with each boundary vertex that lies within ``gap`` of the middle of a boundary edge
    on the other side of a crack (another loop, or at least 4 x gap away along its own) put into
    that edge: its triangle is split in a fan through the vertices on it.

    Meshes made of patches meet along rims whose vertices do not match (a T-junction at every
    vertex of the finer side): welding vertices leaves those rims open, each running within a
    hair of the other, and pieces on the two sides would have outlines along each other without
    sharing a point. With the vertices put into the coarser side's edges, the rims are one seam.
    """
    from scipy.spatial import cKDTree

    for _ in range(3):  # (a vertex put into an edge can put its far side's vertices into another)
        single, loop_of, arc, loop_length, a, b = _rim_loops(v, f)
        if len(single) < 2:
            return f
        ea, eb, face = a[single], b[single], single // 3
        pa, pb = v[ea], v[eb]
        length = np.linalg.norm(pb - pa, axis=1)
        step = np.maximum(np.ceil(length / gap).astype(np.int64), 1)
        edge_of = np.repeat(np.arange(len(ea)), step + 1)
        t = np.concatenate([np.linspace(0.0, 1.0, s + 1) for s in step])
        samples = pa[edge_of] + t[:, None] * (pb - pa)[edge_of]
        rim = np.flatnonzero(loop_of >= 0)
        hits = cKDTree(samples).query_ball_point(v[rim], r=1.5 * gap)
        cut: dict[int, list[tuple[float, int]]] = {}
        for w, found in zip(rim, hits, strict=True):
            for e in set(edge_of[found].tolist()):
                x, y = ea[e], eb[e]
                if w in f[face[e]]:
                    continue  # (its own triangle's corner: a sliver along the rim, split into nothing)
                d = pb[e] - pa[e]
                s = float((v[w] - pa[e]) @ d) / max(float(d @ d), 1e-300)
                if not 0.0 < s < 1.0:
                    continue
                foot = pa[e] + s * d
                near = min(float(np.linalg.norm(v[w] - pa[e])), float(np.linalg.norm(v[w] - pb[e])))
                if np.linalg.norm(v[w] - foot) > gap or near <= 2 * np.linalg.norm(v[w] - foot):
                    continue  # (a vertex beside an end of the edge is that end's neighbour, not a T)
                if loop_of[w] == loop_of[x]:
                    along = min(abs(arc[w] - arc[x]), abs(arc[w] - arc[y]))
                    if min(along, loop_length[loop_of[w]] - along) <= 4 * gap:
                        continue
                cut.setdefault(int(e), []).append((s, int(w)))
        if not cut:
            return f
        keep = np.ones(len(f), dtype=bool)
        extra: list[tuple[int, int, int]] = []
        for e, on in cut.items():
            g = int(face[e])
            if not keep[g]:
                continue  # (a second rim edge of one triangle waits for the next round)
            keep[g] = False
            x, y = int(ea[e]), int(eb[e])
            z = int(next(c for c in f[g] if c != x and c != y))
            chain = [x] + [w for _, w in sorted(set(on))] + [y]
            extra.extend((p, q, z) for p, q in zip(chain[:-1], chain[1:], strict=True))
        f = np.vstack([f[keep], np.array(extra, dtype=np.int64)])
    return f


def edge_table(faces: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The edges of a triangle mesh and the triangles on each side.

    faces : (t, 3) int
    returns edges (e, 2) int (sorted vertex pairs), face_edges (t, 3) int (edge k of a face runs
    from corner k to corner k + 1), neighbours (t, 3) int: the face across each edge, -1 on the
    boundary, where three or more faces meet, or where the two faces run the edge the same way
    (their orientations disagree, so one cannot be laid beside the other unmirrored).
    """
    t = len(faces)
    a = faces.reshape(-1)
    b = np.roll(faces, -1, axis=1).reshape(-1)
    key = np.minimum(a, b) * (int(faces.max()) + 1) + np.maximum(a, b)
    edges_key, edge_of, counts = np.unique(key, return_inverse=True, return_counts=True)
    n = int(faces.max()) + 1
    edges = np.column_stack([edges_key // n, edges_key % n])
    face_edges = edge_of.reshape(t, 3)
    order = np.argsort(edge_of, kind="stable")
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    neighbours = np.full(3 * t, -1, dtype=np.int64)
    pair = np.flatnonzero(counts == 2)
    h0, h1 = order[starts[pair]], order[starts[pair] + 1]
    opposite = a[h0] != a[h1]  # a consistently oriented pair runs its edge in opposite directions
    h0, h1 = h0[opposite], h1[opposite]
    neighbours[h0] = h1 // 3
    neighbours[h1] = h0 // 3
    return edges, face_edges, neighbours.reshape(t, 3)
