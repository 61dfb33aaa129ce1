"""Inputs that are more than one grid: meshes (runs of sections and caps), scanned cross-sections
(one smoothed band and its end caps) and STEP files (one grid per face). Each part is
flattened on its own with the core stripe machinery; the pieces of all parts form one pattern,
each piece named by its part (B1-S03: run B1, stripe 3; B1-C1: a cap of run B1; F4-S01: face 4).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import InputError
from ..model import FlatPiece, PieceStats
from ..options import Direction, Division, Options
from ..stripes import Stripe, widen_remainder
from ..surface import GridSurface
from .caps import SEAM_REACH
from .directrices import SectionSurface
from .regions import CapPiece, Part, PartsResult
from .seams import CHECKED_SEAM_SHARE

__all__ = ["FIELD_COARSE_SHARE", "FIELD_CREASES", "FIELD_FACES", "crease_length", "fewer_faces", "flatten_parts"]


def _cap_flat_piece(name: str, cap: CapPiece, tolerance: float, offset: int) -> FlatPiece:
    tri = cap.triangles
    p3 = cap.points[tri]
    area3 = float(0.5 * np.linalg.norm(np.cross(p3[:, 1] - p3[:, 0], p3[:, 2] - p3[:, 0]), axis=1).sum())
    f2 = cap.flat[tri]
    e1, e2 = f2[:, 1] - f2[:, 0], f2[:, 2] - f2[:, 0]
    area2 = float(np.abs(0.5 * (e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])).sum())
    l3 = np.concatenate([np.linalg.norm(p3[:, i] - p3[:, j], axis=1) for i, j in ((0, 1), (1, 2), (2, 0))])
    l2 = np.concatenate([np.linalg.norm(f2[:, i] - f2[:, j], axis=1) for i, j in ((0, 1), (1, 2), (2, 0))])
    live = l3 > 0
    strain = float(np.max(np.abs(l2[live] - l3[live]) / l3[live])) if live.any() else 0.0
    stats = PieceStats(v_range=(cap.level, cap.level), max_deviation=cap.max_deviation,
                       mean_deviation=cap.mean_deviation, area_3d=area3, area_flat=area2,
                       max_edge_strain=strain, developability=0.0, diagonal_strain=0.0,
                       within_tolerance=cap.max_deviation <= tolerance, rulings=0)
    return FlatPiece(name, offset + np.arange(len(cap.points)), cap.flat.copy(), tri.copy(),
                     cap.outline.copy(), np.zeros((0, 2), dtype=np.int64), stats)


def _sew_band(pieces: list[FlatPiece], band: range, rim: tuple[np.ndarray, np.ndarray, np.ndarray],
              corners: np.ndarray, ids: np.ndarray) -> None:
    """Insert the cap's section ends that lie on the rim between its vertices into the band's
    pieces (in place), so the seam has the same vertices on both sides.
    corners (p, 3), ids (p,): the cap's vertices and their global ids"""
    from .caps import on_rim, split_rim_edges

    points, rim_ids, _ = rim
    on, position, vertex = on_rim(corners, points)
    between = on & (vertex < 0)
    ids, first = np.unique(ids[between], return_index=True)
    position = position[between][first]
    segment = np.floor(position).astype(np.int64)
    for k in band:
        pieces[k] = split_rim_edges(pieces[k], rim_ids, segment, position - segment, ids)


def _rim(part: Part, flattened: dict[int, tuple[list[Stripe], np.ndarray, int, range]]
         ) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """For a curved cap: the band's last directrix it is sewn to, (k, 3) without the loop's
    repeated point, the global vertex ids (k,) of those points, and the band's axis."""
    if part.rim_of is None or id(part.rim_of[0]) not in flattened:
        return None
    band, end = part.rim_of
    stripes, pts, offset, _ = flattened[id(band)]
    if not stripes:
        return None
    d = stripes[0].lower if end == "lo" else stripes[-1].upper
    if d.is_point or not d.closed:
        return None
    from scipy.spatial import cKDTree

    rim = d.points[:-1]
    gap, at = cKDTree(pts).query(rim)
    if gap.max() > 0:  # pragma: no cover - assemble_pieces writes every directrix point as it is
        return None
    return rim, offset + at, band.surface.axis


def flatten_parts(data: Any, options: Options) -> PartsResult:
    """The pieces of a mesh, sections or STEP input, as one set.

    A mesh is divided by sections along its axis or by level sets of a harmonic field, whichever
    serves it with fewer pieces (a smooth body covered within tolerance both ways), else into
    pieces of its simplified facets (meshes/), which serve any mesh.
    """
    from ..errors import BudgetError, OptionsError
    from ..options import Division

    if options.max_strain > 0:
        return _elastic_parts(data, options)
    if data.kind == "step" and options.division in (Division.auto, Division.facets):
        return _step_faces_or_facets(data, options)
    if data.kind != "mesh" or options.division == Division.sections:
        return _stripe_parts(data, options)
    if options.division == Division.field:
        from .clean import clean_mesh

        mesh = clean_mesh(data.vertices, data.faces)
        result = _field_parts(dataclasses.replace(data, vertices=mesh.vertices, faces=mesh.faces), options)
        if result is None:
            raise InputError(data.path, "--division field: a part of the mesh is no sphere, disk or sleeve, nor "
                                        "cut into them at its branches (a handle, more rims, or a pinched edge)")
        return result
    from .divide import divide_into_facets

    division = divide_into_facets(data.vertices, data.faces, options, data.path)
    why = "--division facets"
    if options.division == Division.auto:
        # stripes are the better pattern where they serve; any failure of theirs falls back to the facets,
        # which serve every mesh, and the report says why
        cleaned = dataclasses.replace(data, vertices=division.reference.vertices, faces=division.reference.faces)
        found: list[PartsResult] = []
        reasons = []
        for name, attempt in (("sections", _sections_candidate), ("field", _field_candidate)):
            try:
                result, reason = attempt(cleaned, division, options)
            except _Uncovered:
                result, reason = None, f"{name}: left part of the mesh uncovered"
            except (BudgetError, OptionsError) as exc:  # too many stripes, or a ruling search too large
                result, reason = None, f"{name}: {exc}"
            except Exception as exc:  # noqa: BLE001 - a failure of the special case must not fail the input
                result, reason = None, f"{name} failed ({type(exc).__name__}: {exc})"
            if result is not None:
                found.append(result)
            elif reason:
                reasons.append(reason)
        if found:
            return _described_as(min(found, key=lambda r: len(r.pieces)), data)
        why = "; ".join(reasons) or why
    return _facet_parts(data, options, division, why)


def _described_as(result: PartsResult, data: Any, method: str | None = None, **surface: Any) -> PartsResult:
    """The result, its report's surface block describing the input as read (the field divides a
    coarser copy of a big mesh, the sections a cleaned one, the facets a STEP part's triangulation),
    with more of that block and the division's method where given."""
    inner = result.patch

    def patch(report: dict[str, Any]) -> None:
        inner(report)
        report["surface"].update(data_summary(data), **surface)
        if method is not None:
            report["surface"]["division"]["method"] = method

    result.patch = patch
    return result


def _step_faces_or_facets(data: Any, options: Options) -> PartsResult:
    """A STEP part's faces flattened one by one (planes, cylinders and cones one exact piece each),
    where those pieces hold what the pattern is held to: simple outlines, seams of one length on
    both sides, nothing of the part farther than the tolerance from them. Real exports carry faces
    narrower than any tolerance (a fillet of 0.01 mm, a face of no width left by the modeller):
    their pieces fold or count one seam twice. Then, and with --division facets, the part's own
    triangulation is divided as a mesh is, by facets between its creases."""
    from ..options import Division

    mesh = step_triangulation(data)
    if options.division == Division.facets:
        why = "--division facets"
    else:
        result = _stripe_parts(data, options)
        problem = _step_problem(result, mesh, options.tolerance)
        if problem is None:
            return result
        why = f"the faces one by one: {problem}"
    return _described_as(_facet_parts(mesh, options, why=why), data, method="facets of the part's triangulation",
                         triangles=len(mesh.faces))


def step_triangulation(data: Any) -> Any:
    """The STEP part's faces' triangulations (BRepMesh shares the nodes along each edge) as one mesh."""
    from ..readers.base import validate_mesh

    offsets = np.cumsum([0] + [len(f.mesh_vertices) for f in data.faces])
    vertices = np.vstack([f.mesh_vertices for f in data.faces])
    faces = np.vstack([f.mesh_triangles + o for f, o in zip(data.faces, offsets[:-1], strict=True)])
    return validate_mesh(data.path, vertices, faces, data.units)


def _step_problem(result: PartsResult, mesh: Any, tolerance: float) -> str | None:
    """What the faces' pieces fail of the pattern's checks, as `flatten check` reads them (a piece
    of no area, an outline that is not one simple loop, a seam of two lengths, a point of the part's
    triangulation mesh farther than the tolerance from every piece), or None. Seams uneven by no
    more than a seam's reach (where two faces' edges part at a corner, one of them in long edges)
    are evened first, in place; more is faces' pieces lying over each other, which cutting edges
    does not mend (a 1202-piece part: 40 s and 470k new points for nothing)."""
    import shapely

    from ..check import boundary_of, outline_loops, outline_rings

    seam_reach = CHECKED_SEAM_SHARE * tolerance  # a piece narrower than that is not one anyone can cut
    empty = [p.id for p in result.pieces if not p.stats.area_flat > seam_reach * seam_reach]
    if empty:
        return f"{len(empty)} piece(s) of no area ({', '.join(empty[:3])})"
    stripes = _as_written(result.points_3d, result.pieces)
    order, loop_of, piece_of_loop, one_loop = outline_loops(stripes, boundary_of(stripes))
    simple = one_loop.copy()
    simple[piece_of_loop[~np.asarray(shapely.is_simple(outline_rings(stripes.vt[order], loop_of)), bool)]] = False
    if not simple.all():
        bad = [result.pieces[k].id for k in np.flatnonzero(~simple)]
        return f"{len(bad)} outline(s) not one simple loop ({', '.join(bad[:3])})"
    seams = _seam_table(result.points_3d, result.pieces, tolerance, stripes)
    if 0 < max(_seam_excess(seams).values(), default=0.0) <= seam_reach:
        result.points_3d, result.pieces, seams = _even_seams(result.points_3d, result.pieces, tolerance, seams,
                                                             around_first=True)
    unequal = _worst_seam(seams, result.pieces)
    if unequal is not None:
        a, b, x, y = unequal
        return f"the seam of {a} and {b} is {x:.4g} long on one side, {y:.4g} on the other"
    reach = _reach(result, mesh, tolerance)
    if reach > tolerance:
        return f"a point of the part {reach:.4g} from every piece"
    return None


def _sections_candidate(cleaned: Any, division: Any, options: Options) -> tuple[PartsResult | None, str]:
    """Plane sections along the axis, where they cover the whole mesh within tolerance both ways;
    sewn junctions are where sections are weakest: the facets win there unless they need
    JUNCTION_PIECES times the pieces."""
    from .bodies import axis_vector, seam_vector
    from .divide import sections_may_serve

    axis = axis_vector(cleaned.vertices, options.axis.value, cleaned.faces)
    if not sections_may_serve(division, axis, seam_vector(options.seam.value)):
        return None, "sections: a dry run on the facets left part of the mesh uncovered, or creases run along the axis"
    result = _stripe_parts(cleaned, options, whole_only=True)
    reach = _reach(result, division.reference, options.tolerance)
    facets_win = result.junctions and len(division.pieces) <= JUNCTION_PIECES * len(result.pieces)
    if result.complete and reach <= options.tolerance and not facets_win:
        return result, ""
    return None, ("sections left a stripe outside tolerance" if not result.complete else
                  f"sections leave a point of the mesh {reach:.4g} from every piece" if reach > options.tolerance
                  else f"sections need {len(result.pieces)} pieces and {result.junctions} junctions, "
                       f"the facets {len(division.pieces)} pieces")


def _field_candidate(cleaned: Any, division: Any, options: Options) -> tuple[PartsResult | None, str]:
    """Level sets of a harmonic field (fields.py) on a mesh whose every part is a sphere, disk or
    sleeve, where they cover it within tolerance both ways (a crease they cut across is seen there), every seam
    measures the same on both sides (where a band is narrower than a seam's reach, its sides cannot
    be told apart) and they need at most FIELD_PIECES times the facets' pieces: smooth bands
    whose outlines are a fraction of the facets' zigzags (a bent tube: 3543 mm against 8033 mm)."""
    creases = crease_length(division) / division.mesh.diagonal
    if creases > FIELD_CREASES:
        return None, f"field: creases {creases:.3g} diagonals long (a CAD part's edges, stripes across them thin)"
    cap = min(int(FIELD_PIECES * len(division.pieces)), FIELD_MAX_STRIPES)
    coarse, spent = fewer_faces(cleaned, FIELD_FACES)
    if spent > FIELD_COARSE_SHARE * options.tolerance:  # (the field on the whole of a big mesh costs minutes)
        return None, f"field: {FIELD_FACES} faces of the mesh lie {spent:.3g} from it, over a tenth of the tolerance"
    try:
        result = _field_parts(coarse, options, stripe_cap=cap, spent=spent)
    except _TooManyStripes:
        return None, f"field: more than {cap} stripes, the facets {len(division.pieces)} pieces"
    except _PartRejected as rejected:
        return None, f"field: {rejected}"
    if result is None:
        return None, "field: a part of the mesh is no sphere, disk or sleeve"
    if not result.complete:
        return None, "field: a stripe outside tolerance"
    if len(result.pieces) > FIELD_PIECES * len(division.pieces):
        return None, f"field: {len(result.pieces)} pieces, the facets {len(division.pieces)}"
    reach = _reach(result, division.reference, options.tolerance)
    if reach > options.tolerance:
        return None, f"field: a point of the mesh {reach:.4g} from every piece"
    result.points_3d, result.pieces, seams = _even_seams(result.points_3d, result.pieces, options.tolerance)
    unequal = _worst_seam(seams, result.pieces)
    if unequal is not None:
        a, b, x, y = unequal
        return None, f"field: the seam of {a} and {b} is {x:.4g} long on one side, {y:.4g} on the other"
    return result, ""


def _reach(result: PartsResult, mesh: Any, tolerance: float) -> float:
    """The largest distance between the pieces and the mesh, both ways (the mesh's surface samples
    to the pieces, a lattice of points over every triangle of the pieces to the mesh), exact: a
    check of the stripes' own measurement, which follows the sections and cannot see what they miss
    (a fin, a flap, the inside of a long triangle). Each piece's figures are raised to what is found
    nearest it (a cube's corner cut by a field's band: 1.6 where the band measured 1.1)."""
    per_piece = [result.points_3d[p.vertex_ids][p.triangles] for p in result.pieces]
    owner = np.repeat(np.arange(len(per_piece)), [len(t) for t in per_piece])
    found = _reach_of(np.vstack(per_piece), mesh.vertices, mesh.faces, tolerance, owner, len(per_piece))
    for piece, worst in zip(result.pieces, found, strict=True):
        if worst > piece.stats.max_deviation:
            piece.stats = dataclasses.replace(piece.stats, max_deviation=float(worst),
                                              within_tolerance=piece.stats.within_tolerance and worst <= tolerance)
    return float(found.max(initial=0.0))


def _reach_of(triangles: np.ndarray, v: np.ndarray, f: np.ndarray, tolerance: float,
              owner: np.ndarray | None = None, count: int = 1) -> np.ndarray:
    """_reach between pieces' triangles (m, 3, 3) and the faces f of a mesh: (count,) the largest
    distance nearest each piece, by the triangles' owner (m,) (one piece where none is given)."""
    from scipy.spatial import cKDTree

    from ..distance import TriangleSearch, farthest_on_triangles, lattice_points, surface_samples
    from .simplify import SAMPLE_SPACING

    owner = np.zeros(len(triangles), dtype=np.int64) if owner is None else owner
    samples = surface_samples(v, f, SAMPLE_SPACING * tolerance)
    covered = TriangleSearch(triangles).distances(samples)
    corners = triangles.reshape(-1, 3)
    each = np.arange(len(corners)).reshape(-1, 3)
    hugged = farthest_on_triangles(TriangleSearch(v[f]), corners, each, SAMPLE_SPACING * tolerance, order=3)
    out = np.zeros(count)
    np.maximum.at(out, owner, hugged)
    if count > 1:  # each sample's distance goes to the piece of its nearest lattice point
        on_pieces = lattice_points(corners, each, order=3)
        _, nearest = cKDTree(on_pieces).query(samples)
        np.maximum.at(out, owner[nearest // (len(on_pieces) // len(triangles))], covered)
    else:
        out[0] = max(out[0], float(covered.max(initial=0.0)))
    return out


JUNCTION_PIECES = 1.5  # facets over sections with junctions while they need at most this many times the pieces
FIELD_PIECES = 1.5  # bands between level sets over facets while they need at most this many times the pieces
# no field where the facets' creases are longer than this many diagonals (measured: CGAL's boeing, 23, gave
# up on the field after 150 s; scans of animals 3-12)
FIELD_CREASES = 15.0
# the field is given up beyond this many stripes: every one costs a ruling search over long loops (0.1 s
# each on a 20k-triangle scan), and more would take the run past a minute (CGAL's armadillo at 0.5 %: 394
# stripes allowed, 81 s)
FIELD_MAX_STRIPES = 160
# a mesh of more faces is striped on a quadric simplification to this many (slicing, the field's solve and
# the measurement follow the faces) when that stays within FIELD_COARSE_SHARE of the tolerance, kept in reserve,
# else gets no field (a 1M-triangle scan: 276 s CPU and 2.3 GB on the whole mesh); the pieces are measured
# against the input itself
FIELD_FACES = 15_000
FIELD_COARSE_SHARE = 0.1


def fewer_faces(mesh: Any, count: int) -> tuple[Any, float]:
    """The mesh simplified to about `count` faces, and how far it lies from the mesh both ways (its
    corners and centres to the mesh, the mesh's to it); the mesh itself, 0, where it has no more."""
    from ..distance import TriangleSearch
    from .simplify import _collapse, _islands

    v, f = mesh.vertices, mesh.faces
    if len(f) <= count:
        return mesh, 0.0
    v2, f2 = _collapse(v, f, count, _islands(v, f))
    there = TriangleSearch(v[f]).distances(np.vstack([v2, v2[f2].mean(axis=1)]))
    back = TriangleSearch(v2[f2]).distances(np.vstack([v, v[f].mean(axis=1)]))
    return dataclasses.replace(mesh, vertices=v2, faces=f2), float(max(there.max(), back.max()))


def crease_length(division: Any) -> float:
    """The length of the division's crease edges (each counted once)."""
    v, f = division.facets.vertices, division.facets.faces
    face, corner = np.nonzero(division.crease_mask)
    return 0.5 * float(np.linalg.norm(v[f[face, (corner + 1) % 3]] - v[f[face, corner]], axis=1).sum())


class _Uncovered(Exception):
    """The sections leave part of the mesh uncovered (a junction they cannot sew)."""


def _stripe_parts(data: Any, options: Options, whole_only: bool = False) -> PartsResult:
    """Stripes and caps of every part of a mesh, sections or STEP input, as one set of pieces.
    whole_only: give up (_Uncovered) as soon as the division of a mesh leaves a slab uncovered."""
    if data.kind == "mesh":
        from .runs import mesh_parts

        parts, division = mesh_parts(data, options)
        if whole_only and division.get("not_covered"):
            raise _Uncovered()
    elif data.kind == "sections":
        from .section_stack import section_parts

        parts, division = section_parts(data, options)
    elif data.kind == "step":
        from .step_faces import step_parts

        parts, division = step_parts(data, options)
    else:  # pragma: no cover - the readers make only these kinds
        raise InputError(data.path, f"unknown input kind {data.kind!r}")
    return _assemble(data, parts, division, options)


class _TooManyStripes(Exception):
    """The parts need more stripes than the cap: another division needs fewer pieces."""


class _PartRejected(Exception):
    """One part's pieces already fail what the whole division will be held to (its seams)."""


def _assemble(data: Any, parts: list[Part], division: dict[str, Any], options: Options,
              stripe_cap: int | None = None, seams_checked: bool = False) -> PartsResult:
    """The stripes and caps of every part, their pieces in one vertex table, caps sewn to their bands;
    _TooManyStripes as soon as they need more than stripe_cap stripes; with seams_checked,
    _PartRejected as soon as a part's own pieces meet along a seam of two lengths."""
    from ..striping import assemble_pieces, flatten_surface

    tables: list[np.ndarray] = []
    pieces: list[FlatPiece] = []
    all_stripes: list[Stripe] = []
    total = 0
    directions = []
    gap = 0.0
    named = len(parts) > 1 or data.kind == "step"  # STEP pieces always say their face
    piece_parts: dict[str, list[str]] = {}
    # id(part): its stripes, vertex table, the table's offset and where its pieces are in `pieces`
    flattened: dict[int, tuple[list[Stripe], np.ndarray, int, range]] = {}
    sewn_caps: set[int] = set()  # the pieces of curved caps and of the bands they are sewn to
    for part in parts:
        ids: list[str] = []
        stripes: list[Stripe] = []
        if part.surface is not None:
            rim = _rim(part, flattened)
            margin = part.margin
            if rim is not None:
                from .caps import rim_gap

                part.surface.end_on(rim[0], SEAM_REACH * options.tolerance)
                margin += rim_gap(part.surface.slicer.vertices, rim[0], rim[2])
            opts = options if part.direction is None else dataclasses.replace(options, direction=part.direction)
            found = flatten_surface(part.surface, opts, margin=margin,
                                    cap=None if stripe_cap is None else stripe_cap - len(all_stripes))
            if found is None:
                raise _TooManyStripes(stripe_cap)
            stripes, direction = found
            if isinstance(part.surface, SectionSurface):  # a run of a mesh: no thread of a last stripe
                stripes = widen_remainder(part.surface, stripes, opts, margin)
            directions.append(direction)
            gap = max(gap, margin)
            pts, group = assemble_pieces(stripes, options)
            corners = [pts[piece.vertex_ids] for piece in group]
            for piece in group:
                piece.vertex_ids = piece.vertex_ids + total
            if rim is not None and part.rim_of is not None:
                from .caps import measure_sealed, seal_to_rim

                group = [seal_to_rim(piece, at, *rim) for piece, at in zip(group, corners, strict=True)]
                table = np.vstack([*tables, pts])
                group = measure_sealed(group, [table[p.vertex_ids] for p in group], part.surface, options)
                sewn_caps.update(flattened[id(part.rim_of[0])][3])
                sewn_caps.update(range(len(pieces), len(pieces) + len(group)))
                _sew_band(pieces, flattened[id(part.rim_of[0])][3], rim, np.vstack(corners),
                          np.concatenate([p.vertex_ids[: len(c)] for p, c in zip(group, corners, strict=True)]))
            for piece in group:
                piece.id = f"{part.name}-{piece.id}" if named else piece.id
                ids.append(piece.id)
            if seams_checked and rim is None:  # within one part: the rest need not be striped to know it fails
                unequal = _seam_mismatch(pts, [dataclasses.replace(p, vertex_ids=p.vertex_ids - total) for p in group],
                                         options.tolerance)
                if unequal is not None:
                    a, b, x, y = unequal
                    raise _PartRejected(f"the seam of {a} and {b} is {x:.4g} long on one side, {y:.4g} on the other")
                slicer = part.surface.slicer
                reach = float(_reach_of(np.vstack([pts[p.vertex_ids - total][p.triangles] for p in group]),
                                        slicer.vertices, slicer.faces, options.tolerance)[0])
                if reach > options.tolerance + part.margin:  # (margin: what the mesh striped may lie off the input)
                    raise _PartRejected(f"a point of the mesh {reach:.4g} from every piece of {part.name}")
            flattened[id(part)] = (stripes, pts, total, range(len(pieces), len(pieces) + len(group)))
            tables.append(pts)
            total += len(pts)
            pieces += group
            all_stripes += stripes
        for end, cap_name, build in part.caps:
            cap = build(stripes, end)
            if cap is None:
                continue
            name = f"{part.name}-{cap_name}" if named else cap_name
            pieces.append(_cap_flat_piece(name, cap, options.tolerance, total))
            tables.append(cap.points)
            total += len(cap.points)
            ids.append(name)
        piece_parts[part.name] = ids
        part.info["pieces"] = ids
    if not pieces:
        raise InputError(data.path, "nothing to flatten: no part of the input is a usable surface")
    if sewn_caps:
        from .seams import refine_near_junctions

        chosen = sorted(sewn_caps)
        table, refined = refine_near_junctions(np.vstack(tables), [pieces[k] for k in chosen], options.tolerance)
        tables = [table]
        for k, piece in zip(chosen, refined, strict=True):
            pieces[k] = piece
    surface = next((p.surface for p in parts if p.surface is not None), None)
    if surface is None:  # only exact pieces (the faces of a CAD part): the report reads their points
        surface = _MeshFrame(np.vstack(tables)[:, None, :])
    direction = directions[0] if directions and len(set(directions)) == 1 else ("v" if not directions else "mixed")
    division["parts"] = [{"id": p.name, "kind": p.kind, **p.info} for p in parts]

    def patch(report: dict[str, Any]) -> None:
        summary = _patch_summary(report, data, division)
        uncovered = list(division.get("not_covered", [])) + [
            f"{c['id']}: {note}" for c in division.get("caps", []) for note in c.get("not_covered", [])]
        if uncovered:  # parts of the surface no piece approximates: the pattern is not within tolerance
            summary["within_tolerance"] = False
            summary["not_covered"] = uncovered
        if report["surface"].get("area") is None:
            report["surface"]["area"] = float(summary["area_3d"])

    uncovered = division.get("not_covered") or any(c.get("not_covered") for c in division.get("caps", []))
    complete = not uncovered and all(p.stats.within_tolerance for p in pieces)
    return PartsResult(np.vstack(tables), pieces, all_stripes, surface, direction, gap, patch, complete,
                       junctions=len(division.get("junctions", [])))


FIELD_MARGIN = 0.15  # of the tolerance: kept in reserve by stripes between level sets (measured with 0.08: a
# tripod's arm tips 0.529 from the stripes by the shared checker's samples at a tolerance of 0.5, the stripes'
# own samples reading at most 0.46)


def _field_parts(data: Any, options: Options, stripe_cap: int | None = None, spent: float = 0.0
                 ) -> PartsResult | None:
    """Stripes between level sets of a harmonic field over each part of a mesh (fields.py), or
    None where a part is no sphere, disk or sleeve, nor cut into them at its branches;
    _TooManyStripes beyond stripe_cap. spent: how far the mesh given lies from the input (a
    simplification of it), kept in reserve."""
    from .bodies import facet_gap
    from .fields import field_surfaces

    v, f = data.vertices, data.faces
    edges = np.linalg.norm(v[f[:, 1]] - v[f[:, 0]], axis=1)
    spacing = max(float(np.median(edges)), 1e-9 * float(np.linalg.norm(np.ptp(v, axis=0))))
    gap = facet_gap(v, f, None)
    found = field_surfaces(v, f, spacing, gap)
    regions = None
    if found is None:  # legs, ears, horns: the body cut into regions at its branches, each striped on its own
        from .branches import cut_each_part

        cut = cut_each_part(v, f, options.tolerance)
        if cut is None:
            return None
        v, f, regions = cut
        found = field_surfaces(v, f, spacing, gap, whole=False)
        if found is None:
            return None
    # the stripes measure themselves at a few curves across each: a reserve for what lies between
    margin = max(gap, FIELD_MARGIN * options.tolerance) + spent  # spent: how far data lies from the input
    parts = [Part(f"B{k + 1}" if len(found) > 1 else "B1", "band", surface, Direction.v, margin=margin,
                  info={"shape": ends.shape, "levels": list(surface.v_range), "closed": True, "mesh_part": comp + 1})
             for k, (surface, ends, comp) in enumerate(found)]
    division = {"method": "level sets of a harmonic field" + (", regions cut at the branches" if regions else ""),
                "facet_gap": gap,
                "runs": [{"id": p.name, "part": p.info["mesh_part"], "shape": p.info["shape"],
                          "levels": p.info["levels"]} for p in parts],
                "junctions": [], "not_covered": []}
    return _welded(_assemble(data, parts, division, options, stripe_cap, seams_checked=stripe_cap is not None))


def _welded(result: PartsResult) -> PartsResult:
    """The pieces' vertices that coincide exactly (the two sides of a cut between regions, made of
    copies of the same points) as one vertex, so their seams are found, notched and labelled."""
    points, inverse = np.unique(result.points_3d, axis=0, return_inverse=True)
    inverse = inverse.reshape(-1)
    for piece in result.pieces:
        piece.vertex_ids = inverse[piece.vertex_ids]
    result.points_3d = points
    return result


def _without_slivers(points_3d: np.ndarray, pieces: list[FlatPiece], tolerance: float
                     ) -> tuple[list[FlatPiece], int]:
    """The pieces (renamed P1, P2, ... in order) but their slivers (divide.slivers, within a seam's
    reach), and how many were dropped."""
    from .divide import slivers

    drop = slivers(points_3d, pieces, CHECKED_SEAM_SHARE * tolerance)
    if not drop:
        return pieces, 0
    kept = [p for k, p in enumerate(pieces) if k not in drop]
    width = max(2, len(str(len(kept))))
    for k, p in enumerate(kept):
        p.id = f"P{k + 1:0{width}d}"
    return kept, len(drop)


EVEN_SEAM_ROUNDS = 3  # of cutting the pairs of pieces whose seams measure unevenly
EVEN_SEAM_REACH = 3 * CHECKED_SEAM_SHARE  # of the tolerance: how far from the other piece edges are cut short
EVEN_SEAM_FINER_PAIRS = 8  # pairs still uneven after the rounds are cut once more, finer, while no more than this
EVEN_CORNER_ROUNDS = 2  # of cutting outlines short where they part at a corner, after those rounds


def _seam_mismatch(points_3d: np.ndarray, pieces: list[FlatPiece], tolerance: float
                   ) -> tuple[str, str, float, float] | None:
    """The worst pair of pieces whose shared 3D boundary differs in length on the two sides by more
    than 0.1 + 0.05 % (measured as the shared checker does: boundary edges whose midpoints lie
    within a twentieth of the tolerance of the other piece's boundary), or None.
    points_3d: the table the pieces' vertex_ids index."""
    return _worst_seam(_seam_table(points_3d, pieces, tolerance), pieces)


def _worst_seam(table: dict[tuple[int, int], float], pieces: list[FlatPiece]) -> tuple[str, str, float, float] | None:
    """_seam_mismatch of a _seam_table."""
    worst, gap = None, 0.0
    for (a, b), over in _seam_excess(table).items():
        if over > gap:
            worst, gap = (pieces[a].id, pieces[b].id, table.get((a, b), 0.0), table.get((b, a), 0.0)), over
    return worst


def _seam_excess(table: dict[tuple[int, int], float], share: float = 1.0) -> dict[tuple[int, int], float]:
    """{(a, b) with a < b: by how much the two sides' lengths differ beyond share x (0.1 + 0.05 %)},
    for the pairs where they do."""
    out = {}
    for (a, b), x in table.items():
        y = table.get((b, a), 0.0)
        over = abs(x - y) - share * (0.1 + 5e-4 * max(x, y))
        if over > 0:
            out[(min(a, b), max(a, b))] = over
    return out


def _even_seams(points_3d: np.ndarray, pieces: list[FlatPiece], tolerance: float,
                table: dict[tuple[int, int], float] | None = None, around_first: bool = False
                ) -> tuple[np.ndarray, list[FlatPiece], dict[tuple[int, int], float]]:
    """The points, the pieces and their _seam_table, with outline edges cut short where two pieces'
    boundaries come within a seam's reach (a twentieth of the tolerance) of each other without being
    one seam: a crossing
    of two shells that run into each other (a figure's limbs modelled apart), a thin wall's two
    sides, a narrow corner. A long edge whose midpoint passes by the other piece counted its whole
    length there, the other piece nothing; cut into edges a fiftieth of the tolerance long within
    three reaches of the other, both sides count the length where they truly run within reach.
    Only pairs measuring over half the allowed difference are cut (seams.py); a seam that runs
    along the cut edges may then measure unevenly too, so it is cut in the next round. A round is
    kept only while it leaves fewer pairs over the allowed difference (or the same, less over):
    along two sheets a hair apart over a long run, short edges can measure worse than long ones.
    A few pairs still over it are cut once more, four times finer (a Minetest staircase's two
    pieces 0.011 over, even after it). around_first: the first round cuts the uneven pairs' pieces'
    edges near every piece, and every piece's edges near them (a STEP part's faces meet three and
    more at a corner: cutting only one pair's edges there made the third face's seams uneven; on
    meshes' facets the same made two of 122 runs fail). table: the pieces' _seam_table, where the
    caller has it."""
    from .seams import REFINED_SHARE, cut_at_corners, refine_near_junctions

    def score(table: dict[tuple[int, int], float]) -> tuple[int, float]:
        failing = _seam_excess(table)
        return len(failing), max(failing.values(), default=0.0)

    table = _seam_table(points_3d, pieces, tolerance) if table is None else table
    done: set[tuple[int, int]] = set()
    finer = stalled = False
    for _ in range(EVEN_SEAM_ROUNDS + 1):
        if not score(table)[0]:
            break
        uneven, step = set(_seam_excess(table, 0.5)) - done, REFINED_SHARE
        if stalled or not uneven:  # once, for a few: the pairs still over the allowed difference, four times finer
            uneven, step = set(_seam_excess(table)), REFINED_SHARE / 4
            if finer or len(uneven) > EVEN_SEAM_FINER_PAIRS:
                break
            finer = True
        done |= uneven
        pairs, around = np.array(sorted(uneven)), None
        if around_first and done == uneven and not finer:
            around = np.array(sorted({k for pair in uneven for k in pair}))
        cut_points, cut_pieces = refine_near_junctions(points_3d, pieces, tolerance, pairs,
                                                       reach_share=EVEN_SEAM_REACH, step_share=step, around=around)
        cut_table = _seam_table(cut_points, cut_pieces, tolerance)
        stalled = score(cut_table) >= score(table)
        if not stalled:
            points_3d, pieces, table = cut_points, cut_pieces, cut_table
    for _ in range(EVEN_CORNER_ROUNDS):  # what is left: where outlines part at a shared corner
        if not score(table)[0]:
            break
        parted: list[tuple[int, int, float]] = []  # (the piece that measures more, the other, by how much)
        for a, b in _seam_excess(table):
            x, y = table.get((a, b), 0.0), table.get((b, a), 0.0)
            parted.append((a, b, x - y) if x > y else (b, a, y - x))
        cut_points, cut_pieces = cut_at_corners(points_3d, pieces, parted, _seam_reach(points_3d, tolerance))
        if cut_pieces is pieces:
            break
        cut_table = _seam_table(cut_points, cut_pieces, tolerance)
        if score(cut_table) >= score(table):
            break
        points_3d, pieces, table = cut_points, cut_pieces, cut_table
    return points_3d, pieces, table


def _as_written(points_3d: np.ndarray, pieces: list[FlatPiece]) -> Any:
    """The pieces as `flatten check` reads them from a run's files (check.Stripes)."""
    from ..check import Stripes

    sizes = [len(p.flat) for p in pieces]
    offsets = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    return Stripes(points_3d, np.vstack([p.flat for p in pieces]), tuple(p.id for p in pieces),
                   np.vstack([p.vertex_ids[p.triangles] for p in pieces]),
                   np.vstack([p.triangles + o for p, o in zip(pieces, offsets, strict=True)]),
                   np.repeat(np.arange(len(sizes)), [len(p.triangles) for p in pieces]))


def _seam_reach(points_3d: np.ndarray, tolerance: float) -> float:
    """How near an outline edge's midpoint must come to another piece's boundary to count as on it."""
    return max(CHECKED_SEAM_SHARE * tolerance, 1e-5 * float(np.linalg.norm(np.ptp(points_3d, axis=0))))


def _seam_table(points_3d: np.ndarray, pieces: list[FlatPiece], tolerance: float, stripes: Any = None
                ) -> dict[tuple[int, int], float]:
    """{(a, b): length of piece a's boundary edges whose midpoints lie within a twentieth of the
    tolerance of piece b's boundary}, as the shared checker measures seams (each piece's outer loop
    only, among the six edges of b whose middles lie nearest: check.outer_loops_only,
    seam_lengths_among_nearest); stripes: the pieces _as_written, where the caller has them."""
    from ..check import boundary_of, outer_loops_only, seam_lengths_among_nearest

    stripes = _as_written(points_3d, pieces) if stripes is None else stripes
    pairs, length = seam_lengths_among_nearest(points_3d, outer_loops_only(stripes, boundary_of(stripes)),
                                               _seam_reach(points_3d, tolerance))
    return {(int(a), int(b)): float(x) for (a, b), x in zip(pairs, length, strict=True)}


@dataclass
class _MeshFrame:
    """What the report reads of the surface of a mesh divided into facets."""

    points: np.ndarray  # (n, 1, 3)
    closed_u: bool = False
    closed_v: bool = False
    poles: np.ndarray = field(default_factory=lambda: np.zeros(1, dtype=bool))


def _facet_parts(data: Any, options: Options, division: Any = None, why: str = "") -> PartsResult:
    from .divide import divide_into_facets

    if division is None:
        division = divide_into_facets(data.vertices, data.faces, options, data.path)
    return _facet_result(data, division, options, why, merged=False)


def _facet_result(data: Any, division: Any, options: Options, why: str, merged: bool) -> PartsResult:
    """The pieces of a mesh's facets: with --cuts the facets split along the style lines first and the
    pieces grown between them (cuts/regions.py); merged: the exact pieces merged within the strain."""
    from .divide import facet_pieces

    regions = None
    if options.cuts:
        from ..cuts.curves import read_cuts
        from ..cuts.regions import cut_division

        division, regions = cut_division(division, read_cuts(list(options.cuts)), options)
    grown = division.pieces
    if merged:
        from ..elastic.mesh_merge import merge_pieces

        v, f = division.facets.vertices, division.facets.faces
        grown = merge_pieces(v, f, division.neighbours, division.blocked, grown, options.max_strain,
                             options.max_ease)
    names = None
    if regions is not None:
        from ..cuts.regions import piece_names

        names = piece_names(regions, grown)
    points, pieces, block = facet_pieces(division, options, grown=grown, names=names)
    if regions is None:
        pieces, slivers = _without_slivers(points, pieces, options.tolerance)
        if slivers:
            block.update(pieces=[p.id for p in pieces], slivers_dropped=slivers)
    points, pieces, _ = _even_seams(points, pieces, options.tolerance)
    methods = (["facets, grown between the style lines"] if regions is not None else ["facets"]) + (
        ["exact pieces merged within the strain"] if merged else [])
    block["method"] = ", ".join(methods)
    if merged:
        block["exact_pieces"] = len(division.pieces)
    if why:
        block["why"] = why
    cuts, lines = None, []
    if regions is not None:
        from ..cuts.regions import region_of_pieces

        cuts, lines = regions.block(pieces, region_of_pieces(regions, grown)), regions.lines

    def patch(report: dict[str, Any]) -> None:
        _patch_summary(report, data, block)

    complete = all(p.stats.within_tolerance for p in pieces) if merged or regions is not None else True
    return PartsResult(points, pieces, [], _MeshFrame(points[:, None, :]), "facets", 0.0, patch, complete, cuts,
                       lines)


def _elastic_parts(data: Any, options: Options) -> PartsResult:
    """Elastic pieces (--max-strain) of every part: bands of each part's grid, its planar caps exact."""
    from ..elastic.pieces import elastic_grid
    from ..errors import OptionsError

    if data.kind == "sections":
        from .section_stack import _planar_residual, section_parts

        parts, division = section_parts(data, options)
        axis = np.asarray(division["axis"], dtype=float)
        raw = (data.sections[0], data.sections[-1])
        caps_of = {id(p): tuple(-axis if end == "lo" else axis for end, _, _ in p.caps) for p in parts}
        ends_of = {id(p): [end for end, _, _ in p.caps] for p in parts}
    elif data.kind == "step":
        from .step_faces import step_parts

        parts, division = step_parts(data, options)
        if any(not isinstance(p.surface, GridSurface) for p in parts):
            raise OptionsError("--max-strain takes the untrimmed faces of a STEP file; this one has trimmed faces")
        caps_of, ends_of = {}, {}
        raw = (np.zeros((0, 3)), np.zeros((0, 3)))
    elif data.kind == "mesh":
        return _elastic_facets(data, options)
    else:  # pragma: no cover - the readers make only these kinds
        raise OptionsError(f"--max-strain does not take a {data.kind}")
    tables, pieces, total = [], [], 0
    named = len(parts) > 1 or data.kind == "step"
    for part in parts:
        ends = ends_of.get(id(part), [])
        normals = caps_of.get(id(part), ())
        caps = (normals[ends.index("lo")] if "lo" in ends else None,
                normals[ends.index("hi")] if "hi" in ends else None)
        flatness = tuple(_planar_residual(raw[k]) if caps[k] is not None else 0.0 for k in (0, 1))
        samples = np.vstack(data.sections) if data.kind == "sections" else None
        done = elastic_grid(part.surface, options, caps, (flatness[0], flatness[1]), samples, part.margin)
        for piece in done.pieces:
            piece.vertex_ids = piece.vertex_ids + total
            piece.id = f"{part.name}-{piece.id}" if named else piece.id
        part.info["pieces"] = [p.id for p in done.pieces]
        part.info["elastic"] = done.details
        tables.append(done.points_3d)
        total += len(done.points_3d)
        pieces += done.pieces
    division["parts"] = [{"id": p.name, "kind": p.kind, **p.info} for p in parts]

    def patch(report: dict[str, Any]) -> None:
        summary = _patch_summary(report, data, division)
        if report["surface"].get("area") is None:
            report["surface"]["area"] = float(summary["area_3d"])

    surface = parts[0].surface
    return PartsResult(np.vstack(tables), pieces, [], surface, "v", 0.0, patch,
                       all(p.stats.within_tolerance for p in pieces))


ELASTIC_SECTION_ROWS = 121  # sections sampled across a run of a mesh for its elastic bands
SMOOTH_END = 2.0  # an end whose last sections shrink this many times faster than they advance closes in a point


def _elastic_facets(data: Any, options: Options) -> PartsResult:
    """Elastic pieces of a mesh: bands of its sections where they serve it (one smooth body, one
    run, planar ends at most, as the exact division decides), else its exact facet pieces merged
    while within the strain (elastic/mesh_merge.py)."""
    from .divide import divide_into_facets

    division = divide_into_facets(data.vertices, data.faces, options, data.path)
    why = "--division facets"
    if options.division != Division.facets:
        try:
            bands = _elastic_sections(data, division, options)
            if bands is not None:
                return bands
            why = "sections do not serve this mesh as one run"
        except Exception as exc:  # noqa: BLE001 - the sections are the better pattern where they serve
            why = f"sections failed ({type(exc).__name__}: {exc})"
    return _facet_result(data, division, options, why, merged=True)


def _elastic_sections(data: Any, division: Any, options: Options) -> PartsResult | None:
    """Elastic bands of a mesh that is one run of sections (None where it is not): the run sampled
    as a grid of sections, its planar ends exact caps, every piece measured against the mesh."""
    from ..distance import surface_samples
    from ..elastic.pieces import elastic_grid
    from .bodies import axis_vector, seam_vector
    from .divide import sections_may_serve
    from .runs import mesh_parts
    from .simplify import SAMPLE_SPACING

    axis = axis_vector(data.vertices, options.axis.value, data.faces)
    if not sections_may_serve(division, axis, seam_vector(options.seam.value)):
        return None
    mesh = division.reference
    cleaned = dataclasses.replace(data, vertices=mesh.vertices, faces=mesh.faces)
    parts, info = mesh_parts(cleaned, options)
    if len(parts) != 1 or info.get("not_covered") or parts[0].surface is None or parts[0].rim_of is not None:
        return None
    part = parts[0]
    surface = part.surface
    v0, v1 = surface.v_range
    levels = np.linspace(v0, v1, ELASTIC_SECTION_ROWS)
    count = int(np.clip(surface.required_count(levels[:: 10], options.tolerance / 8), 32, 720))
    grid = np.stack([surface.directrix(float(level), count).points for level in levels])
    run_axis = np.asarray(surface.axis, dtype=float)
    ends = [end for end, _, _ in part.caps]
    caps: list[np.ndarray | None] = [-run_axis if "lo" in ends else None, run_axis if "hi" in ends else None]
    # an end that closes smoothly (the surface there turns to face along the axis, as at a ball's pole)
    # ends in a point instead of a planar cap: the end band then covers it, where a cap would be a
    # tiny piece of its own; a sharp end (a can's lid) stays an exact cap
    for side, (k, inner) in enumerate(((0, 1), (-1, -2))):
        if caps[side] is None:
            continue
        edge, near = grid[k], grid[inner]
        centre = edge[:-1].mean(axis=0)
        radial = np.linalg.norm(near - centre, axis=1).mean() - np.linalg.norm(edge - centre, axis=1).mean()
        along = abs(float((near.mean(axis=0) - edge.mean(axis=0)) @ run_axis))
        if radial > SMOOTH_END * along:
            pole = np.repeat(centre[None], len(edge), axis=0)
            grid = np.concatenate([pole[None], grid]) if side == 0 else np.concatenate([grid, pole[None]])
            step = levels[1] - levels[0]
            levels = np.concatenate([[levels[0] - step], levels]) if side == 0 else np.append(levels, levels[-1] + step)
            caps[side] = None
    triangles = mesh.vertices[mesh.faces]
    samples = surface_samples(mesh.vertices, mesh.faces, SAMPLE_SPACING * options.tolerance)
    done = elastic_grid(GridSurface(grid, v=levels), options, (caps[0], caps[1]), (0.0, 0.0), samples,
                        reference=triangles)
    if not all(p.stats.within_tolerance for p in done.pieces):
        return None
    block = {"method": "sections, elastic bands", "axis": [float(x) for x in axis], "sections": len(levels),
             "pieces": [p.id for p in done.pieces], "elastic": done.details}

    def patch(report: dict[str, Any]) -> None:
        _patch_summary(report, data, block)

    return PartsResult(done.points_3d, done.pieces, [], GridSurface(grid, v=levels), done.direction, 0.0, patch)


def _patch_summary(report: dict[str, Any], data: Any, division: dict[str, Any]) -> dict[str, Any]:
    """The report's surface block and summary figures of a several-part input, from its pieces'
    entries (weighted by area); returns the summary."""
    block = report["surface"]
    block.update(data_summary(data))
    block["division"] = division
    summary: dict[str, Any] = report["summary"]
    entries = report["stripes"]
    summary["max_deviation"] = max(e["max_deviation"] for e in entries)
    areas = np.array([e["area_3d"] for e in entries]) + 1e-300
    summary["mean_deviation"] = float(np.average([e["mean_deviation"] for e in entries], weights=areas))
    summary["within_tolerance"] = all(e["within_tolerance"] for e in entries)
    return summary


def data_summary(data: Any) -> dict[str, Any]:
    """The report's surface block for a non-grid input: kind, counts, area, bbox."""
    pts = data.points.reshape(-1, 3)
    out: dict[str, Any] = {"kind": data.kind, "bbox": [pts.min(0).tolist(), pts.max(0).tolist()]}
    if data.kind == "mesh":
        v, f = data.vertices, data.faces
        area = 0.5 * np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1).sum()
        out.update({"area": float(area), "vertices": len(v), "triangles": len(f)})
    elif data.kind == "sections":
        out.update({"area": None, "sections": len(data.sections), "points": int(sum(len(s) for s in data.sections)),
                    "closed_sections": int(sum(data.closed))})
    elif data.kind == "step":
        area = sum(float(0.5 * np.linalg.norm(np.cross(fc.mesh_vertices[fc.mesh_triangles[:, 1]]
                                                        - fc.mesh_vertices[fc.mesh_triangles[:, 0]],
                                                        fc.mesh_vertices[fc.mesh_triangles[:, 2]]
                                                        - fc.mesh_vertices[fc.mesh_triangles[:, 0]]), axis=1).sum())
                   for fc in data.faces)
        out.update({"area": area, "faces": len(data.faces)})
    for key in ("grid", "poles", "closed_v"):
        out.setdefault(key, None)
    return out
