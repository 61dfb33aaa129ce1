"""Principal stretches of the map taking each flat triangle onto its 3D triangle: the figures a
pattern maker reads (1.03: the material is stretched by 3 % there when the piece is put on)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["StrainFigures", "StrainMeter", "area", "principal_stretches", "triangle_strain", "strain_figures",
           "grain_strain"]


def area(points: np.ndarray, faces: np.ndarray) -> float:
    """The total area of triangles faces (t, 3) over points (n, 3) in 3D, or (n, 2) flat (unsigned)."""
    from ..methods.common import areas_3d, signed_areas

    return float(areas_3d(points, faces).sum() if points.shape[1] == 3 else np.abs(signed_areas(points, faces)).sum())


def _local_frames(t3: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each 3D triangle's edges e1, e2 in its own plane: (k, 2, 2) columns, and the frame x, y (k, 3)."""
    e1, e2 = t3[:, 1] - t3[:, 0], t3[:, 2] - t3[:, 0]
    x = e1 / np.maximum(np.linalg.norm(e1, axis=1, keepdims=True), 1e-300)
    n = np.cross(e1, e2)
    y = np.cross(n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300), x)
    q = np.stack([np.stack([np.einsum("ij,ij->i", e, x), np.einsum("ij,ij->i", e, y)], -1) for e in (e1, e2)], -1)
    return q, x, y


def _flat_to_3d(t3: np.ndarray, t2: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The 2 x 2 map (k, 2, 2) from each flat triangle onto its 3D triangle's plane, which triangles
    are usable (not degenerate), and the plane frames."""
    q, x, y = _local_frames(t3)
    f = np.stack([t2[:, 1] - t2[:, 0], t2[:, 2] - t2[:, 0]], -1)
    det = np.linalg.det(f)
    ok = np.abs(det) > 1e-12 * np.maximum(np.einsum("ijk,ijk->i", f, f), 1e-300)
    maps = np.tile(np.eye(2), (len(t3), 1, 1))
    maps[ok] = q[ok] @ np.linalg.inv(f[ok])
    return maps, ok, x, y


def principal_stretches(t3: np.ndarray, t2: np.ndarray) -> np.ndarray:
    """(k, 2) the smaller and larger principal stretch of each flat triangle (k, 3, 2) put onto its
    3D triangle (k, 3, 3); a folded (mirrored) flat triangle gets (0, inf)."""
    maps, ok, _, _ = _flat_to_3d(t3, t2)
    sv = np.linalg.svd(maps, compute_uv=False)
    out = np.column_stack([sv[:, 1], sv[:, 0]])
    flipped = np.linalg.det(maps) <= 0
    out[flipped & ok] = (0.0, np.inf)
    out[~np.isfinite(t2).all(axis=(1, 2))] = (0.0, np.inf)  # a flattening that failed is no flat piece
    return out


def triangle_strain(t3: np.ndarray, t2: np.ndarray) -> np.ndarray:
    """(k,) max(stretch_max - 1, 1 - stretch_min): the strain the acceptance bounds by E."""
    s = principal_stretches(t3, t2)
    return np.maximum(s[:, 1] - 1.0, 1.0 - s[:, 0])


def grain_strain(t3: np.ndarray, t2: np.ndarray, grain: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(k,) strain along and across the 3D grain direction in each triangle's plane (the grain
    projected onto it; triangles the grain is normal to get 0)."""
    maps, ok, x, y = _flat_to_3d(t3, t2)
    g = np.column_stack([x @ grain, y @ grain])
    length = np.linalg.norm(g, axis=1)
    live = ok & (length > 1e-9 * np.linalg.norm(grain))
    g = g / np.maximum(length, 1e-300)[:, None]
    across = np.column_stack([-g[:, 1], g[:, 0]])
    inverse = np.tile(np.eye(2), (len(t3), 1, 1))
    inverse[live] = np.linalg.inv(maps[live])  # 3D plane -> flat: how long a unit 3D length lies flat
    along_flat = np.linalg.norm(np.einsum("kij,kj->ki", inverse, g), axis=1)
    across_flat = np.linalg.norm(np.einsum("kij,kj->ki", inverse, across), axis=1)
    # a 3D length l lies flat as l * along_flat: put on, the flat material is stretched by 1 / along_flat
    return (np.where(live, 1.0 / along_flat - 1.0, 0.0), np.where(live, 1.0 / across_flat - 1.0, 0.0))


class StrainMeter:
    """triangle_strain of one triangulation for many flat positions: the 3D side is factored once,
    and the 2 x 2 singular values are taken in closed form (the hot path of growing pieces)."""

    def __init__(self, vertices: np.ndarray, faces: np.ndarray):
        q, _, _ = _local_frames(vertices[faces])
        det = q[:, 0, 0] * q[:, 1, 1] - q[:, 0, 1] * q[:, 1, 0]
        self.live = np.abs(det) > 1e-12 * np.maximum(np.einsum("ijk,ijk->i", q, q), 1e-300)
        inverse = np.zeros_like(q)
        d = np.where(self.live, det, 1.0)
        inverse[:, 0, 0], inverse[:, 1, 1] = q[:, 1, 1] / d, q[:, 0, 0] / d
        inverse[:, 0, 1], inverse[:, 1, 0] = -q[:, 0, 1] / d, -q[:, 1, 0] / d
        self.inverse = inverse[self.live]
        self.faces = faces[self.live]

    def strain(self, flat: np.ndarray) -> np.ndarray:
        """(k,) strain of each usable triangle (inf where the flat triangle is folded or collapsed)."""
        p = flat[self.faces]
        f = np.stack([p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]], -1)  # flat edges as columns
        g = f @ self.inverse  # 3D plane -> flat
        a, b, c, d = g[:, 0, 0], g[:, 0, 1], g[:, 1, 0], g[:, 1, 1]
        q = np.hypot(0.5 * (a + d), 0.5 * (c - b))
        r = np.hypot(0.5 * (a - d), 0.5 * (c + b))
        high, low = q + r, q - r  # low <= 0: folded or collapsed
        with np.errstate(divide="ignore"):
            # flat -> 3D stretches are the reciprocals
            return np.where(low > 0, np.maximum(1.0 / np.where(low > 0, low, 1.0) - 1.0, 1.0 - 1.0 / high), np.inf)

    def worst(self, flat: np.ndarray) -> float:
        if not np.all(np.isfinite(flat)):
            return float("inf")
        strain = self.strain(flat)
        return float(strain.max()) if len(strain) else 0.0


@dataclass(frozen=True)
class StrainFigures:
    """What the report says of a piece's strain."""

    max: float
    p95: float
    area_change: float  # flat area / 3D area - 1
    along_grain: float | None = None  # the largest |strain| along the grain
    across_grain: float | None = None

    def as_dict(self) -> dict[str, float]:
        out = {"max": self.max, "p95": self.p95, "area_change": self.area_change}
        if self.along_grain is not None:
            out |= {"along_grain": self.along_grain, "across_grain": float(self.across_grain or 0.0)}
        return out


def strain_figures(t3: np.ndarray, t2: np.ndarray, grain: np.ndarray | None = None) -> StrainFigures:
    strain = triangle_strain(t3, t2)
    a3 = 0.5 * np.linalg.norm(np.cross(t3[:, 1] - t3[:, 0], t3[:, 2] - t3[:, 0]), axis=1)
    e1, e2 = t2[:, 1] - t2[:, 0], t2[:, 2] - t2[:, 0]
    a2 = 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
    along = across = None
    if grain is not None:
        g_along, g_across = grain_strain(t3, t2, np.asarray(grain, dtype=float))
        along, across = float(np.abs(g_along).max()), float(np.abs(g_across).max())
    return StrainFigures(float(strain.max()) if len(strain) else 0.0,
                         float(np.percentile(strain, 95)) if len(strain) else 0.0,
                         float(a2.sum() / max(a3.sum(), 1e-300) - 1.0), along, across)
