"""Pictures of a result, for people: the stripes in 3D coloured by their deviation from the surface
(NAME.preview.png, pyvista off screen), and the flat layout on the sheet (NAME.pattern.png, matplotlib).

Both libraries load on first use. The 3D picture needs no display: VTK renders off screen through
EGL (or OSMesa) when there is no X server, and through an X server (or Xvfb) when there is one.

The deviation shown is measured here, not taken from the report: every stripe triangle is split
into a lattice of sub-triangles and each lattice point's exact distance to the input surface is
the colour, so the picture shows where inside a stripe it leaves the surface (zero along the
directrices, largest between them). Without a surface to measure against, each stripe is one
colour, its reported maximum deviation.
"""

from __future__ import annotations

import os
import threading
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .distance import points_to_triangles
from .model import Pattern

__all__ = [
    "FlatDrawing",
    "PREVIEW_SUFFIX",
    "PATTERN_SUFFIX",
    "surface_triangles",
    "grid_triangles",
    "refine_triangles",
    "deviation_mesh",
    "render_preview",
    "flat_drawings",
    "flat_drawings_from_obj",
    "draw_flat",
    "draw_pattern",
    "write_previews",
]

PREVIEW_SUFFIX = "preview.png"
PATTERN_SUFFIX = "pattern.png"
COLOURMAP = "viridis"
CAP_HEIGHT = 0.7  # of a font's size: the height of its capitals
SMALLEST_LABEL = 4.0  # points: the smallest id written in the flat picture
OVER_COLOUR = "#ff00ff"  # deviation above the tolerance: a colour no part of the map has
BOUNDARY_COLOUR = "#e41a1c"  # stripe boundaries: red stands out on every part of viridis
STYLE_LINE_COLOUR = "#ff7f00"  # the designer's style lines (--cuts): orange, thicker than the stripe boundaries
_RENDER_LOCK = threading.Lock()  # VTK is not thread-safe (Dask runs tasks in threads)


# ---- deviation on the stripes -----------------------------------------------------------------


def grid_triangles(points: np.ndarray) -> np.ndarray:
    """The two triangles of every grid quad: points (nv, nu, 3) -> (2 (nv-1)(nu-1), 3, 3)."""
    p = np.asarray(points, float)
    a, b, c, d = p[:-1, :-1], p[:-1, 1:], p[1:, :-1], p[1:, 1:]
    return np.concatenate([np.stack([a, b, d], -2).reshape(-1, 3, 3), np.stack([a, d, c], -2).reshape(-1, 3, 3)])


def _spline_grid(surface: Any, max_triangles: int) -> np.ndarray | None:
    """The interpolating surface (GridSurface) sampled up to 4x as densely as its grid, so the
    picture measures against the same smooth surface as the report, not the grid's facets."""
    grid = np.asarray(surface.points, float)
    nv, nu = grid.shape[:2]
    factor = int(np.clip(np.floor(np.sqrt(max_triangles / (2.0 * max(nv - 1, 1) * max(nu - 1, 1)))), 1, 4))
    if factor == 1:
        return None
    v0, v1 = surface.v_range
    count = factor * (nu - 1) + 1
    curves = surface.curves(np.linspace(v0, v1, factor * (nv - 1) + 1), counts=np.full(factor * (nv - 1) + 1, count))
    rows = [np.broadcast_to(c.points, (count, 3)) if len(c.points) == 1 else c.points for c in curves]
    if any(r.shape != (count, 3) for r in rows):
        return None
    return np.stack(rows)


def surface_triangles(surface: Any, max_triangles: int = 300_000) -> np.ndarray | None:
    """The input surface as triangles (t, 3, 3) to measure against, or None when unknown.

    Takes a GridSurface (its spline, sampled densely), a grid (nv, nu, 3) array or an object with
    such a ``points`` grid (GridInput), or one with ``vertices`` (n, 3) and ``faces`` (t, 3) (a mesh).
    """
    vertices, faces = getattr(surface, "vertices", None), getattr(surface, "faces", None)
    if vertices is not None and faces is not None:
        v, f = np.asarray(vertices, float), np.asarray(faces, int)
        if v.ndim == 2 and v.shape[1] == 3 and f.ndim == 2 and f.shape[1] == 3 and len(f):
            return v[f]
        return None
    grid = surface if isinstance(surface, np.ndarray) else getattr(surface, "points", None)
    if grid is None:
        return None
    p = np.asarray(grid, float)
    if p.ndim != 3 or p.shape[2] != 3 or min(p.shape[:2]) < 2:
        return None
    if hasattr(surface, "curves") and hasattr(surface, "v_range"):
        try:
            dense = _spline_grid(surface, max_triangles)
        except (AttributeError, TypeError, ValueError):  # another kind of surface: its grid will do
            dense = None
        if dense is not None:
            p = dense
    return grid_triangles(p)


def _lattice(order: int) -> tuple[np.ndarray, np.ndarray]:
    """Barycentric weights (m, 3) of the lattice points of one triangle split `order` times along
    each edge, and its sub-triangles (order**2, 3) into them."""
    ij = [(i, j) for i in range(order + 1) for j in range(order + 1 - i)]
    index = {p: k for k, p in enumerate(ij)}
    weights = np.array([(order - i - j, i, j) for i, j in ij], float) / order
    tris = []
    for i, j in ij:
        if i + j < order:
            tris.append((index[i, j], index[i + 1, j], index[i, j + 1]))
        if i + j < order - 1:
            tris.append((index[i + 1, j], index[i + 1, j + 1], index[i, j + 1]))
    return weights, np.array(tris, int)


def refine_triangles(corners: np.ndarray, order: int) -> tuple[np.ndarray, np.ndarray]:
    """Split every triangle into order**2 sub-triangles.

    corners : (t, 3, 3) float
    returns : points (t * m, 3) float, faces (t * order**2, 3) int into them (each triangle keeps
              its own lattice points; neighbours' edge points coincide)
    """
    weights, sub = _lattice(max(1, int(order)))
    points = np.einsum("mk,tkd->tmd", weights, corners).reshape(-1, 3)
    faces = (sub[None, :, :] + (np.arange(len(corners)) * len(weights))[:, None, None]).reshape(-1, 3)
    return points, faces


def deviation_mesh(pattern: Pattern, surface_tri: np.ndarray | None, max_points: int = 100_000
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The stripes as one triangle mesh with a deviation per point.

    returns points (n, 3), faces (f, 3) int, deviation (n,) float, piece (f,) int (index into
    pattern.pieces). With surface_tri (t, 3, 3) the deviation is each point's exact distance to
    it, on a lattice as fine as max_points allows; without, every point of a piece carries the
    piece's reported maximum deviation. A planar cap (a piece at one level, without rulings)
    always carries its reported deviation: it was measured against the part of the input beyond
    its section, which the surface given here need not include (a section CSV's cap is its own).
    """
    corners = [pattern.points_3d[p.vertex_ids[p.triangles]] for p in pattern.pieces]
    counts = np.array([len(c) for c in corners], dtype=int)
    owner = np.repeat(np.arange(len(corners)), counts)
    tri = np.concatenate(corners) if corners else np.zeros((0, 3, 3))
    reported = np.repeat([p.stats.max_deviation for p in pattern.pieces], counts).astype(float)
    planar = np.repeat([_is_planar_cap(p) for p in pattern.pieces], counts).astype(bool)
    if surface_tri is None or len(tri) == 0:
        planar = np.ones(len(tri), dtype=bool)
    # once merged, a lattice of order q has about q**2 / 2 points per triangle
    order = int(np.clip(np.round(np.sqrt(2.0 * max_points / max((~planar).sum(), 1))), 2, 8))
    points, faces = refine_triangles(tri[~planar], order)
    points, faces = _merge_points(points, faces)
    values = points_to_triangles(points, surface_tri) if len(points) and surface_tri is not None else np.zeros(0)
    flat_points, flat_faces = refine_triangles(tri[planar], 1)
    return (np.vstack([points, flat_points]), np.vstack([faces, flat_faces + len(points)]),
            np.concatenate([values, np.repeat(reported[planar], 3)]),
            np.concatenate([np.repeat(owner[~planar], order * order), owner[planar]]))


def _strain_limit(pattern: Pattern) -> float:
    """--max-strain of an elastic pattern, else 0."""
    report = pattern.report if isinstance(pattern.report, dict) else {}
    summary = report.get("summary")
    return float(summary.get("strain_limit") or 0.0) if isinstance(summary, dict) else 0.0


def _piece_strain(piece: Any, points_3d: np.ndarray) -> np.ndarray:
    """(t,) the strain of each triangle of a flat piece, put onto its 3D shape."""
    from .elastic.strain import triangle_strain

    tri = np.asarray(piece.triangles, int)
    return triangle_strain(points_3d[np.asarray(piece.vertex_ids)[tri]], np.asarray(piece.flat, float)[tri])


def _is_planar_cap(piece: Any) -> bool:
    v0, v1 = piece.stats.v_range
    return v0 == v1 and piece.stats.rulings == 0


def _headline(pattern: Pattern, noun: str, units: str, tolerance: float | None, tolerance_unit: str) -> str:
    """'NAME: N nouns, max deviation D units (tolerance T)': the first line of either picture."""
    report = pattern.report if isinstance(pattern.report, dict) else {}
    summary = report.get("summary", {}) if isinstance(report.get("summary"), dict) else {}
    text = f"{pattern.name}: {_count(len(pattern.pieces), noun)}"
    if summary.get("max_deviation") is not None:
        text += f", max deviation {summary['max_deviation']:.3g} {units}"
    if tolerance:
        text += f" (tolerance {float(tolerance):g}{tolerance_unit})"
    return text


def _merge_points(points: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Points equal to round-off (1e-9 of the size) made one, so the mesh is connected and each
    lattice point along a shared edge is measured once."""
    if len(points) == 0:
        return points, faces
    size = float(np.ptp(points, axis=0).max()) or 1.0
    keys = np.round(points / (1e-9 * size)).astype(np.int64)
    _, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    return points[first], inverse.reshape(-1)[faces]


def _headless() -> None:
    """Render off screen: no window, and no warning about a missing X server (VTK then falls back
    to EGL or OSMesa by itself). Where only Xvfb can render, start it."""
    import pyvista as pv

    pv.OFF_SCREEN = True
    if not os.environ.get("DISPLAY"):
        from vtkmodules.vtkCommonCore import vtkLogger

        vtkLogger.SetStderrVerbosity(vtkLogger.VERBOSITY_ERROR)
        if os.environ.get("FLATTEN_XVFB") and hasattr(pv, "start_xvfb"):
            import shutil

            if shutil.which("Xvfb"):
                pv.start_xvfb()


def render_preview(pattern: Pattern, png: Path, surface_tri: np.ndarray | None = None,
                   tolerance: float | None = None, size: tuple[int, int] = (1400, 1000)) -> Path:
    """Draw the stripes in 3D, coloured by deviation, with a scalar bar and each piece's boundary
    in red; write the picture to ``png``. Returns the path."""
    report = pattern.report if isinstance(pattern.report, dict) else {}
    tolerance = float(tolerance if tolerance is not None else report.get("tolerance") or 0.0) or None
    units = report.get("units", "")
    limit = _strain_limit(pattern)
    if limit:  # elastic pieces: coloured by the strain of each triangle
        faces = np.vstack([p.vertex_ids[p.triangles] for p in pattern.pieces])
        points, faces = pattern.points_3d, faces
        values = np.concatenate([_piece_strain(p, pattern.points_3d) for p in pattern.pieces])
        top = limit
    else:
        points, faces, values, _ = deviation_mesh(pattern, surface_tri)
        top = float(tolerance) if tolerance else float(values.max(initial=0.0)) or 1.0

    with _RENDER_LOCK:
        _headless()
        import pyvista as pv

        cells = np.hstack([np.full((len(faces), 1), 3), faces]).ravel()
        mesh = pv.PolyData(points, cells)
        scalar = "strain" if limit else "deviation"
        if limit:
            mesh.cell_data[scalar] = values
        else:
            mesh.point_data[scalar] = values
        plotter: Any = pv.Plotter(off_screen=True, window_size=list(size))
        try:
            plotter.set_background("white")
            title = "strain" if limit else f"deviation ({units})" if units else "deviation"
            plotter.add_mesh(
                mesh, scalars=scalar, cmap=COLOURMAP, clim=[0.0, top], above_color=OVER_COLOUR,
                smooth_shading=True, show_scalar_bar=True,
                scalar_bar_args={"title": title, "color": "black", "vertical": True, "fmt": "%.3g",
                                 "position_x": 0.86, "position_y": 0.15, "height": 0.7, "width": 0.06,
                                 "title_font_size": 18, "label_font_size": 16, "n_labels": 6,
                                 "above_label": "over"},
            )
            loops = []
            for piece in pattern.pieces:
                ring = pattern.points_3d[piece.vertex_ids[piece.outline]]
                loops.append(np.vstack([ring, ring[:1]]))
            if loops:
                plotter.add_mesh(_polylines(pv, loops), color=BOUNDARY_COLOUR, line_width=2.0)
            if pattern.style_lines:  # the designer's own seams (--cuts), over the pieces' outlines
                plotter.add_mesh(_polylines(pv, pattern.style_lines), color=STYLE_LINE_COLOUR, line_width=5.0,
                                 render_lines_as_tubes=True)
            caption = _headline(pattern, "elastic piece" if limit else "stripe", units, tolerance, f" {units}")
            if limit:
                caption += f"; max strain {float(report['summary'].get('max_strain', 0.0)):.3g} (limit {limit:g})"
            elif surface_tri is None:
                caption += " - colour: each stripe's maximum"
            plotter.add_text(caption, position="upper_left", font_size=12, color="black")
            plotter.view_isometric()
            plotter.reset_camera()
            plotter.camera.zoom(1.05)
            Path(png).parent.mkdir(parents=True, exist_ok=True)
            _screenshot(plotter, Path(png))
        finally:
            plotter.close()
    return Path(png)


def _count(n: int, noun: str) -> str:
    return f"{n} {noun}" + ("" if n == 1 else "s")


def _polylines(pv: Any, loops: Sequence[np.ndarray]) -> Any:
    points = np.vstack(loops)
    starts = np.cumsum([0] + [len(loop) for loop in loops[:-1]])
    lines = np.concatenate([np.concatenate([[len(loop)], s + np.arange(len(loop))]) for loop, s in zip(loops, starts,
                                                                                                        strict=True)])
    return pv.PolyData(points, lines=lines)


def _screenshot(plotter: Any, png: Path) -> None:
    from .writers.atomic import atomic_output

    with atomic_output(png) as tmp:
        # VTK picks the image format by the suffix; the temporary name ends in .tmp
        image = plotter.screenshot(None, return_img=True)
        _save_png(image, tmp)


def _save_png(image: np.ndarray, path: Path) -> None:
    from matplotlib import image as mpimg

    mpimg.imsave(path, image, format="png")


# ---- the flat layout --------------------------------------------------------------------------


@dataclass
class FlatDrawing:
    """What the flat picture shows of one piece, on the sheet.

    outline   : (k, 2) float boundary loop, or None when only its edges are known
    boundary  : (m, 2, 2) float boundary edges (the outline's, or the triangulation's)
    rulings   : (r, 2, 2) float bend lines
    cut       : (c, 2) float cut line (outline plus seam allowance), or None
    deviation : the piece's maximum deviation, or None
    label     : (x, y, angle in degrees, text height) where the id goes and how tall it fits (the
                cutting files' id label), or None for the centre of its points
    """

    id: str
    outline: np.ndarray | None
    boundary: np.ndarray
    rulings: np.ndarray
    cut: np.ndarray | None = None
    deviation: float | None = None
    label: tuple[float, float, float, float] | None = None
    triangles: np.ndarray | None = None  # (t, 3, 2) the flat triangles, where coloured by strain
    strain: np.ndarray | None = None  # (t,) their strain


def _loop_segments(loop: np.ndarray) -> np.ndarray:
    return np.stack([loop, np.roll(loop, -1, axis=0)], axis=1)


def flat_drawings(pattern: Pattern) -> list[FlatDrawing]:
    """One FlatDrawing per piece of a pattern: its exact outline, rulings, cut line, and its id
    where the cutting files write it."""
    from .options import Units
    from .writers.drawing import piece_labels

    units = Units(pattern.report.get("units") or "mm") if isinstance(pattern.report, dict) else Units.mm
    drawings = []
    for piece in pattern.pieces:
        flat = np.asarray(piece.flat, float)
        outline = flat[np.asarray(piece.outline, int)]
        rulings = flat[np.asarray(piece.rulings, int).reshape(-1, 2)]
        cut = piece.edges.get("cut") if isinstance(piece.edges, dict) else None
        ids = [lab for lab in piece_labels(piece, units) if lab.kind == "id"]
        # text reads left to right: the baseline turned into (-90, 90] degrees
        turn = (float(np.degrees(ids[0].angle)) + 90.0) % 180.0 - 90.0 if ids else 0.0
        label = (float(ids[0].at[0]), float(ids[0].at[1]), turn, float(ids[0].height)) if ids else None
        strained = {}
        if _strain_limit(pattern):
            strained = {"triangles": flat[np.asarray(piece.triangles, int)],
                        "strain": _piece_strain(piece, pattern.points_3d)}
        drawings.append(FlatDrawing(piece.id, outline, _loop_segments(outline), rulings,
                                    None if cut is None else np.asarray(cut, float), piece.stats.max_deviation,
                                    label, **strained))
    return drawings


def flat_drawings_from_obj(path: Path) -> list[FlatDrawing]:
    """The pieces of a NAME.stripes.obj (its ``vt`` coordinates are the sheet): per group, the
    edges used by one triangle only are the outline, the interior edges are drawn as rulings."""
    vt: list[tuple[float, float]] = []
    groups: dict[str, list[list[int]]] = {}
    current: str | None = None
    for line in Path(path).read_text().splitlines():
        parts = line.split()
        if not parts:
            continue
        if parts[0] == "vt":
            vt.append((float(parts[1]), float(parts[2])))
        elif parts[0] == "g":
            current = parts[1] if len(parts) > 1 else str(len(groups))
            groups[current] = []
        elif parts[0] == "f" and current is not None:
            groups[current].append([int(c.split("/")[1]) - 1 for c in parts[1:4]])
    flat = np.array(vt, float).reshape(-1, 2)
    drawings = []
    for name, faces in groups.items():
        tri = np.array(faces, int).reshape(-1, 3)
        edges = np.sort(np.vstack([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]), axis=1)
        count = Counter(map(tuple, edges.tolist()))
        outer = np.array([e for e, c in count.items() if c == 1], int).reshape(-1, 2)
        inner = np.array([e for e, c in count.items() if c > 1], int).reshape(-1, 2)
        drawings.append(FlatDrawing(name, None, flat[outer], flat[inner]))
    return drawings


def write_ids(fig: Any, ax: Any, texts: list[tuple[float, float, float, float, str]]) -> list[str]:
    """Write the ids (font size in points, x, y, angle in degrees, text) into the axes, largest
    first; an id that would overlap one already written is left out (the cutting files carry
    it). Returns the ids written."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    renderer = FigureCanvasAgg(fig).get_renderer()
    placed: list[Any] = []
    written_ids = []
    for fits, x, y, angle, text in sorted(texts, key=lambda item: -item[0]):
        written = ax.text(x, y, text, fontsize=fits, rotation=angle, rotation_mode="anchor", ha="center",
                          va="center", color="black")
        box = written.get_window_extent(renderer)
        if any(box.overlaps(other) for other in placed):
            written.remove()
        else:
            placed.append(box)
            written_ids.append(text)
    return written_ids


def draw_flat(drawings: Sequence[FlatDrawing], png: Path, title: str,
              sheet: Sequence[float] | np.ndarray | None = None, tolerance: float | None = None,
              units: str = "mm", rulings: bool = True, dpi: int = 130, strain_limit: float = 0.0) -> Path:
    """The flat layout as a PNG: pieces filled by their deviation (when known; elastic pieces with
    strain_limit: each triangle by its strain), red outlines, blue rulings, dashed cut lines, ids;
    the sheet's edge in grey."""
    # Figure without pyplot: no global state, so pictures can be drawn in threads (Dask)
    import matplotlib
    from matplotlib.collections import LineCollection, PolyCollection
    from matplotlib.colors import Normalize
    from matplotlib.figure import Figure

    lows = [d.boundary.reshape(-1, 2).min(axis=0) for d in drawings if d.boundary.size]
    highs = [d.boundary.reshape(-1, 2).max(axis=0) for d in drawings if d.boundary.size]
    low = np.min(lows, axis=0) if lows else np.zeros(2)
    high = np.max(highs, axis=0) if highs else np.ones(2)
    if sheet is not None and len(sheet) == 2 and float(sheet[0]) > 0 and float(sheet[1]) > 0:
        low, high = np.minimum(low, 0.0), np.maximum(high, [float(sheet[0]), float(sheet[1])])
    span = np.maximum(high - low, 1e-9)
    width = 12.0
    height = float(np.clip(width * span[1] / span[0], 3.0, 16.0)) + 1.0
    fig = Figure(figsize=(width, height))
    ax = fig.add_subplot()
    deviations = [d.deviation for d in drawings if d.deviation is not None]
    top = float(tolerance) if tolerance else (max(deviations) if deviations else 1.0) or 1.0
    norm = Normalize(0.0, top)
    cmap = matplotlib.colormaps[COLOURMAP].with_extremes(over=OVER_COLOUR)
    filled = [d for d in drawings if d.outline is not None and d.deviation is not None]
    strained = [d for d in drawings if d.triangles is not None and d.strain is not None]
    if strained and strain_limit:
        values = np.concatenate([d.strain for d in strained if d.strain is not None])
        triangles = list(np.vstack([d.triangles for d in strained if d.triangles is not None]))
        polys = PolyCollection(triangles, array=values, cmap=cmap, norm=Normalize(0.0, strain_limit), alpha=0.7,
                               linewidths=0)
        ax.add_collection(polys)
        shrink = float(np.clip(1.2 * span[1] / span[0], 0.35, 1.0))
        bar = fig.colorbar(polys, ax=ax, fraction=0.03, pad=0.01, shrink=shrink, extend="max")
        bar.set_label("strain (the stretch to put the piece on its shape)")
    elif filled:
        loops = [d.outline for d in filled if d.outline is not None]
        polys = PolyCollection(loops, array=np.array([d.deviation for d in filled]), cmap=cmap, norm=norm,
                               alpha=0.55, linewidths=0)
        ax.add_collection(polys)
        shrink = float(np.clip(1.2 * span[1] / span[0], 0.35, 1.0))  # no taller than a wide layout
        bar = fig.colorbar(polys, ax=ax, fraction=0.03, pad=0.01, shrink=shrink,
                           extend="max" if tolerance else "neither")
        bar.set_label(f"max deviation of the piece ({units})")
    if sheet is not None and len(sheet) == 2 and float(sheet[0]) > 0 and float(sheet[1]) > 0:
        w, h = float(sheet[0]), float(sheet[1])
        ax.plot([0, w, w, 0, 0], [0, 0, h, h, 0], color="#888888", lw=0.8, ls="--")
    if rulings:
        ax.add_collection(LineCollection([s for d in drawings for s in d.rulings], colors="#3060ff",
                                         linewidths=0.25))
    cuts = [d.cut for d in drawings if d.cut is not None and len(d.cut) >= 3]
    if cuts:
        ax.add_collection(LineCollection([np.vstack([c, c[:1]]) for c in cuts], colors="#d00000",
                                         linewidths=0.5, linestyles="dashed"))
    ax.add_collection(LineCollection([s for d in drawings for s in d.boundary], colors="#d00000",
                                     linewidths=0.7))
    pad = 0.02 * span
    ax.set_xlim(low[0] - pad[0], high[0] + pad[0])
    ax.set_ylim(low[1] - pad[1], high[1] + pad[1])
    ax.set_aspect("equal")
    ax.apply_aspect()
    # points per drawing unit, so an id is as tall as it is in the cutting files (it fits its piece)
    per_unit = ax.get_position().width * width * 72.0 / float(span[0] + 2 * pad[0])
    size = float(np.clip(200.0 / max(1.0, np.sqrt(len(drawings))), 4.0, 11.0))
    texts = []
    for d in drawings:
        pts = d.outline if d.outline is not None else d.boundary.reshape(-1, 2)
        if not len(pts):
            continue
        if d.label is not None:
            x, y, angle, tall = d.label
            # up to twice as tall as in the cutting files (where it keeps clear of the piece's edges), readable
            fits = float(np.clip(2.0 * tall * per_unit / CAP_HEIGHT, SMALLEST_LABEL, size))
        else:
            (x, y), angle, fits = pts.mean(axis=0), 0.0, size
        texts.append((fits, float(x), float(y), float(angle), d.id))
    write_ids(fig, ax, texts)
    ax.set_xlabel(units)
    ax.set_title(title)
    Path(png).parent.mkdir(parents=True, exist_ok=True)
    from .writers.atomic import atomic_output

    with atomic_output(Path(png)) as tmp:
        fig.savefig(tmp, dpi=dpi, bbox_inches="tight", format="png")
    return Path(png)


def draw_pattern(pattern: Pattern, png: Path, rulings: bool = True) -> Path:
    """The flat layout of a pattern (NAME.pattern.png)."""
    report = pattern.report if isinstance(pattern.report, dict) else {}
    units = str(report.get("units") or "mm")
    tolerance = report.get("tolerance")
    limit = _strain_limit(pattern)
    title = _headline(pattern, "elastic piece" if limit else "developable piece", units, tolerance, "")
    if limit:
        title += f", max strain {float(report['summary'].get('max_strain', 0.0)):.3g} (limit {limit:g})"
    sheet = np.asarray(pattern.sheet, float).reshape(-1)
    return draw_flat(flat_drawings(pattern), png, title, sheet=sheet if sheet.size == 2 else None,
                     tolerance=float(tolerance) if tolerance else None, units=units, rulings=rulings,
                     strain_limit=limit)


def write_previews(pattern: Pattern, out_dir: Path, surface: Any = None) -> list[Path]:
    """NAME.preview.png, NAME.pattern.png and NAME.report.html (the report with both pictures
    embedded) in out_dir. Returns the paths written."""
    out_dir = Path(out_dir)
    preview = render_preview(pattern, out_dir / f"{pattern.name}.{PREVIEW_SUFFIX}", surface_triangles(surface))
    flat = draw_pattern(pattern, out_dir / f"{pattern.name}.{PATTERN_SUFFIX}")
    from .writers.report import write_report_html

    html = out_dir / f"{pattern.name}.report.html"
    shown = "their strain" if _strain_limit(pattern) else "their deviation"
    write_report_html(pattern, html, pictures=[(f"The pieces in 3D, coloured by {shown}", preview),
                                               ("The flat pattern on the sheet", flat)])
    return [preview, flat, html]
