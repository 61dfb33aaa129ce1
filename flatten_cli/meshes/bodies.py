"""How a mesh is divided into runs of stripes: along the slicing axis, every connected part of
the mesh is profiled by sections; wherever the number of sections changes (an end, a split into
two legs, a handle) a run ends, and every run between such events becomes one SectionSurface.

The ends of a run are one of:
- "pole":     the sections shrink to a point (a dome): the last stripe is a fan;
- "cap":      the sections end in a face across the axis (a sole, a base, a lid): everything
              beyond the run's last section; a planar piece of its own, cut exactly from that
              section, or, where the face is curved, stripes along another axis (caps.py);
- "junction": the sections split or merge (a crotch, a handle): the run stops a hair before;
              where one loop splits into two, the three runs meet at one level on the merged
              side and share its section vertex for vertex (join_junctions).
- "open":     the mesh has a boundary there.

A face across the axis at an extreme of a part is found from its facets (end_face_levels): it
faces along the axis and meets the part's walls at a rim, so a curved end face (a saddle, a
cupped base) ends its run where its rim begins, while a dome, which turns gradually, stays a
run of stripes to its pole.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from ..readers.base import MeshInput
from .directrices import SectionSurface, Track
from .slicing import MeshSlicer, Section, mesh_components

__all__ = ["AXES", "SEAMS", "Run", "axis_vector", "seam_vector", "mesh_runs", "end_face_levels", "join_junctions",
           "PROFILE_LEVELS"]

AXES = {"x": np.array([1.0, 0.0, 0.0]), "y": np.array([0.0, 1.0, 0.0]), "z": np.array([0.0, 0.0, 1.0])}
SEAMS = {f"{s}{a}": (1.0 if s == "+" else -1.0) * v for a, v in AXES.items() for s in "+-"}
PROFILE_LEVELS = 96  # sections per connected part when looking for splits and ends
TIP_FRACTION = 0.2  # a dome's tip becomes a planar cap this share of the tolerance below its top
POINTED_REACH = 4.0  # mesh edge lengths: how deep below a tip its sections tell a cone from a dome
POINTED_GROWTH = 0.75  # a tip is pointed where its sections widen at least this share as fast as a cone's
FACING_COS = np.cos(np.radians(45.0))  # a facet whose normal is within 45 degrees of the axis faces an end
WALL_SIN = np.sin(np.radians(30.0))  # a facet within 30 degrees of parallel to the axis is wall
RIM_SHARE = 0.9  # an end face meets walls along this share of its boundary at least (a rim, not a dome)


def axis_vector(vertices: np.ndarray, name: str, faces: np.ndarray | None = None) -> np.ndarray:
    """The slicing axis: a coordinate axis, or with "auto" the longest principal axis of the
    surface (area-weighted, so dense and sparse regions of a mesh count alike; sign chosen so
    that its largest component is positive). Within 0.5 degrees of a coordinate axis it is
    that axis: sections stay axis-aligned for meshes that are only a hair off."""
    if name in AXES:
        return AXES[name]
    if faces is not None and len(faces):
        a, b, c = vertices[faces[:, 0]], vertices[faces[:, 1]], vertices[faces[:, 2]]
        w = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)
        centre = (w[:, None] * (a + b + c) / 3).sum(axis=0) / max(w.sum(), 1e-300)
        # second moment of each triangle about the centre (exact for linear triangles)
        a, b, c = a - centre, b - centre, c - centre
        s = a + b + c
        m = (np.einsum("t,ti,tj->ij", w, s, s) + np.einsum("t,ti,tj->ij", w, a, a)
             + np.einsum("t,ti,tj->ij", w, b, b) + np.einsum("t,ti,tj->ij", w, c, c)) / 12.0
        vals, vecs = np.linalg.eigh(m)
        axis = vecs[:, int(np.argmax(vals))]
    else:
        centred = vertices - vertices.mean(axis=0)
        step = max(1, len(centred) // 200_000)
        _, _, vt = np.linalg.svd(centred[::step], full_matrices=False)
        axis = vt[0]
    axis = axis if axis[np.argmax(np.abs(axis))] > 0 else -axis
    k = int(np.argmax(np.abs(axis)))
    if abs(axis[k]) > np.cos(np.radians(0.5)):
        return AXES["xyz"[k]]
    return axis / np.linalg.norm(axis)


def seam_vector(name: str) -> np.ndarray:
    return SEAMS[name]


@dataclass
class Run:
    """One run of stripes: its sections, and what happens at both ends."""

    name: str
    surface: SectionSurface
    component: int
    ends: tuple[str, str]  # lower, upper: pole | cap | junction | open
    loops: int  # sections of the part at the run's levels (1 unless it split)
    extra: dict = field(default_factory=dict)


def _count(slicer: MeshSlicer, level: float, comp: int) -> list[Section]:
    return [s for s in slicer.sections(level) if s.component == comp and len(s.points) >= 2]


def _event(slicer: MeshSlicer, comp: int, a: float, b: float, n_a: int, iterations: int = 40) -> float:
    """The level between a and b where the part's number of sections changes from n_a."""
    for _ in range(iterations):
        m = 0.5 * (a + b)
        if len(_count(slicer, m, comp)) == n_a:
            a = m
        else:
            b = m
        if abs(b - a) <= 1e-12 * max(abs(a), abs(b), 1.0):  # a > b for an event below the run
            break
    return 0.5 * (a + b)


def _overlap(sec: Section, others: list[Section], e1: np.ndarray, e2: np.ndarray) -> bool:
    """Whether another section's in-plane box overlaps this one's (they belong to one branch)."""
    def box(s: Section) -> np.ndarray:
        xy = np.column_stack([s.points @ e1, s.points @ e2])
        return np.array([xy.min(axis=0), xy.max(axis=0)])
    b = box(sec)
    for o in others:
        ob = box(o)
        if np.all(ob[0] <= b[1]) and np.all(b[0] <= ob[1]):
            return True
    return False


def _nearest(secs: list[Section], want: np.ndarray) -> Section | None:
    return min(secs, key=lambda s: float(np.linalg.norm(s.points.mean(axis=0) - want))) if secs else None


def _pointed(slicer: MeshSlicer, comp: int, event: float, sign: float, depth: float, deeper: float,
             ring: Section) -> bool:
    """Whether the tip at the event is a cone's point, not a dome: its section's width grows in
    proportion to the depth below the tip (a dome's only with its square root), measured at the
    given section (depth) and deeper, a few mesh edges down, where the facets no longer decide."""
    below = _nearest(_count(slicer, event + sign * deeper, comp), ring.points.mean(axis=0))
    if below is None or not below.closed:
        return False

    def width(section: Section) -> float:
        return float(np.linalg.norm(section.points - section.points.mean(axis=0), axis=1).max())

    return width(below) >= POINTED_GROWTH * (deeper / depth) * width(ring)


def _end(slicer: MeshSlicer, comp: int, track: Track, event: float, sign: float, span: float,
         outer_level: float, h_range: tuple[float, float], basis: tuple[np.ndarray, np.ndarray],
         inner_length: float, spacing: float, flat: float, tolerance: float, rim_levels: np.ndarray
         ) -> tuple[str, float, np.ndarray | None]:
    """What one end of a run is: (kind, the run's level there, the pole point or None).
    rim_levels : (r,) the levels of the part's boundary vertices (an open mesh's rims)"""
    near = event + sign * 1e-6 * span
    sec = _nearest(_count(slicer, near, comp), track.expected_centroid(near))
    lo, hi = h_range
    beyond = _count(slicer, outer_level, comp) if lo < outer_level < hi else []
    if sec is not None and _overlap(sec, beyond, *basis):
        return "junction", event + sign * max(1e-3 * tolerance, 1e-9 * span), None
    if sec is not None and not sec.closed:
        return "open", event, None
    if sec is None or sec.length < max(0.05 * inner_length, 2 * spacing):
        # a dome: the mesh beyond a section this close to the tip lies within 0.2 tolerance of the
        # section's plane, so a planar cap there replaces a fan of near-flat slivers; a pointed
        # tip (a cone's apex) ends in a fan to its point, a cone itself
        depth = TIP_FRACTION * tolerance
        cut = event + sign * depth
        ring = _nearest(_count(slicer, cut, comp), track.expected_centroid(cut))  # of this run, beside others
        if ring is not None and ring.closed and len(ring.points) >= 3:
            length = float(np.ptp(track.levels))
            deeper = depth + min(POINTED_REACH * spacing, 0.25 * length)
            if not _pointed(slicer, comp, event, sign, depth, deeper, ring):
                return "cap", cut, None
        tip_at = event + sign * 1e-9 * span
        tip = _nearest(_count(slicer, tip_at, comp), track.expected_centroid(tip_at))
        point = tip.points.mean(axis=0) if tip is not None else (
            sec.points.mean(axis=0) if sec is not None else track.expected_centroid(event))
        return "pole", event, point
    # a loop that ends on the mesh's own boundary (an open tube's rim): nothing to close
    if np.any(np.abs(rim_levels - event) <= flat):
        return "open", event, None
    # a large loop that ends abruptly: a flat face across the axis
    if _count(slicer, event + sign * flat, comp):
        return "cap", event + sign * flat, None
    return "pole", event, sec.points.mean(axis=0)


def _edge_pairs(faces: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The faces on both sides of every interior edge, and the faces owning a boundary edge.

    faces : (t, 3) int ; returns (f1 (e,), f2 (e,), edge ends (e, 2) int, boundary owners (b,))
    """
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    owner = np.tile(np.arange(len(faces)), 3)
    key = np.sort(e, axis=1)
    order = np.lexsort((key[:, 1], key[:, 0]))
    ks = key[order]
    equal = np.all(ks[1:] == ks[:-1], axis=1)
    same = np.flatnonzero(equal)
    lone = ~np.concatenate([[False], equal]) & ~np.concatenate([equal, [False]])
    return owner[order[same]], owner[order[same + 1]], ks[same], owner[order[lone]]


def _boundary(faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The edges with one face: their vertex ids (b, 2) and that face (b,)."""
    e = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1).astype(np.int64)
    code = e[:, 0] * (int(faces.max(initial=0)) + 1) + e[:, 1]  # one number per edge: a 1-D sort
    order = np.argsort(code, kind="stable")
    sorted_code = code[order]
    repeated = np.zeros(len(code), dtype=bool)
    same = sorted_code[1:] == sorted_code[:-1]
    repeated[1:] |= same
    repeated[:-1] |= same
    lone = order[~repeated]
    return e[lone], np.tile(np.arange(len(faces)), 3)[lone]


def end_face_levels(vertices: np.ndarray, faces: np.ndarray, axis: np.ndarray, inset: float
                    ) -> tuple[float | None, float | None]:
    """The levels where the runs of one closed part end in a face across the axis, at its lower
    and upper extreme (None where there is none).

    vertices : (n, 3) float ; faces : (t, 3) int, the part's ; axis : (3,) unit vector
    inset    : how far inside the face's innermost point the run ends (a hair of wall, so that the
               run's last section is a clean loop of the wall)
    An end face is the edge-connected set of facets facing along the axis (normals within 45
    degrees, either winding) that holds the part's extreme vertex, and it is bounded by a rim:
    across RIM_SHARE of its boundary length at least, the neighbour is a wall facet. Flat or
    curved, everything beyond the returned level is that face and the wall up to its rim.
    """
    a, b, c = vertices[faces[:, 0]], vertices[faces[:, 1]], vertices[faces[:, 2]]
    normal = np.cross(b - a, c - a)
    size = np.linalg.norm(normal, axis=1)
    degenerate = size <= 1e-12 * max(float(size.max()), 1e-300)
    along = np.abs(normal @ axis) / np.where(degenerate, 1.0, size)
    facing = (along >= FACING_COS) | degenerate  # a sliver does not break a face in two
    wall = (along <= WALL_SIN) & ~degenerate
    f1, f2, ends, open_owner = _edge_pairs(faces)
    join = facing[f1] & facing[f2]
    graph = coo_matrix((np.ones(int(join.sum()), dtype=np.int8), (f1[join], f2[join])), shape=(len(faces),) * 2)
    _, label = connected_components(graph, directed=False)
    length = np.linalg.norm(vertices[ends[:, 1]] - vertices[ends[:, 0]], axis=1)
    h = vertices @ axis
    levels: list[float | None] = []
    for sign in (-1.0, 1.0):  # lower end (outward -axis), upper end
        out = sign * h
        corners = out[faces]
        tip = faces.ravel()[int(np.argmax(corners))]
        at_tip = np.flatnonzero((faces == tip).any(axis=1) & facing & ~degenerate)
        if len(at_tip) == 0:
            levels.append(None)
            continue
        face = np.isin(label, label[at_tip])
        rim = face[f1] != face[f2]
        outer = np.where(face[f1], f2, f1)
        rim_length = float(length[rim].sum())
        if face[open_owner].any() or rim_length <= 0 or \
                float(length[rim & wall[outer]].sum()) < RIM_SHARE * rim_length:
            levels.append(None)
            continue
        levels.append(sign * (float(corners[face].min()) - inset))
    lo, hi = levels
    if lo is not None and hi is not None and not lo < hi:
        return None, None
    return lo, hi


def facet_gap(vertices: np.ndarray, faces: np.ndarray, axis: np.ndarray | None) -> float:
    """How far the mesh's facets can stand out of its sections sampled between them: where two
    faces meet at an angle theta across an edge that runs across the sections, the sections
    between that edge and the next breathe in by about the sagitta theta * H / 8, H the faces'
    height across the edge. Edges along the axis lie in every section (no breathing), sharp
    creases (theta > 60 degrees) are features, not facets."""
    a, b, c = vertices[faces[:, 0]], vertices[faces[:, 1]], vertices[faces[:, 2]]
    n = np.cross(b - a, c - a)
    area2 = np.linalg.norm(n, axis=1)
    n /= np.maximum(area2[:, None], 1e-300)
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    owner = np.tile(np.arange(len(faces)), 3)
    key = np.sort(e, axis=1)
    order = np.lexsort((key[:, 1], key[:, 0]))
    ks = key[order]
    same = np.flatnonzero(np.all(ks[1:] == ks[:-1], axis=1))
    if len(same) == 0:
        return 0.0
    f1, f2 = owner[order[same]], owner[order[same + 1]]
    theta = np.arccos(np.clip(np.einsum("ij,ij->i", n[f1], n[f2]), -1.0, 1.0))
    vec = vertices[ks[same, 1]] - vertices[ks[same, 0]]
    length = np.maximum(np.linalg.norm(vec, axis=1), 1e-300)
    # without an axis (the level sets of a field) every edge is taken to run across them
    across = np.sqrt(np.clip(1.0 - (vec @ axis / length) ** 2, 0.0, 1.0)) if axis is not None else 1.0
    height = 0.5 * (area2[f1] + area2[f2]) / length
    smooth = theta < np.radians(60)
    return float((theta * height * across)[smooth].max() / 8) if smooth.any() else 0.0


def mesh_runs(mesh: MeshInput, axis: np.ndarray, seam: np.ndarray, tolerance: float) -> tuple[list[Run], dict]:
    """Every run of stripes of the mesh along the axis, and a summary of the division."""
    from .directrices import plane_basis

    v, f = mesh.vertices, mesh.faces
    n_comp, _, face_comp = mesh_components(len(v), f)
    slicer = MeshSlicer(v, f, axis, face_comp)
    e1, e2 = plane_basis(slicer.axis, seam)
    edges = np.linalg.norm(v[f[:, 1]] - v[f[:, 0]], axis=1)
    spacing = max(float(np.median(edges)), 1e-9 * float(np.linalg.norm(np.ptp(v, axis=0))))
    gap = facet_gap(v, f, slicer.axis)
    runs: list[Run] = []
    dropped: list[str] = []
    flat = 0.02 * tolerance  # a planar cap is cut this far inside its face
    rim, rim_face = _boundary(f)  # the mesh's boundary edges: an open mesh's rims
    rim_comp = face_comp[rim_face]
    for comp in range(n_comp):
        fc = face_comp == comp
        rim_levels = slicer.h[np.unique(rim[rim_comp == comp])]
        h_lo, h_hi = float(slicer.lo[fc].min()), float(slicer.hi[fc].max())
        span = h_hi - h_lo
        if span <= 1e-9 * max(abs(h_lo), abs(h_hi), 1.0):
            dropped.append(f"part {comp + 1}: flat across the axis (use another --axis)")
            continue
        # the runs reaching an end face end at its rim: the face beyond is a cap (caps.py)
        face_levels = [lvl if lvl is not None and len(loops := _count(slicer, lvl, comp)) == 1
                       and loops[0].closed else None
                       for lvl in end_face_levels(v, f[fc], slicer.axis, flat)]
        p_lo = face_levels[0] if face_levels[0] is not None else h_lo
        p_hi = face_levels[1] if face_levels[1] is not None else h_hi
        levels = p_lo + (p_hi - p_lo) * (np.arange(PROFILE_LEVELS) + 0.5) / PROFILE_LEVELS
        profile = [_count(slicer, float(x), comp) for x in levels]
        counts = np.array([len(p) for p in profile])
        k = 0
        while k < len(levels):
            if counts[k] == 0:
                k += 1
                continue
            k1 = k
            while k1 + 1 < len(levels) and counts[k1 + 1] == counts[k]:
                k1 += 1
            n = int(counts[k])
            lo_event = _event(slicer, comp, float(levels[k]), float(levels[k - 1]), n) if k > 0 else p_lo
            hi_event = _event(slicer, comp, float(levels[k1]), float(levels[k1 + 1]), n) \
                if k1 + 1 < len(levels) else p_hi
            # follow each of the n sections through the interval by nearest centroid
            tracks = [[profile[k][j].points.mean(axis=0)] for j in range(n)]
            closed = [profile[k][j].closed for j in range(n)]
            for kk in range(k + 1, k1 + 1):
                cents = [s.points.mean(axis=0) for s in profile[kk]]
                taken: set[int] = set()
                for tr in tracks:
                    d = np.array([np.linalg.norm(c - tr[-1]) if i not in taken else np.inf
                                  for i, c in enumerate(cents)])
                    i = int(np.argmin(d))
                    taken.add(i)
                    tr.append(cents[i])
            for j in range(n):
                path = np.array(tracks[j])
                lv = levels[k : k1 + 1]
                ends = []
                bounds = []
                points: list[np.ndarray | None] = []
                for side, event, outer_level in ((0, lo_event, lo_event - 1e-6 * span),
                                                 (1, hi_event, hi_event + 1e-6 * span)):
                    sign = 1.0 if side == 0 else -1.0
                    at_face = face_levels[side] if (k == 0 if side == 0 else k1 + 1 == len(levels)) else None
                    if at_face is not None:
                        kind, bound, tip = "cap", at_face, None
                    else:
                        kind, bound, tip = _end(slicer, comp, Track(comp, lv, path, lv[0], lv[-1], closed[j]),
                                                event, sign, span, outer_level, (h_lo, h_hi), (e1, e2),
                                                float(profile[k if side == 0 else k1][0].length), spacing,
                                                flat, tolerance, rim_levels)
                    ends.append(kind)
                    bounds.append(bound)
                    points.append(tip)
                track = Track(comp, lv, path, bounds[0], bounds[1], closed[j], points[0], points[1])
                if not bounds[1] > bounds[0]:
                    dropped.append(f"part {comp + 1}: a run too short to cut ({bounds[0]:.6g}..{bounds[1]:.6g})")
                    continue
                surface = SectionSurface(slicer, track, seam, spacing, gap=gap)
                runs.append(Run(f"B{len(runs) + 1}", surface, comp, (ends[0], ends[1]), n,
                                extra={"events": (lo_event, hi_event)}))
            k = k1 + 1
    from .caps import SEAM_REACH

    junctions = join_junctions(runs, SEAM_REACH * tolerance)
    dropped += _unjoined(runs, junctions)
    summary = {
        "axis": [float(x) for x in slicer.axis],
        "parts": n_comp,
        "facet_gap": gap,
        "runs": [{"id": r.name, "part": r.component + 1, "levels": list(r.surface.v_range),
                  "ends": list(r.ends), "sections_at_level": r.loops, "closed": r.surface.closed_u}
                 for r in runs],
        "junctions": junctions,
        "not_covered": dropped,
    }
    return runs, summary


def _unjoined(runs: list[Run], joined: list[dict]) -> list[str]:
    """What the report says of every junction not sewn at one level: the runs meeting there stop
    a hair apart (their events found from either side, within a thousandth of the part's size),
    and the slab between their ends is not covered."""
    sewn = [j["event"] for j in joined]
    ends: dict[int, list[tuple[float, float, int]]] = {}  # part: (event, the run's level there, side)
    for run in runs:
        for side in (0, 1):
            if run.ends[side] == "junction" and "events" in run.extra:
                event = float(run.extra["events"][side])
                if not any(abs(event - e) <= 1e-9 * max(abs(e), run.surface.size, 1.0) for e in sewn):
                    ends.setdefault(run.component, []).append((event, run.surface.v_range[side], side))
    notes = []
    for comp, found in sorted(ends.items()):
        found.sort()
        size = max(max(r.surface.size for r in runs if r.component == comp), 1e-300)
        groups = [[found[0]]]
        for item in found[1:]:
            if item[0] - groups[-1][-1][0] <= 1e-3 * size:
                groups[-1].append(item)
            else:
                groups.append([item])
        for group in groups:
            levels = [level for _, level, _ in group]
            below = sum(1 for *_, side in group if side == 1)
            notes.append(f"part {comp + 1}: levels {min(levels):.6g}..{max(levels):.6g}, where {below} section(s) "
                         f"become {len(group) - below}: not covered (only one loop splitting in two is sewn "
                         "at one level)")
    return notes


def _split_at_neck(loop: np.ndarray, lobes: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray, int] | None:
    """Where a loop is two lobes merged by a neck: the loop's points (k, 3) without the repeated
    one, with a neck point inserted where it passes from nearer one lobe to nearer the other
    (equally far from both), the two neck indices (2,) int cutting it into the arcs nearest either
    lobe, and which lobe (0/1) the arc from neck[0] forward to neck[1] is nearest; None unless the
    points nearest each lobe form one arc.

    loop : (k + 1, 3) a closed section, first point repeated ; lobes : two closed sections (m, 3)
    """
    from .directrices import closest_on_loop

    points = loop[:-1]
    excess = closest_on_loop(points, lobes[0][:-1])[0] - closest_on_loop(points, lobes[1][:-1])[0]
    change = np.flatnonzero((excess > 0) != np.roll(excess > 0, -1))  # edges (i, i + 1) across the neck
    if len(change) != 2:
        return None
    after = (change + 1) % len(points)
    # not at a vertex: no edge of zero length beside the neck
    t = np.clip(excess[change] / (excess[change] - excess[after]), 0.02, 0.98)
    neck_points = points[change] + t[:, None] * (points[after] - points[change])
    points = np.insert(points, change + 1, neck_points, axis=0)
    neck = change + 1 + np.arange(2)
    return points, neck, int(excess[change[0] + 1 if change[0] + 1 < len(excess) else 0] > 0)


JUNCTION_SHARE = 0.999  # of the reach: where a neck's chord and loop get a point beside a junction


def _marked(points: np.ndarray, neck: np.ndarray, reach: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The loop's points (k, 3) and neck indices (2,) with marks along the loop beside both neck
    points, and the chord's inner points (c, 3) from neck[0] to neck[1].

    A seam check by proximity counts, beside a neck point, whatever of the other seams there lies
    within `reach`. A chord longer than twice the reach gets a point just inside it from either
    end (JUNCTION_SHARE), and so does the loop; a shorter chord counts
    whole, so the loop's marks lie half its length from either neck point. Beyond each mark the
    loop's next vertex is put far enough that its edge from the mark does not count.
    """
    a, b = points[neck[0]], points[neck[1]]
    chord_length = float(np.linalg.norm(b - a))
    long_chord = chord_length >= 2.1 * reach
    near = JUNCTION_SHARE * reach if long_chord else 0.5 * chord_length
    far = 3.0 * reach - near  # the middle of the edge from `near` to `far` lies well beyond the reach
    ring = np.vstack([points, points[:1]])
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(ring, axis=0), axis=1))])
    total = float(arc[-1])
    along = (arc[:-1][None, :] - arc[neck][:, None] + 0.5 * total) % total - 0.5 * total  # (2, k) from each neck
    keep = ~((np.abs(along) > near) & (np.abs(along) < far)).any(axis=0)
    where = np.mod((arc[neck][:, None] + np.array([-far, -near, near, far])).ravel(), total)
    kept_arc = arc[:-1][keep]
    where = np.unique(where[np.abs(where[:, None] - kept_arc[None, :]).min(axis=1) > 1e-6 * total])
    marks = np.column_stack([np.interp(where, arc, ring[:, j]) for j in range(3)])
    neck = np.cumsum(keep)[neck] - 1 + np.searchsorted(where, arc[neck])  # past the marks before it
    points = np.insert(points[keep], np.searchsorted(kept_arc, where, side="right"), marks, axis=0)
    share = near / max(chord_length, 1e-300)
    chord = a + np.array([share, 1.0 - share])[:, None] * (b - a) if long_chord else np.zeros((0, 3))
    return points, neck, chord


def _with_points(loop: np.ndarray, points: np.ndarray) -> np.ndarray:
    """The closed loop (k + 1, 3) with those of the points (p, 3) that lie on one of its segments,
    but not at a vertex, inserted there in order."""
    from .directrices import closest_on_loop

    ring = loop[:-1]
    gap, segment, t = closest_on_loop(points, ring)
    size = max(float(np.ptp(ring, axis=0).max()), 1e-300)
    at_vertex = np.linalg.norm(ring[:, None, :] - points[None, :, :], axis=2).min(axis=0) <= 1e-12 * size
    fresh = (gap <= 1e-9 * size) & ~at_vertex
    order = np.lexsort((t[fresh], segment[fresh]))
    ring = np.insert(ring, segment[fresh][order] + 1, points[fresh][order], axis=0)
    return np.vstack([ring, ring[:1]])


def join_junctions(runs: list[Run], reach: float) -> list[dict]:
    """Where one loop splits into two (a leg, a ring sliced across), let the three runs meet at
    one level: the merged run's first section there (the mesh's own, exact on its facets) is cut
    at its neck into the two arcs nearest either lobe, each closed by the chord across the neck;
    both split runs end on their arc and chord, exactly these vertices (SectionSurface.end_at).
    So each seam has the same polyline on both sides; the chord, shared by the split runs, spans
    the neck (its height, a hair from the saddle, stays far within tolerance). The three seams
    meet at both neck points; each gets a vertex just inside `reach` of them (_marked), so a seam
    check by proximity counts the same length there on every side. The seams of the three runs
    are turned away from the neck (along the line between the lobes). Other events (three
    loops at once, a loop beside the split) keep runs ending a hair apart.

    returns one entry per joined junction for the report's division (levels, runs, the chord)
    """
    from .directrices import align_loop

    joined = []
    reseamed: set[str] = set()  # a run's seam is set at its first junction
    ends = [(run, side, float(run.extra["events"][side])) for run in runs for side in (0, 1)
            if run.ends[side] == "junction" and "events" in run.extra]
    for merged, m_side, event in ends:
        near = [(r, side) for r, side, e in ends if r.component == merged.component
                and abs(e - event) <= 1e-9 * max(abs(event), merged.surface.size, 1.0)]
        split = [(r, side) for r, side in near if side != m_side]
        if len(split) != 2 or len(near) != 3 or merged.loops != 1 or not merged.surface.closed_u \
                or not all(r.surface.closed_u for r, _ in split):
            continue
        level = merged.surface.v_range[m_side]
        lobes = [r.surface.curve(r.surface.v_range[side]) for r, side in split]
        # seams away from the neck: there a seam's ends would count as seam with the other pieces
        apart = lobes[0][:-1].mean(axis=0) - lobes[1][:-1].mean(axis=0)
        for (run, _), away in zip(split, (apart, -apart), strict=True):
            if run.name not in reseamed:
                run.surface.seam_towards(away)
        if merged.name not in reseamed:
            merged.surface.seam_towards(apart if np.dot(apart, merged.surface.e1) >= 0 else -apart)
        reseamed |= {merged.name, *(r.name for r, _ in split)}
        lobes = [r.surface.curve(r.surface.v_range[side]) for r, side in split]
        section = merged.surface.curve(level)
        cut = _split_at_neck(section, lobes)
        if cut is None:
            continue
        points, neck, first_lobe = cut
        loop = np.vstack([points, points[:1]])
        points, neck, chord = _marked(points, neck, reach)
        loop = np.vstack([points, points[:1]])
        k = len(points)
        forward = points[(neck[0] + np.arange((neck[1] - neck[0]) % k + 1)) % k]
        backward = points[(neck[1] + np.arange((neck[0] - neck[1]) % k + 1)) % k]
        # each arc closed by the chord, back from its last neck point to its first
        closed_arcs = [np.vstack([forward, chord[::-1]]), np.vstack([backward, chord])]
        arcs = closed_arcs if first_lobe == 0 else closed_arcs[::-1]
        surfaces = [r.surface for r, _ in split]
        loops = [align_loop(arc, True, s.axis, s.e1, s.e2) for s, arc in zip(surfaces, arcs, strict=True)]
        # each split loop starts where its seam leaves it, on a segment of the others: a vertex there too
        starts = np.vstack([own[:1] for own in loops])
        loop, loops = _with_points(loop, starts), [_with_points(own, starts) for own in loops]
        merged.surface.end_at(m_side, level, loop)
        for (run, side), own in zip(split, loops, strict=True):
            run.surface.end_at(side, level, own)
        joined.append({"level": level, "event": event, "merged": merged.name,
                       "split": [r.name for r, _ in split],
                       "neck": float(np.linalg.norm(points[neck[1]] - points[neck[0]]))})
    return joined
