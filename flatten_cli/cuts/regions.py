"""A mesh division cut along the style lines: the facets split along every curve, the cut edges
blocked for the pieces, and the regions between the cuts named and reported.

Growing the facet pieces between the cuts (parts._facet_result) beats cutting grown pieces
afterwards (clip.py): they end on the cuts instead of being cut short by them (a mug at 0.5 mm:
97 pieces against 179; 100 without cuts)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import InputError
from .curves import CutCurve
from .insert import CURVE_MARK, CutMesh, lay_along

__all__ = ["Regions", "cut_division", "check_reach", "face_components", "find_regions", "piece_names",
           "region_of_pieces", "SPLIT_NAME"]

SPLIT_NAME = "across"  # the name of the seams that split a part across its width (clip.py)
CREASE_GIVES_WAY = 2.0  # tolerances: a crease this close to a cut is no seam of its own


@dataclass
class Regions:
    """Which region each facet is in, and what bounds each region."""

    of_face: np.ndarray  # (t,) region index
    names: list[str]  # "R1", ... in order of decreasing area
    titles: list[str | None]  # a name from the curves around the region, where unambiguous
    bounding: list[list[str]]  # curve names along each region's border
    curves: list[dict[str, Any]] = field(default_factory=list)
    lines: list[np.ndarray] = field(default_factory=list)  # (k, 3) each: the style lines as laid, for pictures

    def block(self, pieces: list[Any], region_of: list[int]) -> dict[str, Any]:
        """The report's "cuts": each region with its curves, area and pieces (FlatPieces, each in the
        region given), and the curves as laid."""
        areas = np.zeros(len(self.names))
        pieces_of: list[list[str]] = [[] for _ in self.names]
        for piece, r in zip(pieces, region_of, strict=True):
            areas[r] += piece.stats.area_3d
            pieces_of[r].append(piece.id)
        return {
            "regions": [{"id": n, "name": t, "cuts": b, "area": float(a), "pieces": p} for n, t, b, a, p
                        in zip(self.names, self.titles, self.bounding, areas, pieces_of, strict=True)],
            "curves": self.curves,
        }


def check_reach(curves: list[CutCurve], triangles: np.ndarray, limit: float, units: str) -> None:
    """InputError for the first curve with a point farther than limit from the surface."""
    from ..distance import TriangleSearch

    search = TriangleSearch(triangles)
    for curve in curves:
        d = search.distances(curve.points)
        k = int(np.argmax(d))
        if d[k] > limit:
            at = ", ".join(f"{c:.4g}" for c in curve.points[k])
            raise InputError(curve.source, f"curve {curve.name} is {d[k]:.4g} {units} from the surface at "
                                           f"({at}); a cut must lie within {limit:.4g} of it (--cut-distance)")


def face_components(faces: np.ndarray, cut: np.ndarray) -> tuple[int, np.ndarray]:
    """Triangles joined through the edges they share (the same two vertices) that are not cut:
    (count, (t,) label). faces (t, 3) int; cut (3 t,) bool, edge k of face f at 3 f + k."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    t = len(faces)
    a, b = faces.reshape(-1), np.roll(faces, -1, axis=1).reshape(-1)
    n = int(faces.max()) + 1
    key = np.minimum(a, b) * n + np.maximum(a, b)
    order = np.argsort(key, kind="stable")
    same = key[order][1:] == key[order][:-1]
    i, j = order[:-1][same], order[1:][same]
    keep = ~(cut[i] | cut[j])
    face_of = np.repeat(np.arange(t), 3)
    graph = coo_matrix((np.ones(int(keep.sum())), (face_of[i[keep]], face_of[j[keep]])), shape=(t, t))
    count, label = connected_components(graph, directed=False)
    return int(count), label


def find_regions(mesh: CutMesh) -> Regions:
    """The regions of a cut mesh (faces joined through edges that are not cuts), largest first,
    each with the curves along its border and, where those are its own, a name from them."""
    f = mesh.faces
    count, label = face_components(f, mesh.cut.reshape(-1))
    p = mesh.vertices[f]
    area = 0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1)
    rank = np.empty(count, dtype=np.int64)
    rank[np.argsort(-np.bincount(label, weights=area, minlength=count), kind="stable")] = np.arange(count)
    of_face = rank[label]
    bounding: list[set[str]] = [set() for _ in range(count)]
    for name, mask in mesh.marks.items():
        if name.startswith(CURVE_MARK) and not name.startswith(CURVE_MARK + SPLIT_NAME):
            for region in np.unique(of_face[np.nonzero(mask)[0]]):
                bounding[int(region)].add(name[len(CURVE_MARK):])
    sets = [frozenset(s) for s in bounding]
    titles = [("+".join(sorted(s)) if s and sets.count(s) == 1 and not all(n_[1:].isdigit() for n_ in s) else None)
              for s in sets]
    regions = Regions(of_face, [f"R{k + 1}" for k in range(count)], titles, [sorted(s) for s in bounding])
    regions.curves = [{"name": laid.name, "closed": laid.closed,
                       "length_3d": float(np.linalg.norm(np.diff(mesh.vertices[laid.path], axis=0), axis=1).sum()),
                       "ends": [] if laid.closed else list(laid.ends), "points": int(len(laid.path)),
                       "kind": "seam across a part" if laid.name.startswith(SPLIT_NAME) else "style line"}
                      for laid in mesh.curves]
    regions.lines = [mesh.vertices[laid.path] for laid in mesh.curves if not laid.name.startswith(SPLIT_NAME)]
    return regions


def _creases_away_from_cuts(mesh: CutMesh, crease: np.ndarray, reach: float) -> np.ndarray:
    """The crease mask without the creases that run within reach of a cut: the designer's seam wins
    over an automatic one beside it (else a sliver of a piece would run between the two)."""
    if not crease.any() or not mesh.cut.any():
        return crease
    from scipy.spatial import cKDTree

    f = mesh.faces
    face, corner = np.nonzero(mesh.cut)
    a, b = mesh.vertices[f[face, corner]], mesh.vertices[f[face, (corner + 1) % 3]]
    # points along the cut edges, at most a reach apart, stand for the cut
    length = np.linalg.norm(b - a, axis=1)
    spacing = max(reach, float(length.sum()) / 200_000)  # a bounded number of points, whatever the reach
    steps = np.maximum(1, np.ceil(length / spacing)).astype(int)
    t = np.concatenate([np.linspace(0, 1, k + 1) for k in steps])
    owner = np.repeat(np.arange(len(a)), steps + 1)
    along = a[owner] + t[:, None] * (b[owner] - a[owner])
    face, corner = np.nonzero(crease)
    middle = 0.5 * (mesh.vertices[f[face, corner]] + mesh.vertices[f[face, (corner + 1) % 3]])
    near, _ = cKDTree(along).query(middle)
    out = crease.copy()
    out[face[near <= reach], corner[near <= reach]] = False
    return out


def cut_division(division: Any, curves: list[CutCurve], options: Any) -> tuple[Any, Regions]:
    """The division's facets cut along the curves: (a new FacetDivision whose pieces never cross a
    cut, the regions). Errors (a curve off the surface, one that cannot be laid) name the cut file."""
    from ..meshes.clean import edge_table
    from ..meshes.simplify import Simplified
    from ..meshes.slicing import mesh_components

    facets = division.facets
    v, f = facets.vertices, facets.faces
    tol = options.tolerance
    check_reach(curves, division.reference.vertices[division.reference.faces], options.cut_distance * tol,
                options.length_units.value)
    mesh = lay_along(v, f, {"crease": division.crease_mask}, curves, tol)
    _, _, neighbours = edge_table(mesh.faces)
    regions = find_regions(mesh)
    crease = _creases_away_from_cuts(mesh, mesh.marks["crease"] & (neighbours >= 0), CREASE_GIVES_WAY * tol)
    count, _, component = mesh_components(len(mesh.vertices), mesh.faces)
    simplified = Simplified(mesh.vertices, mesh.faces, facets.deviation, facets.to_surface, facets.from_surface)
    cut = dataclasses.replace(division, facets=simplified, crease_mask=crease, component=component,
                              neighbours=neighbours, parts=count, creases=int(crease.sum()) // 2,
                              cut_mask=mesh.cut & (neighbours >= 0))
    return cut, regions


def region_of_pieces(regions: Regions, grown: list) -> list[int]:
    """The region of each grown piece (a piece never crosses a cut, so its first facet's)."""
    return [int(regions.of_face[p.faces[0]]) for p in grown]


def piece_names(regions: Regions, grown: list) -> list[str]:
    """R1-P01, R1-P02, R2-P01, ...: pieces numbered within their region, in the order grown."""
    counts = np.zeros(len(regions.names), dtype=np.int64)
    region_of = region_of_pieces(regions, grown)
    totals = np.bincount(np.array(region_of, dtype=np.int64), minlength=len(regions.names))
    names = []
    for r in region_of:
        counts[r] += 1
        width = max(2, len(str(int(totals[r]))))
        names.append(f"{regions.names[r]}-P{counts[r]:0{width}d}")
    return names
