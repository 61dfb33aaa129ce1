"""A mesh division cut along the style lines: the facets split along every curve, the cut edges
blocked for the pieces, and the regions between the cuts named and reported."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import InputError
from .curves import CutCurve
from .insert import CutMesh, lay_curves

__all__ = ["Regions", "cut_division", "check_reach", "CUT_DISTANCE", "piece_names"]

CUT_DISTANCE = 5.0  # tolerances: a curve point farther than this from the surface is an error
RUN_ON = 2.0  # tolerances: an open curve's end this close to the boundary or a cut runs on to it
MIN_SAMPLES = 24  # along the shortest curve


@dataclass
class Regions:
    """Which region each facet is in, and what bounds each region."""

    of_face: np.ndarray  # (t,) region index
    names: list[str]  # "R1", ... in order of decreasing area
    titles: list[str | None]  # a name from the curves around the region, where unambiguous
    bounding: list[list[str]]  # curve names along each region's border
    curves: list[dict[str, Any]] = field(default_factory=list)

    def block(self, areas: np.ndarray, pieces_of: list[list[str]]) -> dict[str, Any]:
        return {
            "regions": [{"id": n, "name": t, "cuts": b, "area": float(a), "pieces": p}
                        for n, t, b, a, p in zip(self.names, self.titles, self.bounding, areas, pieces_of, strict=True)],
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


def _regions(mesh: CutMesh, neighbours: np.ndarray, curve_of_edge: dict[tuple[int, int], str]) -> Regions:
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    t = len(mesh.faces)
    rows, cols = np.nonzero((neighbours >= 0) & ~mesh.cut)
    graph = coo_matrix((np.ones(len(rows)), (rows, neighbours[rows, cols])), shape=(t, t))
    count, label = connected_components(graph, directed=False)
    p = mesh.vertices[mesh.faces]
    area = 0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1)
    per = np.bincount(label, weights=area, minlength=count)
    order = np.argsort(-per, kind="stable")
    rank = np.empty(count, dtype=np.int64)
    rank[order] = np.arange(count)
    of_face = rank[label]
    bounding: list[set[str]] = [set() for _ in range(count)]
    face, corner = np.nonzero(mesh.cut)
    a, b = mesh.faces[face, corner], mesh.faces[face, (corner + 1) % 3]
    for f_, x, y in zip(face, a, b, strict=True):
        name = curve_of_edge.get((int(min(x, y)), int(max(x, y))))
        if name is not None:
            bounding[int(of_face[f_])].add(name)
    sets = [frozenset(s) for s in bounding]
    titles = [("+".join(sorted(s)) if s and sets.count(s) == 1 and not all(n[1:].isdigit() for n in s) else None)
              for s in sets]
    return Regions(of_face, [f"R{k + 1}" for k in range(count)], titles, [sorted(s) for s in bounding])


def cut_division(division: Any, curves: list[CutCurve], options: Any) -> tuple[Any, Regions]:
    """The division's facets cut along the curves: (a new FacetDivision whose pieces never cross a
    cut, the regions). Errors (a curve off the surface, one that cannot be laid) name the cut file."""
    from ..meshes.clean import edge_table
    from ..meshes.simplify import Simplified
    from ..slicing import mesh_components

    facets = division.facets
    v, f = facets.vertices, facets.faces
    tol = options.tolerance
    check_reach(curves, division.reference.vertices[division.reference.faces], options.cut_distance * tol,
                options.units.value if options.units is not None else "mm")
    edge = np.linalg.norm(v[np.roll(f, -1, axis=1)] - v[f], axis=2)
    shortest = min(c.length for c in curves)
    spacing = min(0.5 * float(np.median(edge)), shortest / MIN_SAMPLES)
    spacing = max(spacing, max(c.length for c in curves) / 20_000, 0.2 * tol)
    where = curves[0].source
    mesh = lay_curves(v, f, {"crease": division.crease_mask}, curves, tol, spacing, RUN_ON * tol, where)
    _, _, neighbours = edge_table(mesh.faces)
    curve_of_edge: dict[tuple[int, int], str] = {}
    reports = []
    for laid in mesh.curves:
        path = laid.path
        for x, y in zip(path[:-1], path[1:], strict=True):
            curve_of_edge[(int(min(x, y)), int(max(x, y)))] = laid.name
        length = float(np.linalg.norm(np.diff(mesh.vertices[path], axis=0), axis=1).sum())
        reports.append({"name": laid.name, "closed": laid.closed, "length_3d": length,
                        "ends": list(laid.ends) if not laid.closed else [], "points": int(len(path))})
    regions = _regions(mesh, neighbours, curve_of_edge)
    regions.curves = reports
    crease = mesh.marks["crease"] & (neighbours >= 0)
    count, _, component = mesh_components(len(mesh.vertices), mesh.faces)
    simplified = Simplified(mesh.vertices, mesh.faces, facets.deviation, facets.to_surface, facets.from_surface)
    cut = dataclasses.replace(division, facets=simplified, crease_mask=crease, component=component,
                              neighbours=neighbours, parts=count, creases=int(crease.sum()) // 2,
                              cut_mask=mesh.cut & (neighbours >= 0), region=regions.of_face)
    return cut, regions


def piece_names(regions: Regions, grown: list) -> list[str]:
    """R1-P01, R1-P02, R2-P01, ...: pieces numbered within their region, in the order grown."""
    counts = np.zeros(len(regions.names), dtype=np.int64)
    region_of = [int(regions.of_face[p.faces[0]]) for p in grown]
    totals = np.bincount(np.array(region_of, dtype=np.int64), minlength=len(regions.names))
    names = []
    for r in region_of:
        counts[r] += 1
        width = max(2, len(str(int(totals[r]))))
        names.append(f"{regions.names[r]}-P{counts[r]:0{width}d}")
    return names
