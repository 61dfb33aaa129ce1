"""Exact point-to-triangle and point-to-segment distances against brute force and closed forms."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from flatten_cli.distance import closest_points_on_triangles, facet_normals, points_to_segments, points_to_triangles


def _brute_force(points: np.ndarray, tri: np.ndarray) -> np.ndarray:
    p = np.repeat(points, len(tri), axis=0)
    t = np.tile(tri, (len(points), 1, 1))
    q = closest_points_on_triangles(p, t[:, 0], t[:, 1], t[:, 2])
    return np.linalg.norm(p - q, axis=1).reshape(len(points), len(tri)).min(axis=1)


def test_closest_point_is_on_the_triangle_and_nearest_of_dense_samples():
    rng = np.random.default_rng(3)
    p, a, b, c = (rng.random((200, 3)) for _ in range(4))
    q = closest_points_on_triangles(p, a, b, c)
    s = rng.random((4000, 2))
    s[s.sum(1) > 1] = 1 - s[s.sum(1) > 1]
    for k in range(0, 200, 20):
        dense = a[k] + s[:, :1] * (b[k] - a[k]) + s[:, 1:] * (c[k] - a[k])
        assert np.linalg.norm(q[k] - p[k]) <= np.linalg.norm(dense - p[k], axis=1).min() + 1e-12


@given(seed=st.integers(0, 10_000), count=st.integers(8, 120), width=st.floats(0.05, 20.0), lift=st.floats(1e-4, 2.0))
@settings(max_examples=40, deadline=None)
def test_thin_strips_of_a_band_are_measured_exactly(seed, count, width, lift):
    """Stripe-like triangles (long rulings, short edges), points on and just off the band."""
    rng = np.random.default_rng(seed)
    theta = np.linspace(0, 2 * np.pi * rng.uniform(0.2, 1.0), count)
    inner, outer = 50.0, 50.0 + width
    a = np.column_stack([inner * np.cos(theta), inner * np.sin(theta), np.zeros(count)])
    b = np.column_stack([outer * np.cos(theta), outer * np.sin(theta), np.full(count, width * 0.3)])
    tri = np.concatenate([np.stack([a[:-1], b[:-1], a[1:]], 1), np.stack([a[1:], b[:-1], b[1:]], 1)])
    r = rng.uniform(inner - 1, outer + 1, 600)
    t = rng.uniform(theta[0], theta[-1], 600)
    pts = np.column_stack([r * np.cos(t), r * np.sin(t), lift * rng.standard_normal(600)])
    np.testing.assert_allclose(points_to_triangles(pts, tri), _brute_force(pts, tri), rtol=0, atol=1e-12)


def test_random_triangles_are_measured_exactly():
    rng = np.random.default_rng(0)
    tri, pts = rng.random((300, 3, 3)), rng.random((1000, 3)) * 1.2
    np.testing.assert_allclose(points_to_triangles(pts, tri), _brute_force(pts, tri), rtol=0, atol=1e-12)


def test_points_over_a_flat_cap_are_measured_exactly():
    """A planar fan with points above and beside it: a flat set of triangles (where VTK's
    implicit distance fails)."""
    rng = np.random.default_rng(11)
    angle = np.sort(rng.uniform(0, 2 * np.pi, 60))
    rim = np.column_stack([40 * np.cos(angle), 40 * np.sin(angle), np.zeros(60)])
    tri = np.stack([np.zeros((60, 3)), rim, np.roll(rim, -1, axis=0)], axis=1)
    pts = np.column_stack([rng.uniform(-50, 50, (2000, 2)), rng.uniform(-0.05, 0.05, 2000)])
    np.testing.assert_allclose(points_to_triangles(pts, tri), _brute_force(pts, tri), rtol=0, atol=1e-12)


def test_degenerate_triangles_and_points_on_them():
    """Zero-area triangles (a pole's fan), repeated corners, and points lying on the triangles."""
    rng = np.random.default_rng(7)
    apex = np.zeros(3)
    ring = np.column_stack([np.cos(np.linspace(0, 6, 40)), np.sin(np.linspace(0, 6, 40)), np.zeros(40)])
    fan = np.stack([np.broadcast_to(apex, ring[:-1].shape), ring[:-1], ring[1:]], axis=1)
    flat = np.stack([ring[:-1], ring[:-1], ring[1:]], axis=1)  # segments
    dots = np.stack([ring, ring, ring], axis=1)  # points
    tri = np.concatenate([fan, flat, dots])
    on = fan[:, 0] * 0.2 + fan[:, 1] * 0.5 + fan[:, 2] * 0.3
    pts = np.vstack([on, rng.normal(size=(300, 3))])
    got = points_to_triangles(pts, tri)
    np.testing.assert_allclose(got, _brute_force(pts, tri), rtol=0, atol=1e-12)
    assert np.all(got[: len(on)] <= 1e-12)


def test_a_kept_search_measures_like_a_fresh_one_and_owns_its_triangles():
    from flatten_cli.distance import TriangleSearch

    rng = np.random.default_rng(3)
    tri = rng.random((400, 3, 3))
    expected_first, expected_second = (_brute_force(p, tri) for p in (rng.random((300, 3)), rng.random((50, 3)) * 3))
    rng = np.random.default_rng(3)
    search = TriangleSearch(rng.random((400, 3, 3)))
    first, second = rng.random((300, 3)), rng.random((50, 3)) * 3
    del tri  # the search holds its own copy
    np.testing.assert_allclose(search.distances(first), expected_first, rtol=0, atol=1e-12)
    np.testing.assert_allclose(search.distances(second), expected_second, rtol=0, atol=1e-12)
    assert search.distances(np.zeros((0, 3))).shape == (0,)


def test_without_the_compiled_search_libigl_measures_the_same(monkeypatch):
    """A machine without a C compiler at install: distances from libigl's AABB tree, exact too."""
    import flatten_cli.distance as distance

    monkeypatch.setattr(distance, "_nearest", None)
    rng = np.random.default_rng(5)
    tri = rng.random((300, 3, 3))
    pts = rng.normal(size=(200, 3))
    np.testing.assert_allclose(distance.points_to_triangles(pts, tri), _brute_force(pts, tri), rtol=0, atol=1e-9)
    search = distance.TriangleSearch(tri)
    np.testing.assert_allclose(search.distances(pts), _brute_force(pts, tri), rtol=0, atol=1e-9)
    assert search.distances(np.zeros((0, 3))).shape == (0,)


def test_surface_samples_reach_inside_long_triangles() -> None:
    """Vertices and centres, and inside a triangle longer than twice the spacing a lattice as fine."""
    from flatten_cli.distance import surface_samples

    v = np.array([[0.0, 0, 0], [10, 0, 0], [0, 10, 0], [0.5, 0.5, 0]])
    f = np.array([[0, 1, 2]])
    coarse = surface_samples(v, f, 100.0)
    assert len(coarse) == 4  # three corners (the unused vertex left out) and the centre
    fine = surface_samples(v, f, 1.0)
    assert len(fine) == 4 + (16 * 17 // 2 - 3)  # order 15: the longest edge, 14.1, over the spacing
    assert (fine[:, :2] >= -1e-12).all() and (fine[:, 0] + fine[:, 1] <= 10 + 1e-9).all()
    # the largest gap between a point of the triangle and the samples is about the spacing
    rng = np.random.default_rng(0)
    s = rng.random((5000, 2))
    s[s.sum(1) > 1] = 1 - s[s.sum(1) > 1]
    probe = np.column_stack([10 * s, np.zeros(len(s))])
    gap = np.linalg.norm(probe[:, None] - fine[None], axis=2).min(axis=1)
    assert gap.max() <= 1.0


def test_farthest_point_of_a_triangle_found_between_its_lattice_points() -> None:
    """A facet over three small triangles at its corners: its farthest point (5, 5), 7.07 from each,
    lies between the points of a lattice of order 3 (which find 4.71); the finer pass finds it."""
    from flatten_cli.distance import TriangleSearch, farthest_on_triangles, lattice_points

    facet = np.array([[0.0, 0, 0], [10, 0, 0], [0, 10, 0]])
    small = np.array([[0, 0, 0], [0.01, 0, 0], [0, 0.01, 0]])
    corners = np.stack([small + c for c in facet])
    search = TriangleSearch(corners)
    f = np.array([[0, 1, 2]])
    lattice = float(search.distances(lattice_points(facet, f, 3)).max())
    assert lattice < 5.0
    found = farthest_on_triangles(search, facet, f, spacing=0.2, order=3)
    assert found.shape == (1,) and 7.07 - 0.15 <= found[0] <= np.sqrt(50) + 1e-9


def test_points_to_segments_beside_beyond_and_on_a_segment_of_no_length() -> None:
    a = np.array([[0.0, 0, 0], [0, 0, 0], [1, 1, 1], [0, 0, 0]])
    b = np.array([[2.0, 0, 0], [2, 0, 0], [1, 1, 1], [0, 0, 3]])
    p = np.array([[1.0, 3, 4], [5, 4, 0], [1, 1, 2], [0, 0, 1.5]])
    assert np.allclose(points_to_segments(p, a, b), [5.0, 5.0, 1.0, 0.0])
    flat = points_to_segments(p[:, :2], a[:, :2], b[:, :2])  # the same in the plane
    assert np.allclose(flat, [3.0, 5.0, 0.0, 0.0])


def test_facet_normals_are_unit_and_zero_for_a_facet_of_no_area() -> None:
    vertices = np.array([[0.0, 0, 0], [2, 0, 0], [0, 3, 0], [4, 0, 0]])
    normals = facet_normals(vertices, np.array([[0, 1, 2], [0, 2, 1], [0, 1, 3]]))
    assert np.allclose(normals, [[0, 0, 1], [0, 0, -1], [0, 0, 0]])
