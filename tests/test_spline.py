"""Our cubic splines against scipy.interpolate.CubicSpline (the same splines, to rounding)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import CubicSpline

from flatten_cli import spline
from flatten_cli.spline import cubic_spline


def _knots(n: int, rng: np.random.Generator) -> np.ndarray:
    return np.concatenate([[0.0], np.cumsum(0.1 + rng.random(n - 1))])


@pytest.mark.parametrize(("n", "periodic"), [(n, p) for n in (2, 3, 4, 5, 9, 60, 1500) for p in (False, True)
                                               if n >= 3 or not p])
def test_the_spline_is_scipys(n: int, periodic: bool) -> None:
    rng = np.random.default_rng(n)
    x = _knots(n, rng)
    y = np.stack([np.cos(x / 3), np.sin(x / 2), x / 5], axis=-1)[:, None, :] + 0.01 * rng.random((n, 4, 3))
    if periodic:
        y[-1] = y[0]
    t = np.linspace(x[0] - 0.5, x[-1] + 0.5, 2001)
    theirs = CubicSpline(x, y, axis=0, bc_type="periodic" if periodic else "not-a-knot")(t)
    ours = cubic_spline(x, y, periodic=periodic)(t)
    assert ours.shape == theirs.shape
    assert np.abs(ours - theirs).max() <= 1e-11 * max(1.0, float(np.abs(theirs).max()))


def test_the_thomas_path_is_the_dense_one(monkeypatch) -> None:
    """Beyond DENSE_KNOTS the system is solved by elimination: the same slopes."""
    rng = np.random.default_rng(5)
    x = _knots(300, rng)
    y = rng.random((300, 7))
    y[-1] = y[0]
    dense = [cubic_spline(x, y, periodic=p).c for p in (False, True)]
    monkeypatch.setattr(spline, "DENSE_KNOTS", 0)
    thomas = [cubic_spline(x, y, periodic=p).c for p in (False, True)]
    for a, b in zip(dense, thomas, strict=True):
        assert np.allclose(a, b, rtol=0, atol=1e-10)


def test_one_components_curve_and_a_scalar_parameter() -> None:
    x = np.linspace(0.0, 2 * np.pi, 40)
    y = np.stack([np.cos(x), np.sin(x)], axis=1)[:, :, None] * np.array([1.0, 2.0])  # (40, 2, 2)
    y[-1] = y[0]
    curve = cubic_spline(x, y, periodic=True)
    one = curve.piece((1,))
    t = np.array([0.3, 1.7, 7.0])  # 7 wraps round to 7 - 2 pi
    assert np.allclose(one(t), curve(t)[:, 1])
    assert np.allclose(curve(7.0), curve(7.0 - 2 * np.pi))
    assert curve(0.3).shape == (2, 2)
    assert np.allclose(curve(np.pi)[:, 0], [-1.0, 0.0], atol=1e-4)
