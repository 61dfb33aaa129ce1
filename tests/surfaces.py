"""Closed-form test surfaces as (nv, nu, 3) grids: rows along v, columns along u."""

from __future__ import annotations

import numpy as np


def sphere(radius: float = 100.0, nu: int = 181, nv: int = 91) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    lon = np.linspace(0, 2 * np.pi, nu)
    lat = np.linspace(-np.pi / 2, np.pi / 2, nv)
    lo, la = np.meshgrid(lon, lat)
    pts = radius * np.stack([np.cos(la) * np.cos(lo), np.cos(la) * np.sin(lo), np.sin(la)], axis=-1)
    return pts, lon, lat


def cylinder(radius: float = 50.0, height: float = 200.0, nu: int = 121, nv: int = 11) -> np.ndarray:
    t = np.linspace(0, 2 * np.pi, nu)
    z = np.linspace(0, height, nv)
    tt, zz = np.meshgrid(t, z)
    return np.stack([radius * np.cos(tt), radius * np.sin(tt), zz], axis=-1)


def cone_frustum(alpha: float, s1: float, s2: float, nu: int = 121, nv: int = 11) -> np.ndarray:
    """Cone of half-angle alpha (from the axis), slant distances s1 < s2 from the apex."""
    t = np.linspace(0, 2 * np.pi, nu)
    s = np.linspace(s1, s2, nv)
    tt, ss = np.meshgrid(t, s)
    r = ss * np.sin(alpha)
    return np.stack([r * np.cos(tt), r * np.sin(tt), ss * np.cos(alpha)], axis=-1)
