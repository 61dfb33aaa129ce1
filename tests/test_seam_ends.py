"""Outlines cut short near junctions: the new points lie on the edges (in 3D and flat), pieces
sharing an edge get the same points, and nothing else changes."""

from __future__ import annotations

import numpy as np
import pytest

from flatten_cli.meshes.seams import REFINED_SHARE, refine_near_junctions
from flatten_cli.model import FlatPiece, PieceStats

STATS = PieceStats((0.0, 1.0), 0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0, True, 0)


def square(name: str, ids: list[int], points: np.ndarray) -> FlatPiece:
    """A piece of two triangles over four points (counter-clockwise), laid flat as they are in z = 0."""
    return FlatPiece(name, np.array(ids), points[ids, :2].copy(), np.array([[0, 1, 2], [0, 2, 3]]),
                     np.arange(4), np.zeros((0, 2), dtype=np.int64), STATS)


def test_edges_near_a_junction_are_cut_short_and_nothing_moves() -> None:
    # A = [0,1]x[0,1] and B = [1,2]x[0,1] share the edge x = 1; C = [0,2]x[1,2] lies on top of both,
    # its lower side one edge: the shared edge of A and B ends on C's side, a junction at (1, 1)
    points = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [2, 0, 0], [2, 1, 0], [2, 2, 0], [0, 2, 0]], float)
    pieces = [square("A", [0, 1, 2, 3], points), square("B", [1, 4, 5, 2], points), square("C", [3, 5, 6, 7], points)]
    tolerance = 0.1
    table, refined = refine_near_junctions(points, pieces, tolerance)
    np.testing.assert_array_equal(table[: len(points)], points)
    a, b, c = refined
    # the part of x = 1 within a tolerance of C is cut into edges of at most REFINED_SHARE * tolerance
    on_a = table[a.vertex_ids[a.outline]]
    between = on_a[(on_a[:, 0] == 1.0) & (on_a[:, 1] > 0) & (on_a[:, 1] < 1)]
    assert len(between) == pytest.approx(1 / REFINED_SHARE, abs=1)
    assert between[:, 1].min() == pytest.approx(1 - tolerance, abs=1e-6)
    # A and B have the same points on their shared edge, by the same ids
    fresh = np.arange(len(points), len(table))
    on_shared = fresh[(table[fresh, 0] == 1.0) & (table[fresh, 1] < 1)]
    assert set(on_shared.tolist()) <= set(a.vertex_ids.tolist()) & set(b.vertex_ids.tolist())
    for piece, before in zip(refined, pieces, strict=True):
        flat, tri = piece.flat, piece.triangles
        p3 = table[piece.vertex_ids]
        for i, j in ((0, 1), (1, 2), (2, 0)):  # every edge keeps its length, the plane is the piece's own
            np.testing.assert_allclose(np.linalg.norm(flat[tri[:, i]] - flat[tri[:, j]], axis=1),
                                       np.linalg.norm(p3[tri[:, i]] - p3[tri[:, j]], axis=1), atol=1e-12)
        e1, e2 = flat[tri[:, 1]] - flat[tri[:, 0]], flat[tri[:, 2]] - flat[tri[:, 0]]
        signed = 0.5 * (e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
        assert (signed > 0).all() and signed.sum() == pytest.approx(1.0 if piece.id != "C" else 2.0)
        loop = flat[piece.outline]
        perimeter = np.linalg.norm(np.roll(loop, -1, axis=0) - loop, axis=1).sum()
        assert perimeter == pytest.approx(4.0 if piece.id != "C" else 6.0)
        assert len(piece.outline) >= len(before.outline)
    # C's outline is cut only beside the points where it meets A and B (at (1, 1) inside, at (0, 1)
    # and (2, 1) on the outside), within a tolerance of them: where it lies on theirs, it is left as is
    extra = table[c.vertex_ids[4:]]
    meets = np.array([[0.0, 1.0, 0.0], [1.0, 1.0, 0.0], [2.0, 1.0, 0.0]])
    assert len(extra) and (np.linalg.norm(extra[:, None] - meets[None], axis=2).min(axis=1) <= tolerance + 1e-9).all()


def test_pieces_far_apart_are_left_alone() -> None:
    points = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [5, 0, 0], [6, 0, 0], [6, 1, 0], [5, 1, 0]], float)
    pieces = [square("A", [0, 1, 2, 3], points), square("B", [4, 5, 6, 7], points)]
    table, refined = refine_near_junctions(points, pieces, 0.5)
    assert table is points and all(r is p for r, p in zip(refined, pieces, strict=True))
