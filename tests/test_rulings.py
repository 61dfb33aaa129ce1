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
