"""Stripes and their unrolling against closed forms: cylinder, cone frustum, sphere bands."""

from __future__ import annotations

import numpy as np
import pytest

from flatten_cli.options import Direction, Metric, Options, Split, StripeSettings
from flatten_cli.pieces import stripe_pieces
from flatten_cli.stripes import StripeBuilder, approximate
from flatten_cli.striping import flatten_surface
from flatten_cli.surface import GridSurface

from .surfaces import cone_frustum, cylinder, sphere


def _fit_circle(p: np.ndarray) -> tuple[np.ndarray, float]:
    m = np.column_stack([2 * p[:, 0], 2 * p[:, 1], np.ones(len(p))])
    sol = np.linalg.lstsq(m, (p**2).sum(1), rcond=None)[0]
    centre = sol[:2]
    return centre, float(np.sqrt(sol[2] + centre @ centre))


def test_cylinder_is_one_stripe_unrolling_to_a_rectangle():
    r, h = 50.0, 200.0
    surface = GridSurface(cylinder(r, h))
    stripes, direction = flatten_surface(surface, Options(tolerance=0.1))
    assert direction == "v" and len(stripes) == 1
    (piece,) = stripe_pieces(stripes[0], 0.1)
    flat = piece.flat
    na = len(stripes[0].lower.points)
    bottom, top = flat[:na], flat[na:]
    # Rulings are the generators u' = u: every ruling is h long and perpendicular to the edges.
    assert np.allclose(np.linalg.norm(top - bottom, axis=1), h, rtol=1e-12)
    assert np.allclose(bottom[:, 1], 0.0, atol=1e-9) and np.allclose(top[:, 1], h, atol=1e-9)
    width = np.ptp(bottom[:, 0])
    polygon = stripes[0].lower.length  # the directrix polygon inscribed in the circle
    assert width == pytest.approx(polygon, rel=1e-12)
    assert width == pytest.approx(2 * np.pi * r, rel=2e-4)
    assert piece.stats.area_flat == pytest.approx(2 * np.pi * r * h, rel=2e-4)
    assert piece.stats.max_deviation <= 0.1


def test_cone_frustum_unrolls_to_an_annular_sector():
    alpha, s1, s2 = np.radians(30.0), 60.0, 160.0
    surface = GridSurface(cone_frustum(alpha, s1, s2))
    stripes, direction = flatten_surface(surface, Options(tolerance=0.1, direction=Direction.v))
    assert len(stripes) == 1
    (piece,) = stripe_pieces(stripes[0], 0.1)
    na = len(stripes[0].lower.points)
    inner, outer = piece.flat[:na], piece.flat[na:]
    centre, r_in = _fit_circle(inner)
    r_out = np.linalg.norm(outer - centre, axis=1)
    assert r_in == pytest.approx(s1, rel=1e-6)
    assert np.allclose(r_out, s2, rtol=1e-6)
    angle = np.unwrap(np.arctan2(*(inner - centre).T[::-1]))
    sector = abs(angle[-1] - angle[0])
    # The polygon's angle: each chord subtends 2 asin(c / 2 s1) on the flat circle.
    chords = np.linalg.norm(np.diff(stripes[0].lower.points, axis=0), axis=1)
    assert sector == pytest.approx(np.sum(2 * np.arcsin(chords / (2 * s1))), rel=1e-6)
    assert sector == pytest.approx(2 * np.pi * np.sin(alpha), rel=1e-3)


@pytest.mark.parametrize("phi1, phi2", [(30.0, 50.0), (-10.0, 10.0), (60.0, 75.0)])
def test_sphere_band_deviates_by_the_sagitta(phi1, phi2):
    radius = 100.0
    pts, lon, lat = sphere(radius, nu=361, nv=181)
    builder = StripeBuilder(GridSurface(pts, lon, lat), 0.01, StripeSettings())
    stripe = builder.build(np.radians(phi1), np.radians(phi2))
    sagitta = radius * (1 - np.cos(np.radians(phi2 - phi1) / 2))
    assert stripe.max_deviation == pytest.approx(sagitta, rel=0.02)
    assert stripe.max_deviation >= sagitta * (1 - 1e-3)  # never below the true maximum gap
    # the rulings of a latitude band are its meridians: developable to round-off
    assert stripe.rulings.developability < 1e-9


def test_sphere_band_unrolls_to_the_cone_through_both_circles():
    radius = 100.0
    pts, lon, lat = sphere(radius, nu=361, nv=181)
    builder = StripeBuilder(GridSurface(pts, lon, lat), 0.1, StripeSettings())
    (piece,) = stripe_pieces(builder.build(np.radians(30.0), np.radians(50.0)), 0.1)
    na = len(builder.directrix(np.radians(30.0)).points)
    centre, r_lower = _fit_circle(piece.flat[:na])
    r_upper = np.linalg.norm(piece.flat[na:] - centre, axis=1).mean()
    assert r_lower == pytest.approx(134.7296, abs=1e-3)
    assert r_upper == pytest.approx(100.0000, abs=1e-3)


def test_sphere_stripe_counts_match_the_latitude_band_optimum():
    pts, lon, lat = sphere(100.0, nu=181, nv=91)
    surface = GridSurface(pts, lon, lat)
    adaptive = approximate(surface, 1.0, Metric.max, Split.adaptive, StripeSettings())
    midpoint = approximate(surface, 1.0, Metric.max, Split.midpoint, StripeSettings())
    assert adaptive is not None and midpoint is not None
    assert len(adaptive) == 12  # ceil(pi / (2 arccos(1 - 1/100)))
    assert len(midpoint) == 16  # bisection gives powers of two
    assert max(s.max_deviation for s in adaptive) <= 1.0
    # the stripes tile the parameter range without gaps
    edges = np.array([s.v_range for s in adaptive])
    assert np.allclose(edges[1:, 0], edges[:-1, 1])
    assert edges[0, 0] == lat[0] and edges[-1, 1] == lat[-1]


def test_a_band_whose_image_would_overlap_itself_is_cut_along_rulings():
    """A flat annulus unrolls onto itself: a full turn of 2 pi, so its cut edges would touch."""
    import shapely

    theta = np.linspace(0, 2 * np.pi, 181)
    radius = np.linspace(50.0, 100.0, 3)
    tt, rr = np.meshgrid(theta, radius)
    surface = GridSurface(np.stack([rr * np.cos(tt), rr * np.sin(tt), np.zeros_like(tt)], axis=-1))
    stripes, _ = flatten_surface(surface, Options(tolerance=0.1, direction=Direction.v))
    assert len(stripes) == 1
    pieces = stripe_pieces(stripes[0], 0.1)
    assert len(pieces) >= 2
    for piece in pieces:
        assert shapely.is_simple(shapely.linearrings(piece.flat[piece.outline]))
    area = sum(p.stats.area_flat for p in pieces)
    assert area == pytest.approx(sum(p.stats.area_3d for p in pieces), rel=1e-12)
    assert area == pytest.approx(np.pi * (100.0**2 - 50.0**2), rel=1e-3)


@pytest.mark.parametrize("radius,tolerance", [(100.0, 0.5), (100.0, 0.1), (50.0, 0.5)])
def test_stripe_estimate_integrates_the_sagitta_along_the_meridian(radius, tolerance):
    from flatten_cli.curvature import stripe_estimate

    pts, _, _ = sphere(radius)
    # stripes of width w = sqrt(8 R tol) along a meridian of length pi R
    expected = np.pi * radius / np.sqrt(8 * radius * tolerance)
    assert stripe_estimate(pts, tolerance) == pytest.approx(expected, abs=1.0)
    # a cylinder is one stripe along its rulings, and a closed form across them: 2 pi R / sqrt(8 R tol)
    c = cylinder(radius)
    assert stripe_estimate(c, tolerance) == 1
    across = 2 * np.pi * radius / np.sqrt(8 * radius * tolerance)
    assert stripe_estimate(c.transpose(1, 0, 2), tolerance) == pytest.approx(across, abs=1.0)
