"""The smoothing of stacked sections: one natural cubic smoothing spline per grid column."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import make_smoothing_spline

import flatten_cli.meshes.section_stack as section_stack
from flatten_cli.meshes.section_stack import smoothing_splines


def _columns(seed: int = 0, n: int = 37, m: int = 12) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    x = np.cumsum(rng.random(n) + 0.5)
    return x, np.sin(x[:, None] * rng.random(m) * 0.3) + 0.01 * rng.standard_normal((n, m))


def test_straight_lines_are_not_moved() -> None:
    x, _ = _columns()
    lines = np.column_stack([2.0 * x - 1.0, -0.5 * x, np.full_like(x, 3.0)])
    np.testing.assert_allclose(smoothing_splines(x, lines), lines, atol=1e-9)


def test_a_given_weight_is_scipys_smoothing_spline(monkeypatch: pytest.MonkeyPatch) -> None:
    x, y = _columns()
    lam = 0.7
    monkeypatch.setattr(section_stack, "LAMBDA_STEPS", np.array([np.log10(lam / np.mean(np.diff(x)) ** 3)]))
    expected = np.column_stack([make_smoothing_spline(x, y[:, k], lam=lam)(x) for k in range(y.shape[1])])
    np.testing.assert_allclose(smoothing_splines(x, y), expected, atol=1e-10)


def test_cross_validation_removes_noise() -> None:
    rng = np.random.default_rng(3)
    x = np.linspace(0.0, 10.0, 41)
    clean = np.column_stack([np.sin(x), np.cos(0.5 * x)])
    noisy = clean + 0.05 * rng.standard_normal(clean.shape)
    smoothed = smoothing_splines(x, noisy)
    assert np.abs(smoothed - clean).mean() < 0.6 * np.abs(noisy - clean).mean()
