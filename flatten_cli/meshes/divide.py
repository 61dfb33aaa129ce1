"""A mesh divided into pieces of flat facets: cleaned, simplified within the tolerance, cut at
creases, and grown into exactly developable pieces (unfold.py) that meet along shared edges.

This serves any mesh: limbs, handles, holes, open boundaries, creases and noise need no special
case, because every piece is a set of the simplified mesh's own facets, unrolled edge to edge;
neighbouring pieces share the facets' vertices along their seams.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..distance import TriangleSearch
from ..errors import InputError
from ..model import FlatPiece, PieceStats
from ..options import Options
from .clean import CleanMesh, clean_mesh, edge_table
from .simplify import Simplified, lattice_points, simplify_within
from .unfold import GrownPiece, crease_edges, grow_pieces, guide_field

__all__ = ["FacetDivision", "divide_into_facets", "facet_pieces", "BAND_EDGES"]

import os
BAND_EDGES = float(os.environ.get('BAND', '1.0'))  # how far along the guide a piece reaches, in median facet edges


@dataclass
class FacetDivision:
    """The simplified facets and the pieces grown over them."""

    mesh: CleanMesh
    facets: Simplified
    pieces: list[GrownPiece]
    creases: int  # crease edges of the facets (seams by the crease angle)
    parts: int  # connected parts of the facets


def divide_into_facets(vertices: np.ndarray, faces: np.ndarray, options: Options, path: str = "") -> FacetDivision:
    """Clean, simplify within the tolerance, find creases and grow the pieces.

    vertices (n, 3), faces (t, 3): the mesh as read.
    """
    from ..slicing import mesh_components

    mesh = clean_mesh(vertices, faces)
    if len(mesh.faces) == 0:
        raise InputError(path, "no triangle of the mesh has any area")
    facets = simplify_within(mesh, options.tolerance)
    v, f = facets.vertices, facets.faces
    _, face_edges, neighbours = edge_table(f)
    del face_edges
    creases = crease_edges(v, f, neighbours, options.crease_angle)
    count, _, component = mesh_components(len(v), f)
    guide = guide_field(v, f, component)
    spread = guide.max(axis=1) - guide.min(axis=1)
    pieces = grow_pieces(v, f, neighbours, creases, guide, BAND_EDGES * float(np.quantile(spread, 0.9)))
    return FacetDivision(mesh, facets, pieces, int(creases.sum()) // 2, count)


def _stats(piece: GrownPiece, v3: np.ndarray, to_surface: np.ndarray, cover: np.ndarray, tolerance: float,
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
    return PieceStats(v_range=(level, level), max_deviation=deviation,
                      mean_deviation=float(cover.mean()) if len(cover) else 0.0, area_3d=area3, area_flat=area2,
                      max_edge_strain=strain, developability=0.0, diagonal_strain=0.0,
                      within_tolerance=deviation <= tolerance, rulings=len(piece.faces) - 1)


def _interior_edges(piece: GrownPiece) -> np.ndarray:
    """(r, 2) the edges inside the piece (its bend lines), into the piece's vertices."""
    tri = piece.triangles
    e = np.sort(np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]), axis=1)
    keys, counts = np.unique(e[:, 0] * (len(piece.vertices) + 1) + e[:, 1], return_counts=True)
    inner = keys[counts == 2]
    return np.column_stack([inner // (len(piece.vertices) + 1), inner % (len(piece.vertices) + 1)])


def facet_pieces(division: FacetDivision, options: Options, offset: int = 0,
                 prefix: str = "") -> tuple[np.ndarray, list[FlatPiece], dict[str, Any]]:
    """The division's pieces as FlatPieces, each measured both ways against the cleaned mesh.

    returns (the facets' vertices (n, 3), the pieces, the report's division block)
    """
    mesh, facets = division.mesh, division.facets
    v3, f3 = facets.vertices, facets.faces
    order = 3
    per = (order + 1) * (order + 2) // 2
    lattice = lattice_points(v3, f3, order)
    surface = TriangleSearch(mesh.vertices[mesh.faces])
    to_surface = surface.distances(lattice).reshape(len(f3), per).max(axis=1)
    # every point of the input to the facets: its distance, and the piece of the nearest facet
    probe = np.vstack([mesh.vertices, mesh.vertices[mesh.faces].mean(axis=1)])
    cover = TriangleSearch(v3[f3]).distances(probe)
    from scipy.spatial import cKDTree

    piece_of_face = np.empty(len(f3), dtype=np.int64)
    for k, piece in enumerate(division.pieces):
        piece_of_face[piece.faces] = k
    _, nearest = cKDTree(lattice).query(probe)
    piece_of_probe = piece_of_face[nearest // per]
    width = max(2, len(str(len(division.pieces))))
    pieces = []
    guide_levels = [float(k) for k in range(len(division.pieces))]
    for k, piece in enumerate(division.pieces):
        stats = _stats(piece, v3, to_surface, cover[piece_of_probe == k], options.tolerance, guide_levels[k])
        pieces.append(FlatPiece(f"{prefix}P{k + 1:0{width}d}", offset + piece.vertices, piece.flat.copy(),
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
