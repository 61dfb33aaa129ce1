"""A procedural corpus of hard triangle meshes for the mesh path of flatten_cli.

The closed forms in tests/surfaces.py are easy: smooth, regular, one chart. The meshes here are what a
real input looks like when it goes wrong: limbs and fingers (thin branches blended into a body), handles
(genus 1 and 2), CAD creases and fillets next to flat faces, through holes, scan noise, open boundaries
(a face scan, a vessel open at the rim and at the spout tip) and, for the benchmark, a million triangles.

Every generator returns ``(vertices, faces)``: vertices (n, 3) float64 in millimetres, faces (m, 3) int64,
a clean triangle mesh: welded vertices, no degenerate or duplicate faces, edge-manifold, one connected
component (but the figure, whose parts are closed shells of their own that run into each other), faces
consistently oriented with the normals pointing out of the solid (for the open face scan: towards +z, the
viewer). Everything is deterministic (fixed seeds, no threads in gmsh).

Each generator takes ``resolution``: the number of grid cells (or mesh elements) across the longest side of
the model, so the triangle count grows as resolution squared. ``SMALL`` holds the keyword arguments of a
fast version (5k-20k triangles, for tests); the defaults are the benchmark size (about 100k-250k);
``BRANCHING_SCAN_1M`` gives branching_scan about one million triangles.

    from tests.corpus import CORPUS, SMALL, mesh_facts
    v, f = CORPUS["mug"](**SMALL["mug"])
    mesh_facts(v, f)  # {'triangles': ..., 'boundary_loops': 0, 'genus': 1, 'edge_manifold': True, ...}

The implicit models (animal, mug, genus2, teapot, branching_scan) are unions of signed distance functions
blended with a polynomial smooth minimum and meshed by marching cubes (VTK, through pyvista); the bracket
is OpenCASCADE through gmsh; the face is a height field on a triangular lattice.
scripts/make_corpus.py writes them all as binary PLY files and prints their facts.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np

Mesh = tuple[np.ndarray, np.ndarray]  # vertices (n, 3) float64, faces (m, 3) int64
Sdf = Callable[[np.ndarray], np.ndarray]  # points (N, 3) -> signed distances (N,), negative inside

__all__ = [
    "animal",
    "mug",
    "bracket",
    "bent_sheet",
    "face",
    "genus2",
    "teapot",
    "branching_scan",
    "figure",
    "CORPUS",
    "SMALL",
    "BRANCHING_SCAN_1M",
    "mesh_facts",
]


# --- signed distance functions: points p (N, 3) -> (N,) ---------------------------------------------------


def _norm(p: np.ndarray) -> np.ndarray:
    """Row lengths of p (N, 3) -> (N,)."""
    return np.sqrt(np.einsum("ij,ij->i", p, p))


def _rotation(axis: str, degrees: float) -> np.ndarray:
    """(3, 3) rotation about the x, y or z axis; its columns are the rotated frame."""
    c, s = np.cos(np.radians(degrees)), np.sin(np.radians(degrees))
    i, j = {"x": (1, 2), "y": (2, 0), "z": (0, 1)}[axis]
    r = np.eye(3)
    r[i, i], r[i, j], r[j, i], r[j, j] = c, -s, s, c
    return r


def _ellipsoid(center, radii, frame: np.ndarray | None = None) -> Sdf:
    """Ellipsoid with semi-axes radii (3,) along the columns of frame (3, 3) (bound of Quilez, exact on it)."""
    c, r = np.asarray(center, float), np.asarray(radii, float)
    rot = np.eye(3) if frame is None else np.asarray(frame, float)

    def sdf(p: np.ndarray) -> np.ndarray:
        q = (p - c) @ rot
        k0 = _norm(q / r)
        k1 = _norm(q / (r * r))
        return k0 * (k0 - 1.0) / np.maximum(k1, 1e-12)

    return sdf


def _round_cone(a, b, ra: float, rb: float) -> Sdf:
    """Tapered capsule: spheres of radii ra at a (3,) and rb at b (3,) and the cone tangent to both (exact)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    ba = b - a
    l2 = ba @ ba
    rr = ra - rb
    a2 = l2 - rr * rr

    def sdf(p: np.ndarray) -> np.ndarray:
        pa = p - a
        y = pa @ ba
        z = y - l2
        x2 = np.maximum(l2 * (l2 * np.einsum("ij,ij->i", pa, pa) - y * y), 0.0)  # |pa l2 - ba y|^2
        y2, z2 = y * y * l2, z * z * l2
        k = np.sign(rr) * rr * rr * x2
        side = np.sqrt(np.maximum(x2 * a2 / l2, 0.0)) + y * rr
        out = np.where(np.sign(y) * a2 * y2 < k, np.sqrt(x2 + y2) - ra * l2, side - ra * l2)
        return np.where(np.sign(z) * a2 * z2 > k, np.sqrt(x2 + z2) - rb * l2, out) / l2

    return sdf


def _tube(points: np.ndarray, radii: np.ndarray, reach: float = 15.0) -> tuple[Sdf, tuple[np.ndarray, np.ndarray]]:
    """A tapered tube along the polyline points (k, 3) with radii (k,): the plain union of its round cones
    (no blend between segments, so no bulges at the joints), and its bounding box (lo (3,), hi (3,)).
    Each cone is evaluated only within reach mm of its own box; farther from all of them the value is +inf."""
    points, radii = np.asarray(points, float), np.asarray(radii, float)
    cones = []
    for a, b, ra, rb in zip(points[:-1], points[1:], radii[:-1], radii[1:], strict=True):
        r = max(ra, rb) + reach
        cones.append((_round_cone(a, b, ra, rb), np.minimum(a, b) - r, np.maximum(a, b) + r))

    def sdf(p: np.ndarray) -> np.ndarray:
        d = np.full(len(p), np.inf)
        for cone, lo, hi in cones:
            near = np.flatnonzero(np.all((p >= lo) & (p <= hi), axis=1))
            d[near] = np.minimum(d[near], cone(p[near]))
        return d

    return sdf, ((points - radii[:, None]).min(axis=0), (points + radii[:, None]).max(axis=0))


def _torus(center, normal, major: float, minor: float) -> Sdf:
    """Torus around the axis normal (3,) through center (3,): tube of radius minor on a circle of radius major."""
    c = np.asarray(center, float)
    n = np.asarray(normal, float) / np.linalg.norm(normal)

    def sdf(p: np.ndarray) -> np.ndarray:
        q = p - c
        h = q @ n
        radial = _norm(q - h[:, None] * n)
        return np.hypot(radial - major, h) - minor

    return sdf


def _cylinder_z(center_xy, z0: float, z1: float, radius: float, rounding: float = 0.0) -> Sdf:
    """Solid cylinder along z from z0 to z1, its two rim edges rounded with radius rounding (exact)."""
    cx, cy = center_xy
    zm, hz = 0.5 * (z0 + z1), 0.5 * (z1 - z0) - rounding

    def sdf(p: np.ndarray) -> np.ndarray:
        dx = np.hypot(p[:, 0] - cx, p[:, 1] - cy) - (radius - rounding)
        dz = np.abs(p[:, 2] - zm) - hz
        return np.minimum(np.maximum(dx, dz), 0.0) + np.hypot(np.maximum(dx, 0.0), np.maximum(dz, 0.0)) - rounding

    return sdf


def _box(center, half, rounding: float = 0.0) -> Sdf:
    """Box of half sizes half (3,) about center (3,), edges rounded with radius rounding (exact)."""
    c, b = np.asarray(center, float), np.asarray(half, float) - rounding

    def sdf(p: np.ndarray) -> np.ndarray:
        q = np.abs(p - c) - b
        return _norm(np.maximum(q, 0.0)) + np.minimum(q.max(axis=1), 0.0) - rounding

    return sdf


def _half_space(normal, offset: float) -> Sdf:
    """The solid n . p <= offset, n the unit normal (3,)."""
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    return lambda p: p @ n - offset


def _scaled(sdf: Sdf, scale) -> Sdf:
    """sdf stretched by scale (3,) about the origin (a distance bound, good enough near the surface)."""
    s = np.asarray(scale, float)
    return lambda p: sdf(p / s) * s.min()


def _smin(a: np.ndarray, b: np.ndarray, k: float) -> np.ndarray:
    """Polynomial smooth minimum: min(a, b) with a fillet of about k where the two are within k."""
    if k <= 0.0:
        return np.minimum(a, b)
    h = np.maximum(k - np.abs(a - b), 0.0) / k
    return np.minimum(a, b) - h * h * k * 0.25


def _bezier(p0, p1, p2, t) -> np.ndarray:
    """Points (len(t), 3) of the quadratic Bezier curve with control points p0, p1, p2."""
    t = np.asarray(t, float)[:, None]
    return (1 - t) ** 2 * np.asarray(p0, float) + 2 * t * (1 - t) * np.asarray(p1, float) + t**2 * np.asarray(p2)


# --- an implicit model on a grid and its marching cubes ---------------------------------------------------


_COMBINE = {  # (field, primitive, blend) -> field
    "union": lambda f, d, k: _smin(f, d, k),
    "subtract": lambda f, d, k: -_smin(-f, d, k),
    "intersect": lambda f, d, k: -_smin(-f, -d, k),
}
_CHUNK = 1_000_000  # points per evaluation of a primitive
_DENSE_POINTS = 4_000_000  # larger grids are sampled in a narrow band around the surface
_COARSE = 4  # the narrow band's coarse grid: every 4th point
_NEAR = 1.5 * np.sqrt(3.0)  # coarse cells with a corner value below this many coarse spacings are sampled finely


class _Implicit:
    """A CSG tree, flattened: union / subtract / intersect steps, evaluated on a regular grid and contoured.

    Every union step carries a box (lo, hi) around its primitive; the grid covers the union of these boxes with
    ``resolution`` cells across its longest side. The field starts at ``far`` (empty space) and a step with a
    box is evaluated only within ``band`` = far + (largest blend) of its box, where it can change a value
    below far: this keeps the cost of a thin limb proportional to its own size. ``far`` is large enough that
    the values near the surface are the exact smooth-min union; farther away they are clamped, keeping their
    sign. (A subtract step whose box is given changes values deeper than far inside, and only those, when
    evaluated: give it last.)
    """

    def __init__(self, resolution: int) -> None:
        self.resolution = int(resolution)
        self.steps: list[tuple[str, Sdf, float, tuple | None]] = []

    def union(self, sdf: Sdf, k: float = 0.0, *, box) -> _Implicit:
        """Add the solid sdf, blended with a fillet of about k mm; box (lo (3,), hi (3,)) must contain it."""
        self.steps.append(("union", sdf, k, box))
        return self

    def subtract(self, sdf: Sdf, k: float = 0.0, *, box=None) -> _Implicit:
        """Cut the solid sdf away, rounding the new edges by about k mm; box, if given, must contain it."""
        self.steps.append(("subtract", sdf, k, box))
        return self

    def intersect(self, sdf: Sdf, k: float = 0.0) -> _Implicit:
        """Keep only what is inside the solid sdf too (evaluated everywhere), rounding by about k mm."""
        self.steps.append(("intersect", sdf, k, None))
        return self

    def field(self, dense: bool | None = None) -> tuple[np.ndarray, np.ndarray, float]:
        """The sampled field (nz, ny, nx) float32 (x fastest, as VTK), the grid origin (3,) and the spacing.

        A grid of more than _DENSE_POINTS points (or dense=False) is sampled in a narrow band: see _narrow;
        both give the same values near the surface, hence the same contour."""
        boxes = np.array([np.ravel(box) for op, _, _, box in self.steps if op == "union" and box is not None])
        lo, hi = boxes[:, :3].min(axis=0), boxes[:, 3:].max(axis=0)
        spacing = float((hi - lo).max()) / self.resolution
        blend = max(k for _, _, k, _ in self.steps)
        margin = 2.0 * spacing + 0.25 * blend  # a blend bulges by up to k / 4
        origin = lo - margin
        shape = np.ceil((hi + margin - origin) / spacing).astype(int) + 1  # (nx, ny, nz)
        if dense is None:
            dense = int(np.prod(shape)) <= _DENSE_POINTS
        # far: values nearer the surface than a few spacings are the exact union when far > 2 blend + 2 spacing;
        # the narrow band also needs far above its coarse threshold, so that clamped values never look near
        far = max(2.0 * blend + 2.0 * spacing, 1.01 * _NEAR * _COARSE * spacing)
        sample = self._dense if dense else self._narrow
        return sample(origin, spacing, shape, far, far + blend), origin, spacing

    def _blocks(self, origin: np.ndarray, spacing: float, shape: np.ndarray, band: float):
        """Per step: (op, sdf, blend, box or None, i0 (3,), i1 (3,)), the grid block (x, y, z index ranges) of
        the box grown by band, or the whole grid; steps whose block is empty are left out."""
        for op, sdf, k, box in self.steps:
            if box is None:
                i0, i1 = np.zeros(3, int), shape
            else:
                i0 = np.clip(np.floor((np.asarray(box[0]) - band - origin) / spacing).astype(int), 0, shape)
                i1 = np.clip(np.ceil((np.asarray(box[1]) + band - origin) / spacing).astype(int) + 1, 0, shape)
            if np.all(i1 > i0):
                yield op, sdf, k, box, i0, i1

    @staticmethod
    def _apply(view: np.ndarray, at: tuple, pts: np.ndarray, op: str, sdf: Sdf, k: float, box, band: float) -> None:
        """view[at] = the step applied to it at the points pts (N, 3), only within band of box (if any)."""
        old = view[at]
        new = _COMBINE[op](old.astype(np.float64), sdf(pts.reshape(-1, 3)).reshape(old.shape), k)
        if box is not None:  # exactly the points within band of the box, whatever the block rounding
            inside = np.all((pts >= np.asarray(box[0]) - band) & (pts <= np.asarray(box[1]) + band), axis=-1)
            new = np.where(inside, new, old)
        view[at] = new

    def _dense(self, origin: np.ndarray, spacing: float, shape: np.ndarray, far: float, band: float) -> np.ndarray:
        """The field (nz, ny, nx) float32 at every point origin + spacing * (i, j, k) of the grid, (i, j, k) <
        shape (3,); each step evaluated on the block of its box grown by band."""
        field = np.full(shape[::-1], far, dtype=np.float32)
        for op, sdf, k, box, i0, i1 in self._blocks(origin, spacing, shape, band):
            x = origin[0] + spacing * np.arange(i0[0], i1[0])
            y = origin[1] + spacing * np.arange(i0[1], i1[1])
            yy, xx = np.meshgrid(y, x, indexing="ij")
            step = max(1, _CHUNK // xx.size)  # slabs of about _CHUNK points
            for z0 in range(i0[2], i1[2], step):
                z1 = min(z0 + step, i1[2])
                pts = np.empty((z1 - z0, *xx.shape, 3))
                pts[..., 0], pts[..., 1] = xx, yy
                pts[..., 2] = (origin[2] + spacing * np.arange(z0, z1))[:, None, None]
                view = field[z0:z1, i0[1]:i1[1], i0[0]:i1[0]]
                self._apply(view, (...,), pts, op, sdf, k, box, band)
        return field

    def _narrow(self, origin: np.ndarray, spacing: float, shape: np.ndarray, far: float, band: float) -> np.ndarray:
        """The field (nz, ny, nx) float32, exact only near the surface. Sampled densely on a grid _COARSE times
        coarser, then at the fine points of every coarse cell with a corner value below _NEAR coarse spacings
        (a zero inside a cell needs one below sqrt(3) / 2 for a 1-Lipschitz field); elsewhere +-far with the
        sign of the cell's lower corner. Every sign change between fine neighbours lies in a sampled cell."""
        c = _COARSE
        coarse = self._dense(origin, c * spacing, (shape - 1) // c + 2, far, band)  # covers fine index c (n - 1)
        a = np.abs(coarse)
        near = a[:-1, :-1, :-1].copy()
        for dz, dy, dx in np.ndindex(2, 2, 2):
            np.minimum(near, a[dz:a.shape[0] - 1 + dz, dy:a.shape[1] - 1 + dy, dx:a.shape[2] - 1 + dx], out=near)
        active = near < _NEAR * c * spacing  # (cells along z, y, x)
        del a, near
        nz, ny, nx = shape[::-1]
        field = np.where(coarse[:-1, :-1, :-1] < 0, -far, far).astype(np.float32)
        field = np.ascontiguousarray(field.repeat(c, 0)[:nz].repeat(c, 1)[:, :ny].repeat(c, 2)[:, :, :nx])
        exact = np.ascontiguousarray(active.repeat(c, 0)[:nz].repeat(c, 1)[:, :ny].repeat(c, 2)[:, :, :nx])
        exact[1:] |= exact[:-1].copy()  # the fine points on a cell's upper faces too
        exact[:, 1:] |= exact[:, :-1].copy()
        exact[:, :, 1:] |= exact[:, :, :-1].copy()
        field[exact] = far  # the sampled points start empty, as in _dense
        for op, sdf, k, box, i0, i1 in self._blocks(origin, spacing, shape, band):
            block = (slice(i0[2], i1[2]), slice(i0[1], i1[1]), slice(i0[0], i1[0]))
            where = np.flatnonzero(exact[block])
            view = field[block]
            for s0 in range(0, len(where), _CHUNK):
                at = np.unravel_index(where[s0:s0 + _CHUNK], view.shape)  # (z, y, x) indices in the block
                pts = origin + spacing * np.column_stack([at[2] + i0[0], at[1] + i0[1], at[0] + i0[2]])
                self._apply(view, at, pts, op, sdf, k, box, band)
        return field

    def polydata(self):
        """The zero level set as a pyvista PolyData of triangles, normals out of the solid, and the spacing."""
        import pyvista as pv

        f, origin, spacing = self.field()
        eps = np.float32(0.02 * spacing)  # keep grid values off zero, so no sliver cuts a grid corner too closely
        near = np.abs(f) < eps
        f[near] = np.where(f[near] < 0, -eps, eps)
        grid = pv.ImageData(dimensions=f.shape[::-1], spacing=(spacing,) * 3, origin=origin)
        grid.point_data["sdf"] = f.ravel()
        surf = grid.contour([0.0], scalars="sdf", method="contour", compute_normals=False, compute_scalars=False)
        surf = surf.triangulate().clean()
        faces = _faces_of(surf)
        # VTK orients contour triangles towards decreasing values (into the solid): turn them outward
        return pv.PolyData(np.asarray(surf.points, dtype=np.float64), _cells(faces[:, ::-1])), spacing

    def mesh(self) -> Mesh:
        """The zero level set: vertices (n, 3) float64, faces (m, 3) int64, its largest connected component."""
        surf, _ = self.polydata()
        return _largest_component(np.asarray(surf.points, dtype=np.float64), _faces_of(surf))


def _cells(faces: np.ndarray) -> np.ndarray:
    """VTK cell array (4 m,) of triangles (m, 3)."""
    return np.hstack([np.full((len(faces), 1), 3, dtype=np.int64), faces]).ravel()


def _faces_of(poly) -> np.ndarray:
    """Triangles (m, 3) int64 of a pyvista PolyData made of triangles only."""
    cells = np.asarray(poly.faces, dtype=np.int64).reshape(-1, 4)
    if len(cells) and not np.all(cells[:, 0] == 3):
        raise ValueError("expected a mesh of triangles")
    return cells[:, 1:].copy()


def _largest_component(v: np.ndarray, f: np.ndarray) -> Mesh:
    """The connected component with the most faces, with unused vertices dropped and indices compacted."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    n = len(v)
    e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]]])
    graph = coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n))
    _, label = connected_components(graph, directed=False)
    face_label = label[f[:, 0]]
    keep = face_label == np.bincount(face_label).argmax()
    return _compact(v, f[keep])


def _compact(v: np.ndarray, f: np.ndarray) -> Mesh:
    """Drop unused vertices: vertices (n', 3) float64 and faces (m, 3) int64 renumbered."""
    used, inverse = np.unique(f.ravel(), return_inverse=True)
    return np.ascontiguousarray(v[used], dtype=np.float64), inverse.reshape(-1, 3).astype(np.int64)


def _edge_keys(e: np.ndarray, undirected: bool) -> np.ndarray:
    """One int64 per vertex pair e (k, 2): a n + b, (a, b) sorted first if undirected; n = e.max() + 1."""
    n = np.int64(e.max()) + 1 if len(e) else np.int64(1)
    a, b = (e.min(axis=1), e.max(axis=1)) if undirected else (e[:, 0], e[:, 1])
    return a.astype(np.int64) * n + b


def _distinct_rows(a: np.ndarray) -> int:
    """The number of distinct rows of a (k, c)."""
    if len(a) == 0:
        return 0
    s = a[np.lexsort(a.T[::-1])]
    return 1 + int(np.any(s[1:] != s[:-1], axis=1).sum())


def _half_edge_pairs(f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Half edges of faces f (m, 3): directed (3 m, 2), row k m + i is edge k of face i; and pairs (p, 2),
    the two rows of every edge with exactly two faces."""
    directed = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    _, edge_of, uses = np.unique(_edge_keys(directed, undirected=True), return_inverse=True, return_counts=True)
    edge_of = edge_of.reshape(-1)
    order = np.argsort(edge_of, kind="stable")
    return directed, order[uses[edge_of[order]] == 2].reshape(-1, 2)


def _orient(f: np.ndarray) -> np.ndarray:
    """Faces (m, 3) of an edge-manifold mesh flipped so that neighbours agree (each component follows its
    first face in breadth-first order): the parity to the root is found by pointer jumping, log(depth) steps."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import breadth_first_order, connected_components

    m = len(f)
    directed, pairs = _half_edge_pairs(f)
    fa, fb = pairs[:, 0] % m, pairs[:, 1] % m
    same = np.all(directed[pairs[:, 0]] == directed[pairs[:, 1]], axis=1)  # same direction: they disagree
    adjacency = coo_matrix((same + 1.0, (fa, fb)), shape=(m, m)).tocsr()
    adjacency = adjacency + adjacency.T
    _, label = connected_components(adjacency, directed=False)
    parent = np.arange(m)
    for root in np.unique(label, return_index=True)[1]:
        order, pred = breadth_first_order(adjacency, root, directed=False, return_predecessors=True)
        parent[order[1:]] = pred[order[1:]]
    flip = np.asarray(adjacency[np.arange(m), parent]).ravel() == 2  # disagrees with its parent (roots: 0)
    while np.any(parent != parent[parent]):  # flip: parity to parent; parent: ancestor 2^k steps up
        flip ^= flip[parent]
        parent = parent[parent]
    out = f.copy()
    out[flip] = out[flip][:, ::-1]
    return out


def _normal_noise(v: np.ndarray, f: np.ndarray, sigma: float, seed: int) -> np.ndarray:
    """v (n, 3) moved along the area-weighted vertex normals by N(0, sigma) millimetres, fixed seed."""
    fn = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    vn = np.stack([np.bincount(f.ravel(), np.repeat(fn[:, a], 3), minlength=len(v)) for a in range(3)], axis=1)
    vn = vn / np.maximum(_norm(vn), 1e-300)[:, None]
    return v + np.random.default_rng(seed).normal(0.0, sigma, len(v))[:, None] * vn


# --- the corpus ---------------------------------------------------------------------------------------------


def animal(resolution: int = 280, blend: float = 4.0) -> Mesh:
    """A four-legged animal, about 250 x 60 x 185 mm, closed, genus 0.

    Hard: four thin limbs, a neck and a curled tail hanging off an ellipsoidal body, feet, and two thin ears
    (about 5 mm thick) on the head; smooth-min fillets of radius ``blend`` mm at every junction. Limbs are
    where a flattener has to cut seams; the ears are almost flat sheets joined to a round head.
    resolution : grid cells across the 250 mm length (cell 250 / resolution mm): 85 gives about 17k triangles,
        the default 280 about 180k.
    Returns vertices (n, 3) float64, faces (m, 3) int64.
    """
    m = _Implicit(resolution)
    m.union(_ellipsoid((0, 0, 0), (65, 30, 32)), box=((-65, -30, -32), (65, 30, 32)))
    for x, y in ((42, 17), (42, -17), (-40, 17), (-40, -17)):
        hip, ankle = (x, y, -10), (x + 2, y + 2 * np.sign(y), -84)
        m.union(_round_cone(hip, ankle, 12.0, 7.0), blend, box=((x - 12, y - 14, -91), (x + 14, y + 14, 2)))
        m.union(_ellipsoid((x + 6, ankle[1], -89), (12, 8, 5)), blend,
                box=((x - 6, ankle[1] - 8, -94), (x + 18, ankle[1] + 8, -84)))
    m.union(_round_cone((50, 0, 10), (82, 0, 48), 16.0, 10.0), blend, box=((34, -16, -6), (92, 16, 58)))
    m.union(_ellipsoid((92, 0, 58), (22, 15, 15)), blend, box=((70, -15, 43), (114, 15, 73)))
    m.union(_ellipsoid((112, 0, 50), (14, 9, 9)), blend, box=((98, -9, 41), (126, 9, 59)))
    for side in (1.0, -1.0):
        frame = _rotation("x", 22.0 * side)
        center = (86.0, 11.0 * side, 78.0)
        m.union(_ellipsoid(center, (2.5, 7.0, 14.0), frame), 0.5 * blend,
                box=((83, 11 * side - 12, 64), (89, 11 * side + 12, 92)))
    tail, box = _tube(_bezier((-58, 0, 12), (-104, 0, 45), (-116, 0, -8), np.linspace(0.0, 1.0, 9)),
                      np.linspace(7.0, 2.5, 9))
    m.union(tail, blend, box=box)
    return m.mesh()


def mug(resolution: int = 140, wall: float = 5.0) -> Mesh:
    """A mug, about 133 x 90 x 105 mm: a closed solid cup with a torus handle, closed, genus 1.

    Hard: the handle (a handle loop for seams to go around), a thin wall of ``wall`` mm whose outer and inner
    sheets are close and parallel, a rounded rim (a tight crease) and an inner bottom meeting the inner wall.
    The surface is one closed sheet: outer wall, bottom, rim, inner wall and inner bottom.
    resolution : grid cells across the 133 mm width: 40 gives about 15k triangles, the default 140 about 190k.
    Returns vertices (n, 3) float64, faces (m, 3) int64.
    """
    radius, height, bottom = 45.0, 105.0, 7.0
    m = _Implicit(resolution)
    m.union(_cylinder_z((0, 0), 0.0, height, radius, rounding=3.0), box=((-45, -45, 0), (45, 45, height)))
    handle = _torus((55.0, 0.0, 55.0), (0, 1, 0), 27.0, 6.0)
    inner_cut = _half_space((-1, 0, 0), -(radius - 0.5 * wall))  # keep the handle out of the cavity
    m.union(lambda p: np.maximum(handle(p), inner_cut(p)), 4.0, box=((radius - 0.5 * wall, -6, 22), (88, 6, 88)))
    inner = radius - wall
    m.subtract(_cylinder_z((0, 0), bottom, height + 40.0, inner, rounding=6.0), 2.0,
               box=((-inner, -inner, bottom), (inner, inner, height + 40.0)))
    return m.mesh()


def bracket(resolution: int = 160, holes: int = 3) -> Mesh:
    """A CAD L bracket, 120 x 60 x 100 mm, through gmsh / OpenCASCADE, closed, genus = holes (2 or 3).

    Hard: large flat faces with sharp 90 degree edges, a fillet of radius 6 mm along the inner bend and one of
    12 mm along the outer bend (tight curvature next to flat), a 3 mm chamfer on the top edge, and through
    holes (two in the base, one in the upright) whose walls are short cylinders; gmsh grades the triangles
    from coarse on the faces to fine on the fillets and holes (Mesh.MeshSizeFromCurvature).
    resolution : elements across the 120 mm base (mesh size 120 / resolution mm): 40 gives about 13k
        triangles, the default 160 about 120k.
    Returns vertices (n, 3) float64, faces (m, 3) int64.
    """
    if holes not in (2, 3):
        raise ValueError("holes must be 2 or 3")
    size = 120.0 / resolution
    with _gmsh_model("bracket") as gmsh:
        occ = gmsh.model.occ
        t, length, width, rise = 8.0, 120.0, 60.0, 100.0
        profile = [(0, 0), (length, 0), (length, t), (t, t), (t, rise), (0, rise)]  # the L in the xz plane
        pts = [occ.addPoint(x, 0.0, z) for x, z in profile]
        lines = [occ.addLine(pts[i], pts[(i + 1) % len(pts)]) for i in range(len(pts))]
        surface = occ.addPlaneSurface([occ.addCurveLoop(lines)])
        volume = [e[1] for e in occ.extrude([(2, surface)], 0.0, width, 0.0) if e[0] == 3][0]
        occ.synchronize()

        def edge_along_y(x: float, z: float) -> list[int]:
            found = occ.getEntitiesInBoundingBox(x - 1e-3, -1e-3, z - 1e-3, x + 1e-3, width + 1e-3, z + 1e-3, 1)
            return [tag for _, tag in found]

        out = occ.fillet([volume], edge_along_y(t, t) + edge_along_y(0.0, 0.0), [6.0, 12.0])
        volume = out[0][1]
        occ.synchronize()
        top = edge_along_y(0.0, rise)
        top_face = [tag for _, tag in occ.getEntitiesInBoundingBox(-1e-3, -1e-3, rise - 1e-3, t + 1e-3,
                                                                   width + 1e-3, rise + 1e-3, 2)]
        volume = occ.chamfer([volume], top, top_face, [3.0])[0][1]
        drills = [occ.addCylinder(60.0, 20.0, -1.0, 0.0, 0.0, t + 2.0, 5.0),
                  occ.addCylinder(95.0, 40.0, -1.0, 0.0, 0.0, t + 2.0, 6.0)]
        if holes == 3:
            drills.append(occ.addCylinder(-1.0, 30.0, 62.0, t + 2.0, 0.0, 0.0, 9.0))
        volume = occ.cut([(3, volume)], [(3, d) for d in drills])[0][0][1]
        occ.synchronize()

        gmsh.option.setNumber("Mesh.MeshSizeMax", size)
        gmsh.option.setNumber("Mesh.MeshSizeMin", size / 6.0)
        gmsh.option.setNumber("Mesh.MeshSizeFromCurvature", 24)
        gmsh.option.setNumber("Mesh.Algorithm", 6)
        gmsh.option.setNumber("Mesh.RandomSeed", 1)
        gmsh.model.mesh.generate(2)
        nodes, triangles = _gmsh_triangles()
    return _closed_outward(nodes, triangles, weld=1e-6 * size)


@contextmanager
def _gmsh_model(name: str) -> Iterator[Any]:
    """gmsh with a new model `name`, quiet and on one thread (deterministic), finalized after."""
    import gmsh

    gmsh.initialize(readConfigFiles=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.option.setNumber("General.NumThreads", 1)
        gmsh.model.add(name)
        yield gmsh
    finally:
        gmsh.finalize()


def _gmsh_triangles() -> Mesh:
    """The nodes (n, 3) and triangles (m, 3) of gmsh's current surface mesh, 0-based."""
    import gmsh

    tags, coords, _ = gmsh.model.mesh.getNodes()
    tri_tags = gmsh.model.mesh.getElementsByType(2)[1]
    index = np.zeros(int(tags.max()) + 1, dtype=np.int64)
    index[tags.astype(np.int64)] = np.arange(len(tags))
    return coords.reshape(-1, 3), index[np.asarray(tri_tags, dtype=np.int64).reshape(-1, 3)]


def _closed_outward(nodes: np.ndarray, triangles: np.ndarray, weld: float) -> Mesh:
    """A CAD solid's triangles welded across its faces (nodes closer than about weld), turned alike and
    outward (gmsh orients each CAD face by its own parametrisation)."""
    v, f = _weld(nodes, triangles, tolerance=weld)
    f = _orient(f)
    if _signed_volume(v, f) < 0:
        f = f[:, ::-1].copy()
    return v, f


def bent_sheet(thickness: float = 0.05, size: float = 10.0) -> Mesh:
    """A sheet-metal L, through gmsh / OpenCASCADE, closed: a 120 x 60 mm base bent up round a 5 mm radius
    into a 70 mm flange, thickness mm thick, with five round holes and a slot in the base and two holes in
    the flange; triangles about size mm (10: about 2k of them).

    Hard where the sheet is thinner than the tolerance: its rims are strips of slivers, which judge no
    crease, so pieces wrap from one side of the sheet round the rim onto the other.
    Returns vertices (n, 3) float64, faces (m, 3) int64.
    """
    with _gmsh_model("sheet") as gmsh:
        occ = gmsh.model.occ
        t, r = thickness, 5.0
        base = occ.addBox(0, 0, 0, 120, 60, t)
        ring = occ.cut([(3, occ.addCylinder(120, 0, r + t, 0, 60, 0, r + t))],
                       [(3, occ.addCylinder(120, 0, r + t, 0, 60, 0, r))])[0]
        bend = occ.intersect(ring, [(3, occ.addBox(120, 0, 0, r + t, 60, r + t))])[0]
        flange = occ.addBox(120 + r, 0, r + t, t, 60, 70)
        body = occ.fuse([(3, base)], bend + [(3, flange)])[0]
        holes = [occ.addCylinder(x, y, -1, 0, 0, t + 2, 4) for x, y in ((20, 15), (20, 45), (60, 30), (95, 15),
                                                                         (95, 45))]
        holes += [occ.addCylinder(120 + r - 1, 30, z, t + 2, 0, 0, 6) for z in (35, 60)]
        holes.append(occ.addBox(40, 26, -1, 30, 8, t + 2))
        occ.cut(body, [(3, h) for h in holes])
        occ.synchronize()
        gmsh.option.setNumber("Mesh.MeshSizeFromCurvature", 8)
        gmsh.option.setNumber("Mesh.MeshSizeMax", size)
        gmsh.option.setNumber("Mesh.RandomSeed", 1)
        gmsh.model.mesh.generate(2)
        nodes, triangles = _gmsh_triangles()
    return _closed_outward(nodes, triangles, weld=1e-4 * thickness)


def _weld(v: np.ndarray, f: np.ndarray, tolerance: float) -> Mesh:
    """Merge vertices closer than about tolerance (snapped to a grid of that step) and drop collapsed faces."""
    key = np.round(v / tolerance).astype(np.int64)
    _, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
    f = inverse.reshape(-1)[f]
    ok = (f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2])
    return _compact(v[first], f[ok])


def face(resolution: int = 400, noise: float = 0.07, seed: int = 7) -> Mesh:
    """A face scan: an open height field z = f(x, y) over an ellipse 160 x 200 mm, one boundary loop.

    Hard: an open boundary; a dome with a sharp nose bump, a brow ridge, two eye sockets (dents, saddle points
    around them), lips with a crease between, cheeks; and Gaussian scan noise of ``noise`` mm on z (seed
    ``seed``), so curvature estimated from the mesh is noisy. The steepest slope is at the rim of the dome.
    resolution : lattice steps across the 200 mm height (step 200 / resolution mm): 100 gives about 14k
        triangles, the default 400 about 230k.
    Returns vertices (n, 3) float64, faces (m, 3) int64; normals towards +z.
    """
    from scipy.spatial import Delaunay

    a, b = 80.0, 100.0
    h = 2.0 * b / resolution
    # equilateral lattice inside the ellipse, at least about h/2 from it, plus points every h on the ellipse
    rows = np.arange(-b, b + h, h * np.sqrt(3.0) / 2.0)
    cols = np.arange(-a - h, a + h, h)
    yy, xx = np.meshgrid(rows, cols, indexing="ij")
    xx = xx + 0.5 * h * (np.arange(len(rows)) % 2)[:, None]
    x, y = xx.ravel(), yy.ravel()
    rho = np.hypot(x / a, y / b)
    keep = (1.0 - rho) * min(a, b) > 0.55 * h
    perimeter = np.pi * (3 * (a + b) - np.sqrt((3 * a + b) * (a + 3 * b)))
    t = np.linspace(0.0, 2.0 * np.pi, int(np.ceil(perimeter / h)), endpoint=False)
    xy = np.concatenate([np.column_stack([x[keep], y[keep]]), np.column_stack([a * np.cos(t), b * np.sin(t)])])
    tri = Delaunay(xy).simplices.astype(np.int64)
    d1, d2 = xy[tri[:, 1]] - xy[tri[:, 0]], xy[tri[:, 2]] - xy[tri[:, 0]]
    flip = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0] < 0
    tri[flip] = tri[flip][:, ::-1]
    z = _face_height(xy[:, 0], xy[:, 1], a, b)
    z = z + np.random.default_rng(seed).normal(0.0, noise, len(z))
    return np.column_stack([xy, z]).astype(np.float64), tri


def _face_height(x: np.ndarray, y: np.ndarray, a: float, b: float) -> np.ndarray:
    """Height (N,) in mm of the face at (x, y): forehead towards +y, chin towards -y."""

    def bump(x0, y0, sx, sy, height):
        return height * np.exp(-0.5 * (((x - x0) / sx) ** 2 + ((y - y0) / sy) ** 2))

    r2 = np.minimum((x / a) ** 2 + (y / b) ** 2, 1.0)
    z = 70.0 * (np.sqrt(1.12 - r2) - np.sqrt(0.12)) / (np.sqrt(1.12) - np.sqrt(0.12))
    z += bump(0, -8, 8, 18, 22.0) + bump(0, -24, 9, 6, 8.0)  # nose ridge and tip
    z += 7.0 * np.exp(-0.5 * ((y - 32) / 5.0) ** 2) * np.exp(-0.5 * (x / 34.0) ** 4)  # brow ridge
    z -= bump(30, 18, 11, 8, 13.0) + bump(-30, 18, 11, 8, 13.0)  # eye sockets
    z += bump(0, -47, 17, 4, 5.0) + bump(0, -58, 15, 4, 5.5) - bump(0, -52.5, 20, 1.5, 2.5)  # lips and crease
    z += bump(38, -22, 18, 18, 8.0) + bump(-38, -22, 18, 18, 8.0)  # cheeks
    return z


def genus2(resolution: int = 260, blend: float = 5.0) -> Mesh:
    """A double torus, about 144 x 80 x 20 mm: two tori fused side by side, closed, genus 2.

    Hard: two handles (cut graphs need four loops), a saddle region where the tubes merge, and tubes thin
    compared with the body (radius 10 mm on a 144 mm part).
    resolution : grid cells across the 144 mm length: 72 gives about 15k triangles, the default 260 about 200k.
    Returns vertices (n, 3) float64, faces (m, 3) int64.
    """
    m = _Implicit(resolution)
    for cx in (-32.0, 32.0):
        m.union(_torus((cx, 0.0, 0.0), (0, 0, 1), 30.0, 10.0), blend, box=((cx - 40, -40, -10), (cx + 40, 40, 10)))
    return m.mesh()


def teapot(resolution: int = 230, handle: bool = True) -> Mesh:
    """An open teapot, about 210 x 140 x 110 mm: a single-sheet pot wall open at the rim, with a spout open at
    its tip and a handle; two boundary loops (rim, spout tip), genus 1 with the handle (0 without).

    Hard: open boundaries of very different sizes (a 80 mm rim, a 10 mm spout tip), a tube (the spout) that
    must be cut along its length to flatten, a hole in the body wall where the spout joins, a handle loop,
    and a bulging doubly curved body. Built as the outer skin of the union solid (marching cubes), clipped
    by the rim plane and by the plane across the spout tip.
    resolution : grid cells across the 210 mm length: 65 gives about 16k triangles, the default 230 about 195k.
    Returns vertices (n, 3) float64, faces (m, 3) int64; normals point out of the pot.
    """
    rim_z, cap_z = 110.0, 124.0
    m = _Implicit(resolution)

    def body(p: np.ndarray) -> np.ndarray:
        z = p[:, 2]
        g = np.exp(-(((z - 50.0) / 40.0) ** 2))
        r, dr = 36.0 + 34.0 * g, -34.0 * g * 2.0 * (z - 50.0) / 1600.0
        return (np.hypot(p[:, 0], p[:, 1]) - r) / np.sqrt(1.0 + dr * dr)

    m.union(body, box=((-71, -71, -1), (71, 71, cap_z + 1)))
    spout, box = _tube(_bezier((30, 0, 30), (85, 0, 38), (112, 0, 96), np.linspace(0.0, 1.0, 13)),
                       np.linspace(14.0, 5.0, 13))
    m.union(spout, 5.0, box=box)
    if handle:
        ring = _torus((-64.0, 0.0, 58.0), (0, 1, 0), 27.0, 6.0)
        keep_out = _half_space((1, 0, 0), -46.0)
        m.union(lambda p: np.maximum(ring(p), keep_out(p)), 4.0, box=((-97, -6, 25), (-46, 6, 91)))
    m.intersect(_half_space((0, 0, -1), 0.0), 4.0).intersect(_half_space((0, 0, 1), cap_z), 2.0)
    surf, spacing = m.polydata()
    # open the spout across the tube where the curve parameter is 0.93 (normal along the tangent), then the rim
    t = 0.93
    tip = _bezier((30, 0, 30), (85, 0, 38), (112, 0, 96), [t])[0]
    tangent = 2 * (1 - t) * (np.array([85, 0, 38]) - [30, 0, 30]) + 2 * t * (np.array([112, 0, 96]) - [85, 0, 38])
    surf = _clip(_clip(surf, tip, tangent, spacing), (0, 0, rim_z), (0, 0, 1), spacing)
    return _largest_component(np.asarray(surf.points, dtype=np.float64), _faces_of(surf))


def figure(resolution: int = 200) -> Mesh:
    """A toy figure, about 110 x 46 x 190 mm, modelled as game and CAD exports have them: 14 closed parts
    (torso, head, hat, nose, two eyes, arms, hands, legs and feet) meshed apart and left running into each
    other, without a union, so the mesh is 14 closed shells that cross one another.

    Hard: where two shells cross, a piece's outline on one passes through the pieces of the other (a seam
    check by proximity sees a seam there that is none), small parts (eyes, nose) sink half into a larger
    one, limbs sink into the torso, and each part is closed on its own inside the others.
    resolution : grid cells across the 190 mm height, every part meshed at that spacing (at least 10 cells
        across a part): 70 gives about 18k triangles, the default 200 about 120k.
    Returns vertices (n, 3) float64, faces (m, 3) int64; normals point out of each part.
    """
    spacing = 190.0 / resolution
    parts: list[tuple[Sdf, tuple]] = [
        (_ellipsoid((0, 0, 95), (30, 20, 40)), ((-30, -20, 55), (30, 20, 135))),
        (_ellipsoid((0, 0, 152), (20, 18, 22)), ((-20, -18, 130), (20, 18, 174))),
        (_cylinder_z((0, 0), 166.0, 190.0, 15.0, rounding=2.0), ((-15, -15, 166), (15, 15, 190))),
        (_ellipsoid((0, -19, 149), (4, 7, 4)), ((-4, -26, 145), (4, -12, 153))),
    ]
    for side in (1.0, -1.0):
        parts += [
            (_ellipsoid((7 * side, -15, 158), (4.5, 4.5, 4.5)),
             ((7 * side - 4.5, -19.5, 153.5), (7 * side + 4.5, -10.5, 162.5))),
            (_round_cone((26 * side, 0, 118), (48 * side, -6, 72), 8.0, 6.0),
             ((min(18 * side, 54 * side), -12, 66), (max(18 * side, 54 * side), 8, 126))),
            (_ellipsoid((50 * side, -7, 64), (6, 5, 8)), ((50 * side - 6, -12, 56), (50 * side + 6, -2, 72))),
            (_round_cone((13 * side, 0, 65), (15 * side, 0, 14), 11.0, 8.0),
             ((min(2 * side, 26 * side), -11, 6), (max(2 * side, 26 * side), 11, 76))),
            (_ellipsoid((15 * side, -8, 6), (9, 15, 6)), ((15 * side - 9, -23, 0), (15 * side + 9, 7, 12))),
        ]
    vertices, faces, count = [], [], 0
    for sdf, box in parts:
        longest = float(np.max(np.subtract(box[1], box[0])))
        m = _Implicit(max(10, int(np.ceil(longest / spacing))))
        v, f = m.union(sdf, box=box).mesh()
        vertices.append(v)
        faces.append(f + count)
        count += len(v)
    return np.vstack(vertices), np.vstack(faces)


def _clip(surf, origin, normal, spacing: float):
    """surf without its part on the positive side of the plane through origin (3,) with normal (3,).

    Vertices closer to the plane than 15 % of the grid spacing are first pushed off it along the normal, so the
    cut makes no slivers (the shape moves by at most 0.15 spacing)."""
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    pts = np.asarray(surf.points, dtype=np.float64)
    d = (pts - np.asarray(origin, float)) @ n
    delta = 0.15 * spacing
    near = np.abs(d) < delta
    pts[near] += (np.where(d[near] < 0, -delta, delta) - d[near])[:, None] * n
    surf = surf.copy()
    surf.points = pts
    return surf.clip(normal=n, origin=origin, invert=True).triangulate().clean()


# The hand of branching_scan: knuckle x, direction (degrees from +y), length, base and tip radius.
_FINGERS = ((-33.0, -11.0, 70.0, 8.5, 6.5), (-11.0, -3.5, 88.0, 9.5, 7.0),
            (11.0, 3.5, 95.0, 9.5, 7.0), (33.0, 11.0, 86.0, 9.0, 7.0))

BRANCHING_SCAN_1M = 700  # branching_scan(resolution=BRANCHING_SCAN_1M): about 1,000,000 triangles, 0.6 GB peak


def branching_scan(resolution: int = 280, noise: float = 0.05, seed: int = 11) -> Mesh:
    """A scanned hand, about 157 x 255 x 47 mm: palm, four fingers, a thumb and a wrist stub; closed, genus 0.

    Hard: five branches off a flat palm (each needs its own seams), narrow clefts between the fingers, joints
    as smooth-min necks, normal noise of ``noise`` mm on every vertex (seed ``seed``), and, for the benchmark,
    size: resolution=BRANCHING_SCAN_1M (700, cell 0.37 mm) gives about a million triangles (1,007,164) in about
    0.6 GB peak memory (the field is sampled finely only near the surface).
    resolution : grid cells across the 256 mm length: 90 gives about 17k triangles, the default 280 about 160k.
    Returns vertices (n, 3) float64, faces (m, 3) int64.
    """
    m = _Implicit(resolution)
    m.union(_box((0, 2, 0), (42, 46, 12), rounding=9.0), box=((-42, -44, -12), (42, 48, 12)))
    wrist = _scaled(_round_cone((0, -40, 0), (0, -88, 0), 30.0, 27.0), (1.0, 1.0, 0.55))
    m.union(wrist, 6.0, box=((-30, -115, -17), (30, -10, 17)))
    m.union(_ellipsoid((-28, -14, -3), (22, 30, 14)), 6.0, box=((-50, -44, -17), (-6, 16, 11)))  # thenar
    for x0, angle, length, r0, r1 in _FINGERS:
        direction = _rotation("z", -angle)[:, 1]
        _chain(m, np.array([x0, 42.0, 0.0]), direction, length, r0, r1, curl=8.0, blend=6.0)
    thumb = _rotation("z", 48.0)[:, 1]
    _chain(m, np.array([-40.0, -20.0, -2.0]), thumb, 72.0, 11.5, 8.0, curl=5.0, blend=6.0)
    v, f = m.mesh()
    return _normal_noise(v, f, noise, seed), f


def _chain(m: _Implicit, base: np.ndarray, direction: np.ndarray, length: float, r0: float, r1: float,
           curl: float, blend: float) -> None:
    """Add a finger to m: three tapered phalanges (45, 30, 25 % of length) from base along direction (3,),
    each bent down by curl degrees more than the last, blended into the body with blend mm."""
    axis = np.cross(direction, [0.0, 0.0, 1.0])
    axis /= np.linalg.norm(axis)
    joints, d, p = [base], np.asarray(direction, float), base
    for i, share in enumerate((0.45, 0.30, 0.25)):
        c, s = np.cos(np.radians(curl * (i + 1))), np.sin(np.radians(curl * (i + 1)))
        bent = c * d - s * np.cross(axis, d)  # Rodrigues about axis (d is perpendicular to it)
        p = p + share * length * bent
        joints.append(p)
    radii = np.linspace(r0, r1, len(joints))
    for i in range(3):
        a, b = joints[i], joints[i + 1]
        m.union(_round_cone(a, b, radii[i], radii[i + 1]), blend if i == 0 else 1.5,
                box=(np.minimum(a, b) - radii[i], np.maximum(a, b) + radii[i]))


CORPUS: dict[str, Callable[..., Mesh]] = {
    "animal": animal,
    "mug": mug,
    "bracket": bracket,
    "face": face,
    "genus2": genus2,
    "teapot": teapot,
    "branching_scan": branching_scan,
    "figure": figure,
}

# keyword arguments of the fast versions (about 5k-20k triangles, well under 3 s each) for tests
SMALL: dict[str, dict] = {
    "animal": {"resolution": 85},
    "mug": {"resolution": 40},
    "bracket": {"resolution": 40},
    "face": {"resolution": 100},
    "genus2": {"resolution": 72},
    "teapot": {"resolution": 65},
    "branching_scan": {"resolution": 90},
    "figure": {"resolution": 70},
}


# --- validation ----------------------------------------------------------------------------------------------


def _signed_volume(v: np.ndarray, f: np.ndarray) -> float:
    """Volume enclosed by the triangles (positive when a closed mesh has outward normals)."""
    return float(np.einsum("ij,ij->i", v[f[:, 0]], np.cross(v[f[:, 1]], v[f[:, 2]])).sum() / 6.0)


def mesh_facts(v: np.ndarray, f: np.ndarray) -> dict:
    """Topology and hygiene of a triangle mesh: vertices v (n, 3), faces f (m, 3).

    Returns a dict: triangles, vertices, components, boundary_loops, euler (V - E + F), genus (of the
    orientable surface, from euler = 2 components - 2 genus - boundary_loops), edge_manifold (no edge in more
    than two faces), vertex_manifold (every vertex fan is one disk or half disk), oriented (no directed edge
    twice, i.e. neighbours agree), signed_volume (mm^3; positive = outward normals, when closed), closed,
    bbox_diagonal (mm), min_area (mm^2), min_quality (4 sqrt(3) area / sum of squared edges: 1 equilateral,
    0 flat), degenerate (faces with a repeated vertex or zero area), duplicate_faces, duplicate_vertices (equal
    coordinates), unused_vertices.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    v, f = np.asarray(v, dtype=np.float64), np.asarray(f, dtype=np.int64)
    n, m = len(v), len(f)
    directed, pair = _half_edge_pairs(f)
    keys, uses = np.unique(_edge_keys(directed, undirected=True), return_counts=True)
    span = np.int64(directed.max()) + 1 if m else np.int64(1)
    edges = np.column_stack([keys // span, keys % span])
    boundary = edges[uses == 1]
    loops = 0
    if len(boundary):
        bv, bi = np.unique(boundary.ravel(), return_inverse=True)
        bi = bi.reshape(-1, 2)
        graph = coo_matrix((np.ones(len(bi)), (bi[:, 0], bi[:, 1])), shape=(len(bv), len(bv)))
        loops = connected_components(graph, directed=False)[0]
    graph = coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(n, n))
    used = np.zeros(n, bool)
    used[f.ravel()] = True
    components = connected_components(graph, directed=False)[0] - int((~used).sum())
    euler = int(used.sum()) - len(edges) + m

    # vertex fans: corners (face, vertex) joined across every edge with two faces; one fan per vertex
    edge_manifold = bool(np.all(uses <= 2))
    vertex_manifold = edge_manifold
    if edge_manifold and m:
        fa, fb = pair[:, 0] % m, pair[:, 1] % m
        joins = []
        for end in (0, 1):  # join the corners of each end vertex of the shared edge in the two faces
            vert = directed[pair[:, 0], end][:, None]
            joins.append(np.column_stack([3 * fa + np.argmax(f[fa] == vert, axis=1),
                                          3 * fb + np.argmax(f[fb] == vert, axis=1)]))
        links = np.concatenate(joins)
        graph = coo_matrix((np.ones(len(links)), (links[:, 0], links[:, 1])), shape=(3 * m, 3 * m))
        fan = connected_components(graph, directed=False)[1]
        fans = np.unique(f.ravel().astype(np.int64) * (3 * m) + fan) // (3 * m)  # the vertex of each fan
        vertex_manifold = bool(np.all(np.bincount(fans, minlength=n)[used] == 1))

    area = 0.5 * _norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]))
    squares = sum(np.einsum("ij,ij->i", d, d) for d in (v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 1]],
                                                         v[f[:, 0]] - v[f[:, 2]]))
    quality = 4.0 * np.sqrt(3.0) * area / np.maximum(squares, 1e-300)  # 1 for an equilateral triangle
    repeated = (f[:, 0] == f[:, 1]) | (f[:, 1] == f[:, 2]) | (f[:, 0] == f[:, 2])
    return {
        "triangles": m,
        "vertices": n,
        "components": int(components),
        "boundary_loops": int(loops),
        "euler": euler,
        "genus": (2 * int(components) - int(loops) - euler) // 2,
        "edge_manifold": edge_manifold,
        "vertex_manifold": vertex_manifold,
        "oriented": len(np.unique(_edge_keys(directed, undirected=False))) == len(directed),
        "closed": len(boundary) == 0,
        "signed_volume": _signed_volume(v, f) if m else 0.0,
        "bbox_diagonal": float(np.linalg.norm(v.max(axis=0) - v.min(axis=0))) if n else 0.0,
        "min_area": float(area.min()) if m else 0.0,
        "min_quality": float(quality.min()) if m else 0.0,
        "degenerate": int((repeated | (area <= 0.0)).sum()),
        "duplicate_faces": m - _distinct_rows(np.sort(f, axis=1)),
        "duplicate_vertices": n - _distinct_rows(v),
        "unused_vertices": int((~used).sum()),
    }
