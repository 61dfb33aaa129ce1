"""Write the sample surfaces into sample_surfaces/ (deterministic: the same bytes every run).

    .venv/bin/python scripts/make_samples.py [OUT_DIR]

Grid convention: points[i, j] with i along v (rows) and j along u (columns). Along a closed
direction the last column (or row) repeats the first one exactly, bit for bit.
Units are millimetres throughout.
"""

from __future__ import annotations

import io
import sys
import zipfile
from pathlib import Path

import numpy as np

__all__ = [
    "sphere",
    "torus",
    "cylinder",
    "cone_frustum",
    "saddle",
    "fender",
    "vase",
    "write_npz",
    "write_grid_csv",
    "write_vts",
    "shoe_last_point",
    "shoe_last_sections",
    "shoe_last_truth",
    "pebble_mesh",
    "write_ply",
    "hull_panel_step",
    "write_sections_csv",
    "main",
]

Grid = tuple[np.ndarray, np.ndarray, np.ndarray]  # points (nv, nu, 3), u (nu,), v (nv,)


def _close_u(points: np.ndarray) -> np.ndarray:
    """Make the last column repeat the first exactly (cos/sin of 2 pi are not exactly 1 and 0)."""
    points[:, -1] = points[:, 0]
    return points


def _revolve(radius: np.ndarray, height: np.ndarray, nu: int) -> tuple[np.ndarray, np.ndarray]:
    """Surface of revolution about z, closed in u: points (nv, nu, 3) and u (nu,) in radians.

    radius, height : (nv,) the meridian, row by row
    """
    u = np.linspace(0.0, 2.0 * np.pi, nu)
    points = np.empty((len(radius), nu, 3))
    points[..., 0] = radius[:, None] * np.cos(u)[None, :]
    points[..., 1] = radius[:, None] * np.sin(u)[None, :]
    points[..., 2] = height[:, None]
    return _close_u(points), u


def sphere(radius: float = 100.0, nu: int = 361, nv: int = 181) -> Grid:
    """Longitude 0..360 deg along u (closed), latitude -90..90 deg along v; the first and last
    rows are the poles, each one point. u, v in radians."""
    u = np.linspace(0.0, 2.0 * np.pi, nu)
    v = np.linspace(-0.5 * np.pi, 0.5 * np.pi, nv)
    cv = np.cos(v)
    cv[[0, -1]] = 0.0  # cos(+-pi/2) is 6e-17, not 0: collapse the poles exactly
    points = np.empty((nv, nu, 3))
    points[..., 0] = radius * cv[:, None] * np.cos(u)[None, :]
    points[..., 1] = radius * cv[:, None] * np.sin(u)[None, :]
    points[..., 2] = radius * np.sin(v)[:, None]
    points[0] = (0.0, 0.0, -radius)
    points[-1] = (0.0, 0.0, radius)
    return _close_u(points), u, v


def torus(major: float = 100.0, minor: float = 30.0, nu: int = 361, nv: int = 181) -> Grid:
    """u around the z axis (closed), v around the tube (closed, starting on the outer equator);
    each row (iso-v curve) is a circle about z. u, v in radians."""
    u = np.linspace(0.0, 2.0 * np.pi, nu)
    v = np.linspace(0.0, 2.0 * np.pi, nv)
    ring = major + minor * np.cos(v)
    points = np.empty((nv, nu, 3))
    points[..., 0] = ring[:, None] * np.cos(u)[None, :]
    points[..., 1] = ring[:, None] * np.sin(u)[None, :]
    points[..., 2] = (minor * np.sin(v))[:, None]
    points[-1] = points[0]
    return _close_u(points), u, v


def cylinder(radius: float = 50.0, height: float = 200.0, nu: int = 181, nv: int = 41) -> Grid:
    """u around (closed, radians), v along the height z = 0..height (v = z)."""
    z = np.linspace(0.0, height, nv)
    points, u = _revolve(np.full(nv, radius), z, nu)
    return points, u, z


def cone_frustum(
    half_angle_deg: float = 30.0, r_bottom: float = 80.0, r_top: float = 30.0, nu: int = 361, nv: int = 21
) -> Grid:
    """Frustum about z from radius r_bottom at z = 0 up to r_top; rows run along the slant.

    Slant distances from the apex are s = r / sin(alpha) (160 and 60 for the defaults), so it
    unrolls to an annular sector of angle 2 pi sin(alpha) with radii 60 and 160.
    v is the slant distance from the bottom circle, 0..100.
    """
    alpha = np.radians(half_angle_deg)
    s = np.linspace(r_bottom / np.sin(alpha), r_top / np.sin(alpha), nv)
    z = (s[0] - s) * np.cos(alpha)
    points, u = _revolve(s * np.sin(alpha), z, nu)
    return points, u, s[0] - s


def saddle(half_width: float = 100.0, n: int = 101) -> Grid:
    """Hyperbolic paraboloid z = (x^2 - y^2) / 200 over [-100, 100]^2; x along u, y along v."""
    x = np.linspace(-half_width, half_width, n)
    y = np.linspace(-half_width, half_width, n)
    points = np.empty((n, n, 3))
    points[..., 0] = x[None, :]
    points[..., 1] = y[:, None]
    points[..., 2] = (x[None, :] ** 2 - y[:, None] ** 2) / 200.0
    return points, x, y


def fender(nu: int = 121, nv: int = 81) -> Grid:
    """An open doubly curved panel about 400 x 250 mm: an off-centre patch of the ellipsoid
    x^2/450^2 + y^2/300^2 + z^2/160^2 = 1 (z > 0), so its curvature varies across the patch.
    x along u (columns), y along v (rows); u = x, v = y."""
    a, b, c = 450.0, 300.0, 160.0
    x = np.linspace(-120.0, 280.0, nu)
    y = np.linspace(-125.0, 125.0, nv)
    xx, yy = np.meshgrid(x, y)  # (nv, nu)
    zz = c * np.sqrt(1.0 - (xx / a) ** 2 - (yy / b) ** 2)  # the radicand stays above 0.43
    return np.stack([xx, yy, zz], axis=-1), x, y


def vase(nu: int = 241, nv: int = 121, height: float = 220.0) -> Grid:
    """Surface of revolution, radius 40 + 15 sin(2.5 pi z / height - pi / 2): foot 25, belly 55,
    neck 25, lip 40. Closed in u, open at both ends (no poles); v = z."""
    z = np.linspace(0.0, height, nv)
    r = 40.0 + 15.0 * np.sin(2.5 * np.pi * z / height - 0.5 * np.pi)
    points, u = _revolve(r, z, nu)
    return points, u, z


def write_npz(path: Path, **arrays: np.ndarray | str) -> None:
    """Like np.savez_compressed, but with fixed zip timestamps so the bytes never change."""
    with zipfile.ZipFile(path, "w") as zf:
        for name, value in arrays.items():
            buf = io.BytesIO()
            np.lib.format.write_array(buf, np.asarray(value), allow_pickle=False)
            info = zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            zf.writestr(info, buf.getvalue(), compresslevel=9)


def write_grid_csv(path: Path, points: np.ndarray) -> None:
    """Rows `i,j,x,y,z`, i major; %.17g keeps every float64 exact.

    points : (nv, nu, 3) float
    """
    nv, nu = points.shape[:2]
    i, j = np.divmod(np.arange(nv * nu), nu)
    with open(path, "w", newline="\n") as f:
        f.write("i,j,x,y,z\n")
        table = np.column_stack([i, j, points.reshape(-1, 3)])
        np.savetxt(f, table, fmt=["%d", "%d", "%.17g", "%.17g", "%.17g"], delimiter=",")


def write_vts(path: Path, points: np.ndarray, units: str | None = "mm") -> None:
    """VTK structured grid with dimensions (nu, nv, 1), x (the u index) fastest.

    points : (nv, nu, 3) float
    """
    import pyvista as pv

    nv, nu = points.shape[:2]
    grid = pv.StructuredGrid()
    grid.points = np.ascontiguousarray(points.reshape(-1, 3), dtype=np.float64)
    grid.dimensions = (nu, nv, 1)
    if units:
        grid.field_data["units"] = np.array([units])
    grid.save(str(path), binary=True)


# ----------------------------------------------------------------------------- scans and CAD

LAST_LENGTH, LAST_WIDTH, LAST_HEIGHT = 260.0, 95.0, 90.0


def shoe_last_point(t: np.ndarray, z: np.ndarray) -> np.ndarray:
    """A synthetic shoe last: horizontal outlines (foot shapes, toe towards -y, heel at +y) that
    shrink and move towards the heel as they rise from the flat sole (z = 0) to the flat top
    cut (z = 90). t in [0, 2 pi) runs around an outline counter-clockwise from the toe.
    t, z : broadcastable arrays ; returns (..., 3) float"""
    f = (z / LAST_HEIGHT) ** 1.5
    length = LAST_LENGTH * (1.0 - 0.35 * f)
    width = LAST_WIDTH * (1.0 - 0.3 * z / LAST_HEIGHT)
    shift = 0.15 * LAST_LENGTH * f
    x = 0.5 * width * np.sin(t) * (0.85 + 0.15 * np.cos(t)) + 4.0 * np.sin(2 * t) * (1 - f)
    y = -0.5 * length * np.cos(t) + shift
    return np.stack(np.broadcast_arrays(x, y, z), axis=-1)


def shoe_last_sections(count: int = 37, noise: float = 0.05, seed: int = 3) -> list[np.ndarray]:
    """Closed horizontal sections of the last from the sole to the top cut, as a scanner gives
    them: different point counts and start points, some running clockwise, noise of `noise` mm."""
    rng = np.random.default_rng(seed)
    out = []
    for z in np.linspace(0.0, LAST_HEIGHT, count):
        n = int(rng.integers(160, 260))
        t = (np.arange(n) / n + rng.random()) * 2 * np.pi
        if rng.random() < 0.3:
            t = t[::-1]
        pts = shoe_last_point(t, np.full(n, z))
        out.append(pts + rng.normal(0.0, noise, pts.shape))
    return out


def _fill_outline(loop: np.ndarray) -> np.ndarray:
    """Triangles (t, 3) filling a closed planar outline (k, 3) through its xy projection."""
    import shapely
    from scipy.spatial import cKDTree

    tris = shapely.constrained_delaunay_triangles(shapely.Polygon(loop[:, :2]))
    corners = np.array([np.asarray(g.exterior.coords)[:3] for g in tris.geoms])
    return cKDTree(loop[:, :2]).query(corners.reshape(-1, 2))[1].reshape(-1, 3)


def shoe_last_truth(nt: int = 240, nz: int = 61) -> tuple[np.ndarray, np.ndarray]:
    """The noise-free last as a closed triangle mesh: side wall, flat sole and flat top."""
    t = np.linspace(0.0, 2 * np.pi, nt, endpoint=False)
    z = np.linspace(0.0, LAST_HEIGHT, nz)
    side = shoe_last_point(t[None, :], z[:, None])  # (nz, nt, 3)
    idx = np.arange(nz * nt).reshape(nz, nt)
    a, b = idx[:-1], np.roll(idx, -1, axis=1)[:-1]
    c, d = idx[1:], np.roll(idx, -1, axis=1)[1:]
    faces = [np.stack([a, b, d], -1).reshape(-1, 3), np.stack([a, d, c], -1).reshape(-1, 3)]
    bottom = _fill_outline(side[0])
    top = _fill_outline(side[-1])
    faces += [bottom[:, ::-1], top + (nz - 1) * nt]
    return side.reshape(-1, 3), np.vstack(faces)


def pebble_mesh(seed: int = 5) -> tuple[np.ndarray, np.ndarray]:
    """A closed, smooth, scanned-looking body about 200 x 120 x 90 mm: an egg with a dent and a
    bump, irregular triangles (jittered samples), 0.01 mm of noise. Its longest axis is x."""
    rng = np.random.default_rng(seed)
    nth, nph = 160, 90
    th = np.linspace(0.0, 2 * np.pi, nth, endpoint=False)
    ph = np.linspace(0.0, np.pi, nph)[1:-1]
    T, P = np.meshgrid(th, ph)
    T = T + rng.uniform(-0.3, 0.3, T.shape) * (2 * np.pi / nth)
    P = P + rng.uniform(-0.3, 0.3, P.shape) * (np.pi / nph)

    def body(theta: np.ndarray, phi: np.ndarray) -> np.ndarray:
        x = 100.0 * np.cos(phi) * (1.0 + 0.12 * np.sin(phi) ** 2)
        r = np.sin(phi) * (1.0 + 0.15 * np.cos(phi))
        y = 60.0 * r * np.cos(theta) * (1.0 + 0.06 * np.cos(3 * phi))
        z = 45.0 * r * np.sin(theta) + 6.0 * np.exp(-((x - 20.0) ** 2 + y ** 2) / 900.0) * np.sin(theta).clip(0)
        return np.stack([x, y, z], axis=-1)

    pts = body(T, P).reshape(-1, 3)
    poles = body(np.zeros(2), np.array([0.0, np.pi]))
    verts = np.vstack([pts, poles])
    n_rows = nph - 2
    idx = np.arange(n_rows * nth).reshape(n_rows, nth)
    a, b = idx[:-1], np.roll(idx, -1, axis=1)[:-1]
    c, d = idx[1:], np.roll(idx, -1, axis=1)[1:]
    faces = [np.stack([a, d, b], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)]
    top, bottom = len(pts), len(pts) + 1
    ring0, ring1 = idx[0], idx[-1]
    faces.append(np.column_stack([np.full(nth, top), ring0, np.roll(ring0, -1)]))
    faces.append(np.column_stack([np.full(nth, bottom), np.roll(ring1, -1), ring1]))
    verts = verts + rng.normal(0.0, 0.01, verts.shape)
    return verts, np.vstack(faces)


def write_ply(path: Path, vertices: np.ndarray, faces: np.ndarray, double: bool = False) -> None:
    """Binary little-endian PLY: float32 vertices (enough for 0.001 mm on a 300 mm part; float64 with
    double), int32 faces."""
    kind = "double" if double else "float"
    head = (f"ply\nformat binary_little_endian 1.0\nelement vertex {len(vertices)}\n"
            f"property {kind} x\nproperty {kind} y\nproperty {kind} z\n"
            f"element face {len(faces)}\nproperty list uchar int vertex_indices\nend_header\n").encode()
    rec = np.zeros(len(faces), dtype=[("n", "u1"), ("i", "<i4", 3)])
    rec["n"] = 3
    rec["i"] = faces
    with open(path, "wb") as f:
        f.write(head + np.ascontiguousarray(vertices, dtype="<f8" if double else "<f4").tobytes() + rec.tobytes())


def write_sections_csv(path: Path, sections: list[np.ndarray]) -> None:
    with open(path, "w", newline="\n") as f:
        f.write("section,x,y,z\n")
        for k, s in enumerate(sections):
            np.savetxt(f, np.column_stack([np.full(len(s), k), s]), fmt=["%d", "%.3f", "%.3f", "%.3f"],
                       delimiter=",")


def hull_panel_step(path: Path, truth_path: Path | None = None, truth_size: float = 4.0) -> None:
    """A lofted hull panel about 600 x 250 x 150 mm: one B-spline face through four section curves
    (gmsh / OpenCASCADE), written as STEP; with truth_path, a fine mesh of that STEP file
    (read back like any input, triangles of about truth_size mm) as PLY."""
    import re

    import gmsh

    gmsh.initialize(readConfigFiles=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.model.add("hull")
        wires = []
        for x in (0.0, 200.0, 400.0, 600.0):
            s = x / 600.0
            tags = []
            for t in np.linspace(0.0, 1.0, 7):
                y = (60.0 + 200.0 * t) * (1.0 - 0.3 * s * s)
                z = 150.0 * t**1.6 * (0.8 + 0.2 * s) + 20.0 * s
                tags.append(gmsh.model.occ.addPoint(x, y, z))
            wires.append(gmsh.model.occ.addWire([gmsh.model.occ.addSpline(tags)]))
        gmsh.model.occ.addThruSections(wires, makeSolid=False, makeRuled=False)
        gmsh.model.occ.synchronize()
        gmsh.write(str(path))
    finally:
        gmsh.finalize()
    # the same bytes every run: the header's time stamp is fixed
    text = path.read_bytes()
    text = re.sub(rb"FILE_NAME\('([^']*)','[^']*'", rb"FILE_NAME('\1','2000-01-01T00:00:00'", text)
    path.write_bytes(text)
    if truth_path is None:
        return
    gmsh.initialize(readConfigFiles=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.model.occ.importShapes(str(path))
        gmsh.model.occ.synchronize()
        gmsh.option.setNumber("Mesh.MeshSizeMax", truth_size)
        gmsh.option.setNumber("Mesh.MeshSizeMin", truth_size / 2)
        gmsh.model.mesh.generate(2)
        tags, coords, _ = gmsh.model.mesh.getNodes()
        _, _, elems = gmsh.model.mesh.getElements(2)
        lookup = np.zeros(int(tags.max()) + 1, dtype=np.int64)
        lookup[tags.astype(np.int64)] = np.arange(len(tags))
        faces = lookup[np.asarray(elems[0], dtype=np.int64)].reshape(-1, 3)
        write_ply(truth_path, np.asarray(coords).reshape(-1, 3), faces)
    finally:
        gmsh.finalize()


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    out = Path(args[0]) if args else Path(__file__).resolve().parent.parent / "sample_surfaces"
    out.mkdir(parents=True, exist_ok=True)
    for name, (points, u, v) in {
        "sphere": sphere(),
        "torus": torus(),
        "cylinder": cylinder(),
        "fender": fender(),
        "vase": vase(),
    }.items():
        write_npz(out / f"{name}.npz", points=points, u=u, v=v, units="mm")
    write_grid_csv(out / "cone.csv", cone_frustum()[0])
    write_vts(out / "saddle.vts", saddle()[0], units="mm")
    # scans and CAD: the truths the checks compare against live in truth/ (not inputs themselves)
    truth = out / "truth"
    truth.mkdir(exist_ok=True)
    write_sections_csv(out / "shoe_last.csv", shoe_last_sections())
    write_ply(truth / "shoe_last.ply", *shoe_last_truth())
    write_ply(out / "pebble.ply", *pebble_mesh())
    hull_panel_step(out / "hull_panel.step", truth / "hull_panel.ply")
    for f in sorted(p for p in out.rglob("*") if p.is_file()):
        print(f"{str(f.relative_to(out)):22s} {f.stat().st_size / 1e6:6.3f} MB")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
