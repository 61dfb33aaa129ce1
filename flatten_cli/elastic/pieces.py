"""Elastic bands as the pipeline's flat pieces: ids, outlines, the right side up, the deviation of
each band's triangulation from the input grid (both ways, exact), and its strain figures."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..distance import TriangleSearch
from ..methods.common import grid_triangles
from ..model import FlatPiece, PieceStats
from ..options import Direction, Options
from ..surface import GridSurface
from .bands import GridBands, grid_bands
from .strain import area, strain_figures

__all__ = ["ElasticResult", "elastic_grid"]


@dataclass
class ElasticResult:
    points_3d: np.ndarray
    pieces: list[FlatPiece]
    direction: str
    details: dict[str, Any]


def _probes(tri: np.ndarray) -> np.ndarray:
    mid = 0.5 * (tri + np.roll(tri, -1, axis=1))
    return np.concatenate([tri, mid, tri.mean(axis=1, keepdims=True)], axis=1).reshape(-1, 3)


def _covered_rows(kept: np.ndarray, count: int) -> np.ndarray:
    """The input rows between a band's kept rows, in order; a band of a closed grid may run across
    its seam row (the last row, which is the first)."""
    rows = [int(kept[0])]
    for a, b in zip(kept[:-1], kept[1:], strict=True):
        step = np.arange(a + 1, b + 1) if b > a else np.concatenate([np.arange(a + 1, count), np.arange(1, b + 1)])
        rows += step.tolist()
    return np.asarray(rows, dtype=np.int64)


def _deviation(band_tri: np.ndarray, fine: np.ndarray) -> tuple[float, float]:
    """(max both ways, mean of the grid points) between a band's triangles and the rows of the
    input grid it covers (fine (r, c, 3))."""
    covered = TriangleSearch(band_tri).distances(fine.reshape(-1, 3))
    hugged = TriangleSearch(grid_triangles(fine)).distances(_probes(band_tri))
    return float(max(covered.max(), hugged.max())), float(covered.mean())


def _stats(vertices: np.ndarray, flat: np.ndarray, faces: np.ndarray, v_range: tuple[float, float],
           deviation: float, mean: float, options: Options) -> PieceStats:
    """The report figures of a piece (methods.common.piece_stats) with its strain; within when both
    its deviation and its strain are."""
    from ..methods.common import piece_stats

    grain = None if options.grain is None else np.asarray(options.grain, dtype=float)
    figures = strain_figures(vertices[faces], flat[faces], grain)
    within = deviation <= options.tolerance * (1 + 1e-9) and figures.max <= options.max_strain * (1 + 1e-9)
    stats = piece_stats(vertices, flat, faces, v_range, deviation, mean, within)
    return dataclasses.replace(stats, strain=figures.as_dict())


def elastic_grid(surface: GridSurface, options: Options,
                 caps: tuple[np.ndarray | None, np.ndarray | None] = (None, None),
                 cap_deviation: tuple[float, float] = (0.0, 0.0), samples: np.ndarray | None = None,
                 margin: float = 0.0, reference: np.ndarray | None = None) -> ElasticResult:
    """Elastic pieces of a grid (--max-strain): bands of its rows or columns (grid_bands).

    caps: the outward normals of exact planar caps closing the first and the last row (None: open);
    each cap is one more piece (C1, C2), its rim the band's row, cap_deviation its measured flatness.
    samples: the input's own points where the grid was fitted to them (scanned sections): each is
    measured to its nearest piece too, so a piece's deviation includes the fit's.
    margin: how far the grid's triangulation may lie from the smooth surface it samples (a fitted
    or sampled grid's chord error), added to each band's measured deviation from the grid.
    reference: (q, 3, 3) the triangles the grid was sampled from (a mesh): every piece is measured
    to them too.
    """
    from ..meshes.regions import planar_cap
    from ..methods.common import boundary_loop

    directions = ("v", "u") if options.direction == Direction.auto else (options.direction.value,)
    rim_area = [0.0, 0.0]
    for side, normal in enumerate(caps):
        if normal is not None:
            row = surface.points[0 if side == 0 else -1]
            rim = planar_cap(row[:-1], normal)
            rim_area[side] = area(rim.points, rim.triangles)
    result = grid_bands(surface.points, surface.closed_u, surface.closed_v, options.max_strain,
                        options.tolerance, directions, (rim_area[0], rim_area[1]))
    fine = surface.points.transpose(1, 0, 2) if result.transposed else surface.points
    params = surface.u if result.transposed else surface.v
    width = max(2, len(str(len(result.bands))))
    shapes = []  # (id, vertex ids, 3D vertices, flat, faces, v_range, deviation, mean)
    for n, band in enumerate(result.bands, start=1):
        faces, flat = band.faces, band.flat
        if result.transposed:  # the columns' parameter plane is the rows' mirrored: keep the s_u x s_v side up
            faces, flat = faces[:, [0, 2, 1]], flat * np.array([-1.0, 1.0])
        lo, hi = int(result.rows[band.first]), int(result.rows[band.last])
        deviation, mean = _deviation(band.vertices[faces], fine[_covered_rows(result.rows[band.first:band.last + 1],
                                                                               len(fine))])
        deviation += margin
        shapes.append((f"S{n:0{width}d}", band.ids.astype(np.int64), band.vertices, flat, faces,
                       (params[lo], params[hi]), deviation, mean))
    if any(not np.all(np.isfinite(b.flat)) for b in result.bands):
        from ..errors import OptionsError

        raise OptionsError(f"--max-strain {options.max_strain:g}: libigl could not flatten a band of this surface "
                           "(rows too close, or folded); try a larger -t, or exact stripes")
    nc = len(result.columns)
    for side, normal in enumerate(caps):
        if normal is None or result.transposed:
            continue
        row = 0 if side == 0 else len(result.rows) - 1
        ids = row * nc + np.arange(nc - 1)  # the rim: the band's row, its closing column left out
        cap = planar_cap(result.points[ids], normal)
        level = params[0 if side == 0 else -1]
        shapes.append((f"C{side + 1}", ids[np.arange(len(ids))], result.points[ids], cap.flat, cap.triangles,
                       (level, level), cap_deviation[side], cap_deviation[side] / 3))
    if reference is not None:
        search = TriangleSearch(reference)
        for k, shape in enumerate(shapes):
            hugged = float(search.distances(_probes(shape[2][shape[4]])).max())
            shapes[k] = (*shape[:6], max(shape[6], hugged), shape[7])
    if samples is not None and len(samples):
        near = np.column_stack([TriangleSearch(v[f]).distances(samples) for _, _, v, _, f, *_ in shapes])
        owner = np.argmin(near, axis=1)
        for k, shape in enumerate(shapes):
            own = near[owner == k, k]
            if len(own):
                shapes[k] = (*shape[:6], max(shape[6], float(own.max())), max(shape[7], float(own.mean())))
    # the flat area equals the 3D area over all pieces, caps included
    a3 = sum(area(v, f) for _, _, v, _, f, *_ in shapes)
    a2 = sum(area(flat, f) for _, _, _, flat, f, *_ in shapes)
    scale = float(np.sqrt(a3 / max(a2, 1e-300)))
    pieces = []
    for name, ids, vertices, flat, faces, v_range, deviation, mean in shapes:
        flat = flat * scale
        stats = _stats(vertices, flat, faces, v_range, deviation, mean, options)
        pieces.append(FlatPiece(name, ids, flat, faces, boundary_loop(faces, len(flat)),
                                np.zeros((0, 2), dtype=np.int64), stats))
    details = _details(result, options)
    details["common_scale"] = result.scale * scale
    return ElasticResult(result.points, pieces, "u" if result.transposed else "v", details)


def _details(result: GridBands, options: Options) -> dict[str, Any]:
    return {
        "max_strain": options.max_strain,
        "flattening": "libigl LSCM, then ARAP; seams set to equal flat lengths by a conformal map",
        "bands_of": "columns" if result.transposed else "rows",
        "grid_kept": [int(len(result.rows)), int(len(result.columns))],
        "common_scale": result.scale,
    }
