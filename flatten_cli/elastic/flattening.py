"""One piece of the surface into the plane with libigl: the least-squares conformal map as a
start, then as-rigid-as-possible (ARAP) iterations, which spread the stretch evenly.

Measured on sphere bands (R = 100, +-20 degrees of latitude, 14k triangles): ARAP 0.48 s for a
largest strain of 0.0435, SLIM (symmetric Dirichlet, exponential or ARAP energy) 0.0440-0.0446
in 2.5-4 s, LSCM alone 0.055; on caps ARAP and SLIM agree within 5 %. ARAP it is.
"""

from __future__ import annotations

import numpy as np

__all__ = ["ARAP_ITERATIONS", "flatten_disc", "set_seam_lengths"]

ARAP_ITERATIONS = 60


def _igl():
    import igl  # libigl: imported only for elastic pieces

    return igl


def _arap(vertices: np.ndarray, faces: np.ndarray, start: np.ndarray, held: np.ndarray,
          held_at: np.ndarray, iterations: int) -> np.ndarray:
    igl = _igl()
    data = igl.ARAPData()
    data.max_iter = iterations
    igl.arap_precomputation(vertices, faces, 2, held.astype(np.int64), data)
    return np.asarray(igl.arap_solve(held_at, data, start), dtype=float)


def flatten_disc(vertices: np.ndarray, faces: np.ndarray, iterations: int = ARAP_ITERATIONS) -> np.ndarray:
    """(n, 2) flat positions of a triangulated disc (n, 3), (t, 3); its triangles counter-clockwise
    in the plane in their given corner order (the side the faces' normals show stays on top)."""
    igl = _igl()
    vertices = np.ascontiguousarray(vertices, dtype=float)
    faces = np.ascontiguousarray(faces, dtype=np.int64)
    loop = np.asarray(igl.boundary_loop(faces), dtype=np.int64)
    if len(loop) < 3:
        raise ValueError("the piece has no boundary loop")
    far = loop[int(np.argmax(np.linalg.norm(vertices[loop] - vertices[loop[0]], axis=1)))]
    start, _ = igl.lscm(vertices, faces, np.array([loop[0], far]), np.array([[0.0, 0.0], [1.0, 0.0]]))
    start = np.asarray(start, dtype=float)
    from ..methods.common import areas_3d, signed_areas

    area3 = areas_3d(vertices, faces).sum()
    signed = signed_areas(start, faces).sum()
    if signed < 0:
        start[:, 0] *= -1.0
    start *= np.sqrt(area3 / max(abs(signed), 1e-300))
    held = np.array([loop[0]])
    return _arap(vertices, faces, start, held, start[held], iterations)


def _circle(points: np.ndarray) -> tuple[complex, float]:
    """Least-squares circle through points (k, 2): centre (complex) and radius (inf: a line)."""
    x, y = points[:, 0] - points[:, 0].mean(), points[:, 1] - points[:, 1].mean()
    a = np.column_stack([x, y, np.ones_like(x)])
    try:
        (cx, cy, k), *_ = np.linalg.lstsq(a, x * x + y * y, rcond=None)
    except np.linalg.LinAlgError:
        return 0j, np.inf
    radius = float(np.sqrt(max(k + 0.25 * (cx * cx + cy * cy), 0.0)))
    centre = complex(0.5 * cx + points[:, 0].mean(), 0.5 * cy + points[:, 1].mean())
    extent = float(np.ptp(points, axis=0).max())
    return (centre, radius) if np.isfinite(radius) and radius < 50.0 * max(extent, 1e-300) else (centre, np.inf)


def _length(flat: np.ndarray, order: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(flat[order], axis=0), axis=1).sum())


def _conformal(z: np.ndarray, first: np.ndarray, second: np.ndarray, s1: float, s2: float) -> np.ndarray:
    """A conformal map of the plane whose log scale is s1 along the curve first and s2 along
    second (complex points): a power map about the common centre of the two curves' arcs, or
    an exponential map across them where they are nearly straight."""
    (c1, r1), (c2, r2) = _circle(np.column_stack([first.real, first.imag])), \
        _circle(np.column_stack([second.real, second.imag]))
    if np.isfinite(r1) and np.isfinite(r2):
        centre = 0.5 * (c1 + c2)
        d1, d2 = float(np.abs(first - centre).mean()), float(np.abs(second - centre).mean())
        a = (s2 - s1) / np.log(d2 / d1) if abs(np.log(d2 / d1)) > 1e-9 else np.inf
        if abs(a) < 1e3:
            w = z - centre
            # the power's branch cut runs through the widest gap of the piece around the centre,
            # and (w / d1)^(a + 1) near 1 keeps it finite
            angles = np.sort(np.angle(w))
            gaps = np.diff(np.append(angles, angles[0] + 2 * np.pi))
            k = int(np.argmax(gaps))
            turn = np.exp(-1j * (angles[k] + 0.5 * gaps[k] + np.pi))
            power = np.exp((a + 1.0) * np.log(w * turn / d1))
            return centre + np.exp(s1) * d1 * power / ((a + 1.0) * turn)
    m1, m2 = first.mean(), second.mean()
    across = m2 - m1
    if abs(across) <= 0:
        return z * np.exp(s1)
    normal = across / abs(across)
    a = (s2 - s1) / abs(across)
    alpha = a * np.conj(normal)
    w = z - m1
    if abs(alpha) * float(np.abs(w).max()) < 1e-9:
        return m1 + np.exp(s1) * w
    return m1 + np.exp(s1) * np.expm1(alpha * w) / alpha


def set_seam_lengths(flat: np.ndarray, seams: list[tuple[np.ndarray, float]], rounds: int = 4) -> np.ndarray:
    """(n, 2) the flat piece with each of its (at most two) seams at the given flat length.

    seams : (vertices of the seam in order, the length it must have). One seam: the piece is
    scaled. Two: a conformal map (no added shear, only a smoothly varying scale) whose scale is
    set on each seam; the maps' own error is taken out by repeating it on the measured lengths.
    """
    if not seams:
        return flat
    z0 = flat[:, 0] + 1j * flat[:, 1]
    if len(seams) == 1:
        (order, length), = seams
        return flat * (length / max(_length(flat, order), 1e-300))
    (o1, t1), (o2, t2) = seams[:2]
    s1, s2 = np.log(t1 / _length(flat, o1)), np.log(t2 / _length(flat, o2))
    out = flat
    for _ in range(rounds):
        z = _conformal(z0, z0[o1], z0[o2], s1, s2)
        out = np.column_stack([z.real, z.imag])
        l1, l2 = _length(out, o1), _length(out, o2)
        if abs(l1 - t1) <= 1e-9 * t1 and abs(l2 - t2) <= 1e-9 * t2:
            break
        s1, s2 = s1 + np.log(t1 / l1), s2 + np.log(t2 / l2)
    return out
