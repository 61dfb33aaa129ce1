"""Pieces of a mesh divided into facets (meshes/divide.py) between its style lines: the facets
split along the curves, and pieces grown (or, with --max-strain, merged) in each region without
crossing a cut. Better than cutting grown pieces afterwards (clip.py): the pieces end on the cuts
instead of being cut short by them (mug, 0.5 mm: 97 pieces against 179; 100 without cuts)."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..options import Options

__all__ = ["cut_facet_parts"]


def cut_facet_parts(data: Any, division: Any, options: Options, why: str = "") -> Any:
    """The pieces of a mesh divided into facets, grown between its style lines (a PartsResult whose
    ``cuts`` holds the report's block): the facets are split along the curves first, and no piece
    grows (or, with --max-strain, merges) across a cut."""
    from ..meshes.divide import facet_pieces
    from ..parts import PartsResult, _MeshFrame, _patch_summary
    from .curves import read_cuts
    from .regions import cut_division, piece_names

    curves = read_cuts(list(options.cuts))
    division, regions = cut_division(division, curves, options)
    grown = division.pieces
    method = "facets, grown between the style lines"
    if options.max_strain > 0:
        from ..elastic.mesh_merge import merge_pieces

        v, f = division.facets.vertices, division.facets.faces
        grown = merge_pieces(v, f, division.neighbours, division.blocked, grown, options.max_strain,
                             options.max_ease)
        method += ", exact pieces merged within the strain"
    names = piece_names(regions, grown)
    points, pieces, block = facet_pieces(division, options, grown=grown, names=names)
    block["method"] = method
    if why:
        block["why"] = why
    areas = np.zeros(len(regions.names))
    pieces_of: list[list[str]] = [[] for _ in regions.names]
    for piece, grown_piece in zip(pieces, grown, strict=True):
        r = int(regions.of_face[grown_piece.faces[0]])
        areas[r] += piece.stats.area_3d
        pieces_of[r].append(piece.id)
    cuts = regions.block(areas, pieces_of)

    def patch(report: dict[str, Any]) -> None:
        summary = _patch_summary(report, data, block)
        if report["surface"].get("area") is None:
            report["surface"]["area"] = float(summary["area_3d"])

    return PartsResult(points, pieces, [], _MeshFrame(points[:, None, :]), "facets", 0.0, patch,
                       all(p.stats.within_tolerance for p in pieces), cuts, regions.lines)
