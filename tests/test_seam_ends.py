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


def _edge_lengths_kept(points: np.ndarray, piece: FlatPiece) -> None:
    """Every edge of the piece as long flat as in 3D."""
    t = np.asarray(piece.triangles)
    for i, j in ((0, 1), (1, 2), (2, 0)):
        flat = np.linalg.norm(piece.flat[t[:, i]] - piece.flat[t[:, j]], axis=1)
        space = np.linalg.norm(points[piece.vertex_ids[t[:, i]]] - points[piece.vertex_ids[t[:, j]]], axis=1)
        np.testing.assert_allclose(flat, space, atol=1e-12)


def laid(name: str, ids: list[int], points: np.ndarray, frame: np.ndarray) -> FlatPiece:
    """A planar quad over four points, laid flat in the frame's two axes (2, 3) (from its first corner)."""
    flat = (points[ids] - points[ids[0]]) @ frame.T
    return FlatPiece(name, np.array(ids), flat, np.array([[0, 1, 2], [0, 2, 3]]), np.arange(4),
                     np.zeros((0, 2), dtype=np.int64), STATS)


@pytest.mark.parametrize("crossing", ["a thin wall's two sheets", "two shells running into each other"])
def test_boundaries_passing_each_other_measure_alike_on_both_sides(crossing: str) -> None:
    """A's lower side runs through the middle of B's side (0.01 above it, or through it at a right
    angle), which it does not border: a seam check by proximity took A's whole side (10) for a seam
    with B, and nothing of B. Cut short there, both sides measure (nearly) the same; the seam of A
    with its true neighbour C stays sewn vertex for vertex, at its full length."""
    from flatten_cli.meshes.flatten import _even_seams, _seam_table

    xy = np.array([[1.0, 0, 0], [0, 1, 0]])
    if crossing == "a thin wall's two sheets":
        b = [(5, -3, 0.01), (17, -3, 0.01), (17, 7, 0.01), (5, 7, 0.01)]
        b_frame = xy
    else:
        b = [(5, 0, -3), (5, 8, -3), (5, 8, 3), (5, 0, 3)]
        b_frame = np.array([[0, 1.0, 0], [0, 0, 1]])
    points = np.array([(0, 0, 0), (10, 0, 0), (10, 10, 0), (0, 10, 0), *b, (-10, 0, 0), (-10, 10, 0)], float)
    pieces = [laid("A", [0, 1, 2, 3], points, xy), laid("B", [4, 5, 6, 7], points, b_frame),
              laid("C", [8, 0, 3, 9], points, xy)]
    tolerance = 1.0
    before = _seam_table(points, pieces, tolerance)
    assert before[(0, 1)] == pytest.approx(10.0) and before.get((1, 0), 0.0) < 6.5
    table, evened, _ = _even_seams(points, pieces, tolerance)
    after = _seam_table(table, evened, tolerance)
    assert abs(after.get((0, 1), 0.0) - after.get((1, 0), 0.0)) < 0.05
    assert after.get((0, 1), 0.0) < 0.5  # what truly runs within reach: a few short edges
    np.testing.assert_array_equal(table[: len(points)], points)
    for piece in evened:
        _edge_lengths_kept(table, piece)
        outline = table[piece.vertex_ids[piece.outline]]
        assert np.linalg.norm(np.roll(outline, -1, axis=0) - outline, axis=1).min() > 1e-6 * tolerance
    # the new points lie on the old edges
    for old, new in zip(pieces, evened, strict=True):
        corners = points[old.vertex_ids]
        for p in table[new.vertex_ids]:
            gaps = [np.linalg.norm(np.cross(p - corners[k], corners[(k + 1) % 4] - corners[k]))
                    / np.linalg.norm(corners[(k + 1) % 4] - corners[k]) for k in range(4)]
            assert min(gaps) < 1e-9
    assert after[(0, 2)] == pytest.approx(10.0) and after[(2, 0)] == pytest.approx(10.0)
    a_side = {int(i) for i in evened[0].vertex_ids if abs(table[i, 0]) < 1e-12}
    c_side = {int(i) for i in evened[2].vertex_ids if abs(table[i, 0]) < 1e-12}
    assert a_side == c_side


def test_slivers_along_a_neighbour_are_dropped_and_lone_ones_kept() -> None:
    """A strip 10 long and 0.0005 wide on a square's side (degenerate triangles along a thin edge): a
    seam check by proximity counts that side twice for it; the strip covers nothing the square does
    not, so it goes, and the pieces are renamed in order. The same strip far from every other piece
    is the only cover of its place: it stays."""
    import dataclasses

    from flatten_cli.meshes.flatten import _without_slivers

    xy = np.array([[1.0, 0, 0], [0, 1, 0]])
    for far, kept in ((0.0, ["P01"]), (5.0, ["P01", "P02"])):
        points = np.array([(0, 0, 0), (10, 0, 0), (10, 10, 0), (0, 10, 0),
                           (0, -0.0005 - far, 0), (10, -0.0005 - far, 0), (10, -far, 0), (0, -far, 0)], float)
        strip = laid("P01", [4, 5, 6, 7], points, xy)
        square = laid("P02", [0, 1, 2, 3], points, xy)
        square = dataclasses.replace(square, stats=dataclasses.replace(STATS, area_flat=100.0))
        strip = dataclasses.replace(strip, stats=dataclasses.replace(STATS, area_flat=0.005))
        pieces, dropped = _without_slivers(points, [strip, square], tolerance=1.0)
        assert [p.id for p in pieces] == kept and dropped == 2 - len(kept)
        assert pieces[-1].vertex_ids.tolist() == [0, 1, 2, 3]  # the square, last, named in order


def test_a_sliver_along_a_faces_rim_is_dropped() -> None:
    """The strip 5 below the square is a sliver of a STEP face whose rim runs along it (its neighbour
    beyond): measured to the rim too, it lies within a seam's reach of what is there, so it goes."""
    import dataclasses

    from flatten_cli.meshes.divide import slivers

    xy = np.array([[1.0, 0, 0], [0, 1, 0]])
    points = np.array([(0, 0, 0), (10, 0, 0), (10, 10, 0), (0, 10, 0),
                       (0, -5.0005, 0), (10, -5.0005, 0), (10, -5, 0), (0, -5, 0)], float)
    strip = dataclasses.replace(laid("P01", [4, 5, 6, 7], points, xy),
                                stats=dataclasses.replace(STATS, area_flat=0.005))
    square = dataclasses.replace(laid("P02", [0, 1, 2, 3], points, xy),
                                 stats=dataclasses.replace(STATS, area_flat=100.0))
    rim = np.array([[(0, -5.0003, 0), (10, -5.0003, 0)]], float)
    assert slivers(points, [strip, square], 0.05) == set()
    assert slivers(points, [strip, square], 0.05, rim=rim) == {0}


def test_outlines_parting_at_a_shared_corner_measure_alike_once_cut_there() -> None:
    """A lies flat, B stands up from A's corner at the origin, touching it there only. A's short edge
    at that corner (0.15, under two seam reaches of 0.1) lies within reach of B's corner by its
    midpoint, so a seam check counts it for B, and nothing of B for A. B's edge there, cut 0.15
    from the corner, counts the same for A; nothing moves."""
    from flatten_cli.meshes.flatten import _seam_excess, _seam_table
    from flatten_cli.meshes.seams import cut_at_corners

    points = np.array([(0, 0, 0), (0.15, 0, 0), (10, 0, 0), (10, 10, 0), (0, 10, 0),
                       (0, -10, 0), (0, -10, 10), (0, 0, 10)], float)
    a = FlatPiece("A", np.arange(5), points[:5, :2].copy(), np.array([[3, 4, 0], [3, 0, 1], [3, 1, 2]]),
                  np.arange(5), np.zeros((0, 2), dtype=np.int64), STATS)
    b = laid("B", [0, 5, 6, 7], points, np.array([[0, -1.0, 0], [0, 0, 1]]))
    tolerance = 2.0  # a seam's reach: 0.1
    before = _seam_table(points, [a, b], tolerance)
    assert before.get((0, 1)) == pytest.approx(0.15) and before.get((1, 0), 0.0) == 0.0
    assert _seam_excess(before)
    table, (a2, b2) = cut_at_corners(points, [a, b], [(0, 1, 0.15)], reach=0.1)
    after = _seam_table(table, [a2, b2], tolerance)
    assert after[(0, 1)] == pytest.approx(0.15) and after[(1, 0)] == pytest.approx(0.15)
    assert not _seam_excess(after)
    np.testing.assert_array_equal(table[: len(points)], points)
    assert a2 is a and len(b2.outline) == 5
    new = table[b2.vertex_ids[b2.outline]][~np.isin(b2.vertex_ids[b2.outline], b.vertex_ids)]
    assert np.linalg.norm(new, axis=1) == pytest.approx([0.15])  # on B's edge, 0.15 from the corner
    _edge_lengths_kept(table, b2)
