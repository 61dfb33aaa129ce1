"""Elastic bands as the pipeline's flat pieces: ids, outlines, the right side up, the deviation of
each band's triangulation from the input grid (both ways, exact), and its strain figures."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..distance import TriangleSearch
from ..model import FlatPiece, PieceStats
from ..options import Direction, Options
from ..surface import GridSurface
from .bands import GridBands, _grid_triangles, grid_bands
from .strain import strain_figures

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


def _deviation(band_tri: np.ndarray, fine: np.ndarray) -> tuple[float, float]:
    """(max both ways, mean of the grid points) between a band's triangles and the rows of the
    input grid it covers (fine (r, c, 3))."""
    covered = TriangleSearch(band_tri).distances(fine.reshape(-1, 3))
    hugged = TriangleSearch(_grid_triangles(fine)).distances(_probes(band_tri))
    return float(max(covered.max(), hugged.max())), float(covered.mean())


def elastic_grid(surface: GridSurface, options: Options) -> ElasticResult:
    """Elastic pieces of a grid (--max-strain): bands of its rows or columns (grid_bands)."""
    from ..methods.common import boundary_loop

    directions = ("v", "u") if options.direction == Direction.auto else (options.direction.value,)
    result = grid_bands(surface.points, surface.closed_u, surface.closed_v, options.max_strain,
                        options.tolerance, directions)
    fine = surface.points.transpose(1, 0, 2) if result.transposed else surface.points
    params = surface.u if result.transposed else surface.v
    grain = None if options.grain is None else np.asarray(options.grain, dtype=float)
    width = max(2, len(str(len(result.bands))))
    pieces = []
    for n, band in enumerate(result.bands, start=1):
        faces, flat = band.faces, band.flat
        if result.transposed:  # the columns' parameter plane is the rows' mirrored: keep the s_u x s_v side up
            faces, flat = faces[:, [0, 2, 1]], flat * np.array([-1.0, 1.0])
        t3, t2 = band.vertices[faces], flat[faces]
        lo, hi = int(result.rows[band.first]), int(result.rows[band.last])
        # the input rows the band covers (a band of a closed grid may run across its seam row)
        covered = (np.arange(lo, hi + 1) if hi >= lo
                   else np.concatenate([np.arange(lo, len(fine)), np.arange(1, hi + 1)]))
        deviation, mean = _deviation(t3, fine[covered])
        figures = strain_figures(t3, t2, grain)
        a3 = float(0.5 * np.linalg.norm(np.cross(t3[:, 1] - t3[:, 0], t3[:, 2] - t3[:, 0]), axis=1).sum())
        e1, e2 = t2[:, 1] - t2[:, 0], t2[:, 2] - t2[:, 0]
        a2 = float(np.abs(0.5 * (e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])).sum())
        l3 = np.linalg.norm(t3 - np.roll(t3, -1, axis=1), axis=2)
        l2 = np.linalg.norm(t2 - np.roll(t2, -1, axis=1), axis=2)
        edge = float(np.max(np.abs(l2 - l3) / np.maximum(l3, 1e-300)))
        within = deviation <= options.tolerance * (1 + 1e-9) and figures.max <= options.max_strain * (1 + 1e-9)
        stats = PieceStats(
            v_range=(float(params[lo]), float(params[hi])), max_deviation=deviation, mean_deviation=mean,
            area_3d=a3, area_flat=a2, max_edge_strain=edge, developability=0.0, diagonal_strain=0.0,
            within_tolerance=bool(within), rulings=0, strain=figures.as_dict(),
        )
        pieces.append(FlatPiece(f"S{n:0{width}d}", band.ids.astype(np.int64), flat, faces,
                                boundary_loop(faces, len(flat)), np.zeros((0, 2), dtype=np.int64), stats))
    details = _details(result, options)
    return ElasticResult(result.points, pieces, "u" if result.transposed else "v", details)


def _details(result: GridBands, options: Options) -> dict[str, Any]:
    return {
        "max_strain": options.max_strain,
        "flattening": "libigl LSCM, then ARAP; seams set to equal flat lengths by a conformal map",
        "bands_of": "columns" if result.transposed else "rows",
        "grid_kept": [int(len(result.rows)), int(len(result.columns))],
        "common_scale": result.scale,
    }
