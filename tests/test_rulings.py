"""The ruling dynamic program and the exact unrolling: optimality and invariants."""

from __future__ import annotations

import itertools

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from flatten_cli.rulings import _shortest_path, optimal_correspondence
from flatten_cli.surface import Directrix
from flatten_cli.unroll import strip_triangles, unroll_strip


def _brute_force(cost: np.ndarray) -> float:
    m, n = cost.shape
    best = np.inf
    for downs in itertools.combinations(range(m + n - 2), m - 1):
        i = j = 0
        total = cost[0, 0]
        for step in range(m + n - 2):
            if step in downs:
                i += 1
            else:
                j += 1
            total += cost[i, j]
        best = min(best, total)
    return best


@given(st.integers(2, 5), st.integers(2, 5), st.integers(0, 10_000))
@settings(max_examples=60, deadline=None)
def test_shortest_path_is_the_global_optimum(m, n, seed):
    cost = np.random.default_rng(seed).random((m, n))
    path = _shortest_path(cost)
    assert path[0].tolist() == [0, 0] and path[-1].tolist() == [m - 1, n - 1]
    steps = np.diff(path, axis=0)
    assert np.all(steps.sum(axis=1) == 1) and np.all(steps >= 0)  # monotone: rulings never cross
    assert cost[path[:, 0], path[:, 1]].sum() == np.float64(_brute_force(cost)) or np.isclose(
        cost[path[:, 0], path[:, 1]].sum(), _brute_force(cost))


def _wavy_curve(rng: np.random.Generator, count: int, z: float) -> np.ndarray:
    t = np.linspace(0, 1, count)
    a = rng.normal(size=(3, 3)) * 0.3
    x = 100 * t
    y = 10 * np.sin(2 * np.pi * (a[0, 0] * t + a[0, 1])) + a[0, 2] * 20 * t
    zz = z + 5 * np.sin(2 * np.pi * (a[1, 0] * t + a[1, 1])) * a[1, 2]
    return np.column_stack([x, y, zz])


@given(st.integers(3, 60), st.integers(3, 60), st.integers(0, 10_000), st.floats(5.0, 60.0))
@settings(max_examples=60, deadline=None)
def test_unrolling_keeps_every_edge_and_never_folds(m, n, seed, gap):
    rng = np.random.default_rng(seed)
    a, b = _wavy_curve(rng, m, 0.0), _wavy_curve(rng, n, gap)
    c1 = Directrix(0.0, a, np.linspace(0, 1, m), False)
    c2 = Directrix(1.0, b, np.linspace(0, 1, n), False)
    path = optimal_correspondence(c1, c2, 0.02, 0.25).path
    flat = unroll_strip(a, b, path)
    tri, _ = strip_triangles(path, m)
    pts = np.vstack([a, b])
    for p, q in ((0, 1), (1, 2), (2, 0)):
        l3 = np.linalg.norm(pts[tri[:, p]] - pts[tri[:, q]], axis=1)
        l2 = np.linalg.norm(flat[tri[:, p]] - flat[tri[:, q]], axis=1)
        assert np.all(np.abs(l2 - l3) <= 1e-9 * np.maximum(l3, 1.0))
    f = flat[tri]
    e1, e2 = f[:, 1] - f[:, 0], f[:, 2] - f[:, 0]
    area = 0.5 * (e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
    assert np.all(area >= -1e-9 * np.abs(area).max())  # every triangle keeps its orientation


def _loop(radius: float, height: float, count: int, start: float) -> Directrix:
    t = np.linspace(0.0, 2 * np.pi, count) + start
    wavy = radius * np.sin(t) * (1 + 0.1 * np.sin(3 * t))
    points = np.column_stack([radius * np.cos(t), wavy, np.full(count, height)])
    return Directrix(height, points, np.linspace(0.0, 1.0, count), True)


def test_long_loops_starting_apart_are_matched_as_the_whole_search_matches_them(monkeypatch) -> None:
    # two loops of 900 and 811 points whose starts lie 70 degrees apart: the best rulings run along a
    # shifted diagonal, outside the plain search's band, which then searched all 900 x 811 cells
    import flatten_cli.rulings as rulings

    c1, c2 = _loop(50.0, 0.0, 900, 0.0), _loop(45.0, 10.0, 811, 1.2)
    assert len(c1.points) * len(c2.points) > rulings.COARSE_CELLS
    m, n = len(c1.points), len(c2.points)
    whole = rulings._banded_path(c1, c2, 0.01, *rulings._diagonal_band(m, n, n))
    searches = []
    banded = rulings._banded_path
    half_width = lambda lo, hi: int((hi - lo).max()) // 2  # noqa: E731
    monkeypatch.setattr(rulings, "_banded_path", lambda *a: searches.append(half_width(a[3], a[4])) or banded(*a))
    guided = rulings._guided_path(c1, c2, 0.01)

    def residual(path: np.ndarray) -> float:
        i, j = path[:, 0], path[:, 1]
        return float(rulings.developability_sine(c1.points[i], c1.tangents()[i], c2.points[j], c2.tangents()[j]).sum())

    assert residual(guided) <= residual(whole) * (1 + 1e-9)
    assert max(searches) < len(c2.points) // 4  # no search of the whole grid
