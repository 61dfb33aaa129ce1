"""Layout: rigid turns only, shelves that never overlap, clear errors when the sheet is too small."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from flatten_cli.errors import LayoutError, OptionsError
from flatten_cli.layout import DEFAULT_SHEET_WIDTH, layout_rows, offset_outline, rotate, upright_rotation
from flatten_cli.model import FlatPiece, PieceStats

STATS = PieceStats(
    v_range=(0.0, 1.0), max_deviation=0.0, mean_deviation=0.0, area_3d=1.0, area_flat=1.0,
    max_edge_strain=0.0, developability=0.0, diagonal_strain=0.0, within_tolerance=True, rulings=0,
)


def strip_piece(piece_id: str, lower: np.ndarray, upper: np.ndarray) -> FlatPiece:
    """A piece triangulated between two polylines lower, upper (m, 2) running left to right."""
    m = len(lower)
    flat = np.vstack([lower, upper])
    i = np.arange(m - 1)
    a, b, c, d = i, i + 1, m + i + 1, m + i
    triangles = np.vstack([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    outline = np.concatenate([np.arange(m), np.arange(2 * m - 1, m - 1, -1)])  # counter-clockwise
    return FlatPiece(
        id=piece_id, vertex_ids=np.arange(2 * m), flat=flat, triangles=triangles, outline=outline,
        rulings=np.stack([np.arange(m), np.arange(m) + m], 1), stats=STATS,
    )


def rectangle(piece_id: str, w: float, h: float, angle: float = 0.0, shift=(0.0, 0.0), m: int = 4):
    x = np.linspace(0.0, w, m)
    lower, upper = np.stack([x, np.zeros(m)], 1), np.stack([x, np.full(m, h)], 1)
    piece = strip_piece(piece_id, lower, upper)
    piece.flat = rotate(piece.flat, angle) + np.asarray(shift)
    return piece


def sector(piece_id: str, r0: float, dr: float, span: float, angle: float = 0.0, shift=(0.0, 0.0), m=24):
    """An annular sector: what a cone stripe unrolls to."""
    t = np.linspace(0.0, span, m)
    ring = np.stack([np.cos(t), np.sin(t)], 1)
    # outer arc first: walking it with growing angle keeps the interior on the left
    piece = strip_piece(piece_id, ring * (r0 + dr), ring * r0)
    piece.flat = rotate(piece.flat, angle) + np.asarray(shift)
    return piece


def signed_area(loop: np.ndarray) -> float:
    x, y = loop[:, 0], loop[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def outline_polygon(piece: FlatPiece) -> shapely.Polygon:
    return shapely.Polygon(piece.flat[piece.outline])


def rigid_fit(before: np.ndarray, after: np.ndarray) -> tuple[np.ndarray, float]:
    """Best rotation-or-reflection R (Kabsch, no sign fix) and the residual of after ~ before R^T + t."""
    p, q = before - before.mean(0), after - after.mean(0)
    u, _, vt = np.linalg.svd(p.T @ q)
    r = (u @ vt).T
    return r, float(np.abs(p @ r.T - q).max())


def assert_valid_layout(pieces, placed, sheet, gap):
    width, length = sheet
    scale = max(1.0, width, length)
    assert [p.id for p in placed] == [p.id for p in pieces]
    for before, after in zip(pieces, placed, strict=True):
        r, residual = rigid_fit(before.flat, after.flat)
        assert residual <= 1e-9 * scale
        assert np.linalg.det(r) == pytest.approx(1.0)  # turned, never mirrored
        assert signed_area(after.flat[after.outline]) > 0
        assert np.all(after.flat >= gap - 1e-9 * scale)
        assert np.all(after.flat[:, 0] <= width - gap + 1e-9 * scale)
        assert np.all(after.flat[:, 1] <= length - gap + 1e-9 * scale)
    polys = [outline_polygon(p) for p in placed]
    for i in range(len(polys)):
        for j in range(i + 1, len(polys)):
            assert polys[i].intersection(polys[j]).area <= 1e-9 * scale**2, (placed[i].id, placed[j].id)
            if gap > 0:
                assert polys[i].distance(polys[j]) >= gap * (1 - 1e-9)


def test_sector_fixture_is_counter_clockwise():
    piece = sector("A", 50.0, 10.0, 1.0)
    assert signed_area(piece.flat[piece.outline]) > 0
    assert outline_polygon(piece).is_valid


def test_turned_rectangle_comes_back_upright():
    piece = rectangle("S01", 120.0, 30.0, angle=1.1, shift=(-400.0, 77.0))
    (placed,), sheet = layout_rows([piece], gap=5.0, sheet_width=None, sheet_length=None)
    extent = placed.flat.max(0) - placed.flat.min(0)
    np.testing.assert_allclose(extent, [120.0, 30.0], atol=1e-9)
    np.testing.assert_allclose(placed.flat.min(0), [5.0, 5.0], atol=1e-9)
    np.testing.assert_allclose(sheet, [DEFAULT_SHEET_WIDTH, 40.0])


def test_upright_rotation_lays_long_side_along_x():
    loop = rotate(np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 2.0], [0.0, 2.0]]), 2.5)
    extent = np.ptp(rotate(loop, upright_rotation(loop)), axis=0)
    np.testing.assert_allclose(extent, [10.0, 2.0], atol=1e-12)


def test_input_is_not_modified():
    piece = rectangle("S01", 10.0, 3.0, angle=0.3, shift=(100.0, 100.0))
    flat = piece.flat.copy()
    layout_rows([piece], 5.0, None, None)
    np.testing.assert_array_equal(piece.flat, flat)


def test_rows_fill_left_to_right_then_bottom_to_top():
    pieces = [rectangle(f"S{k:02d}", 100.0, 20.0) for k in range(10)]
    placed, sheet = layout_rows(pieces, gap=5.0, sheet_width=1000.0, sheet_length=None)
    # 9 pieces of 100 + gaps fit in 1000; the tenth opens a second row
    lows = np.array([p.flat.min(0) for p in placed])
    np.testing.assert_allclose(lows[:9, 1], 5.0)
    np.testing.assert_allclose(lows[:9, 0], 5.0 + 105.0 * np.arange(9))
    np.testing.assert_allclose(lows[9], [5.0, 30.0])
    np.testing.assert_allclose(sheet, [1000.0, 55.0])


def test_tallest_pieces_first_and_small_ones_fill_rows():
    pieces = [rectangle("low", 300.0, 10.0), rectangle("high", 300.0, 50.0), rectangle("mid", 300.0, 30.0)]
    placed, sheet = layout_rows(pieces, gap=0.0, sheet_width=600.0, sheet_length=None)
    low = {p.id: p.flat.min(0) for p in placed}
    np.testing.assert_allclose(low["high"], [0.0, 0.0])
    np.testing.assert_allclose(low["mid"], [300.0, 0.0])
    np.testing.assert_allclose(low["low"], [0.0, 50.0])
    np.testing.assert_allclose(sheet, [600.0, 60.0])


def test_default_width_grows_for_a_long_piece():
    placed, sheet = layout_rows([rectangle("S01", 1500.0, 20.0, angle=0.7)], 5.0, None, None)
    np.testing.assert_allclose(sheet, [1510.0, 30.0])


def test_piece_too_long_for_the_sheet_is_turned_a_quarter():
    pieces = [rectangle("S01", 900.0, 300.0)]
    (placed,), sheet = layout_rows(pieces, gap=5.0, sheet_width=500.0, sheet_length=None)
    np.testing.assert_allclose(np.ptp(placed.flat, axis=0), [300.0, 900.0], atol=1e-9)
    assert_valid_layout(pieces, [placed], sheet, 5.0)


def test_piece_wider_than_the_sheet_is_named():
    pieces = [rectangle("S01", 100.0, 20.0), rectangle("S02", 2000.0, 600.0)]
    with pytest.raises(LayoutError, match=r"S02 is 2000 x 600"):
        layout_rows(pieces, gap=5.0, sheet_width=500.0, sheet_length=None)


def test_sheet_too_short_is_reported():
    pieces = [rectangle(f"S{k}", 400.0, 100.0) for k in range(6)]
    with pytest.raises(LayoutError, match="longer than the sheet length 300"):
        layout_rows(pieces, gap=5.0, sheet_width=1000.0, sheet_length=300.0)
    placed, sheet = layout_rows(pieces, gap=5.0, sheet_width=1000.0, sheet_length=320.0)
    np.testing.assert_allclose(sheet, [1000.0, 320.0])


@pytest.mark.parametrize("kwargs", [{"gap": -1.0}, {"sheet_width": 0.0}, {"sheet_length": -5.0}])
def test_bad_numbers_are_options_errors(kwargs):
    args = {"gap": 5.0, "sheet_width": None, "sheet_length": None, **kwargs}
    with pytest.raises(OptionsError):
        layout_rows([rectangle("S01", 10.0, 5.0)], **args)


@pytest.mark.parametrize("allowance", [1.0, 10.0])
def test_seam_allowance_keeps_the_gap_between_cut_lines(allowance):
    pieces = [rectangle(f"S{k}", 200.0, 30.0, angle=0.2 * k) for k in range(6)]
    pieces.append(sector("C1", 40.0, 30.0, 2.5))
    placed, sheet = layout_rows(pieces, 5.0, 500.0, None, seam_allowance=allowance)
    cuts = [shapely.Polygon(offset_outline(p.flat[p.outline], allowance)) for p in placed]
    for i in range(len(cuts)):
        x0, y0, x1, y1 = cuts[i].bounds
        assert x0 >= 5.0 - 1e-9 and y0 >= 5.0 - 1e-9
        assert x1 <= sheet[0] - 5.0 + 1e-9 and y1 <= sheet[1] - 5.0 + 1e-9
        for j in range(i + 1, len(cuts)):
            assert cuts[i].distance(cuts[j]) >= 5.0 - 1e-9
    assert_valid_layout(pieces, placed, sheet, 5.0 + allowance)


def test_offset_outline_of_a_square():
    square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    np.testing.assert_array_equal(offset_outline(square, 0.0), square)
    cut = offset_outline(square, 0.5)
    assert signed_area(cut) == pytest.approx(4.0)  # mitred: a 2 x 2 square, counter-clockwise


def test_notches_move_with_their_piece():
    piece = rectangle("S01", 100.0, 20.0, angle=0.4, shift=(30.0, -60.0))
    corner, far = piece.flat[0], piece.flat[3]
    piece.edges = {"notches": np.array([[corner, far]])}
    (placed,), _ = layout_rows([piece], 5.0, None, None)
    np.testing.assert_allclose(placed.edges["notches"][0], placed.flat[[0, 3]], atol=1e-9)


def test_no_pieces():
    placed, sheet = layout_rows([], 5.0, None, None)
    assert placed == []
    assert sheet.shape == (2,)


shapes = st.one_of(
    st.tuples(st.just("rect"), st.floats(1.0, 400.0), st.floats(1.0, 150.0)),
    st.tuples(st.just("sector"), st.floats(5.0, 200.0), st.floats(1.0, 80.0), st.floats(0.1, 3.0)),
)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    st.lists(st.tuples(shapes, st.floats(-math.pi, math.pi), st.floats(-1e3, 1e3)), min_size=1, max_size=10),
    st.sampled_from([0.0, 0.5, 5.0]),
    st.one_of(st.none(), st.floats(1000.0, 3000.0)),
)
def test_layout_is_rigid_and_never_overlaps(specs, gap, sheet_width):
    pieces = []
    for k, (shape, angle, offset) in enumerate(specs):
        if shape[0] == "rect":
            pieces.append(rectangle(f"S{k:02d}", shape[1], shape[2], angle, (offset, -offset)))
        else:
            pieces.append(sector(f"S{k:02d}", shape[1], shape[2], shape[3], angle, (offset, 2 * offset)))
    placed, sheet = layout_rows(pieces, gap, sheet_width, None)
    assert_valid_layout(pieces, placed, sheet, gap)
