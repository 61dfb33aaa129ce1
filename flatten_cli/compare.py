"""`flatten compare`: every method of the paper on one input, side by side.

Each method writes its own pattern files into OUT/NAME/METHOD/ (so each can be checked on its
own), and the comparison goes into OUT/NAME/compare.json, compare.md and compare.png (the four
flat patterns next to each other, as in the paper's Figures 5 and 6).
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .errors import FlattenError, InputError
from .model import Pattern
from .options import Method, Options

__all__ = ["COMPARED", "FIELDS", "CompareResult", "compare_file", "pattern_figures", "overlap_area", "seam_length"]

COMPARED = (Method.dc, Method.elber, Method.hoschek, Method.gaussian)
ELASTIC = (0.01, 0.03, 0.05)  # --max-strain rows: elastic pieces that stretch by at most this
FIELDS = ("method", "pieces", "max_deviation", "mean_deviation", "max_edge_strain", "max_strain",
          "max_diagonal_strain", "overlap_area", "seam_length", "seconds")


@dataclass
class CompareResult:
    """rows: one per method with FIELDS (None where the method could not run, with "error")."""

    rows: list[dict[str, Any]]
    patterns: dict[str, Pattern]
    outputs: list[Path]


def overlap_area(pattern: Pattern) -> float:
    """Area of the sheet covered twice: within each piece (its triangles' areas beyond the area
    of their union) and between pieces (their outlines' intersections)."""
    import shapely

    total = 0.0
    outlines = []
    for piece in pattern.pieces:
        flat = np.asarray(piece.flat, dtype=float)
        tri = flat[np.asarray(piece.triangles, dtype=np.int64)]
        polygons = shapely.polygons(tri)
        union = shapely.union_all(polygons, grid_size=None)
        total += max(0.0, float(shapely.area(polygons).sum()) - float(union.area))
        outlines.append(union)
    tree = shapely.STRtree(outlines)
    for i, j in zip(*tree.query(outlines, predicate="intersects"), strict=True):
        if i < j:
            total += float(shapely.area(shapely.intersection(outlines[i], outlines[j])))
    sheet = sum(float(shapely.area(o)) for o in outlines)
    return total if total > 1e-9 * sheet else 0.0  # below that it is the round-off of the union


def seam_length(pattern: Pattern) -> float:
    """Total length of the seams to sew, in 3D: every outline edge whose two 3D vertices also
    bound another piece, or the same piece elsewhere (a closed seam, a dart), counted once.
    Outline edges found once are the surface's own free boundary."""
    pairs = []
    for piece in pattern.pieces:
        ids = np.asarray(piece.vertex_ids, dtype=np.int64)[np.asarray(piece.outline, dtype=np.int64)]
        pairs.append(np.sort(np.column_stack([ids, np.roll(ids, -1)]), axis=1))
    if not pairs:
        return 0.0
    every = np.concatenate(pairs)
    every = every[every[:, 0] != every[:, 1]]
    unique, counts = np.unique(every, axis=0, return_counts=True)
    seams = unique[counts >= 2]
    p = np.asarray(pattern.points_3d, dtype=float)
    return float(np.linalg.norm(p[seams[:, 0]] - p[seams[:, 1]], axis=1).sum())


def principal_strain(pattern: Pattern) -> float:
    """The largest strain of any flat triangle put onto its 3D shape (principal stretches)."""
    from .elastic.strain import triangle_strain

    worst = 0.0
    p3 = np.asarray(pattern.points_3d, dtype=float)
    for piece in pattern.pieces:
        tri = np.asarray(piece.triangles, dtype=np.int64)
        if len(tri):
            strain = triangle_strain(p3[np.asarray(piece.vertex_ids)[tri]], np.asarray(piece.flat, float)[tri])
            worst = max(worst, float(strain.max()))
    return worst


def pattern_figures(method: Method | str, pattern: Pattern, seconds: float) -> dict[str, Any]:
    """The comparison row of one method's pattern."""
    summary = pattern.report["summary"]
    strain = float(summary["max_edge_strain"])
    return {
        "method": method.value if isinstance(method, Method) else method,
        "pieces": int(summary["stripe_count"]),
        "max_deviation": float(summary["max_deviation"]),
        "mean_deviation": float(summary["mean_deviation"]),
        "max_edge_strain": strain,
        "max_strain": principal_strain(pattern),
        "max_diagonal_strain": float(summary["max_diagonal_strain"]),
        "overlap_area": overlap_area(pattern),
        "seam_length": seam_length(pattern),
        "seconds": seconds,
        "within_tolerance": bool(summary["within_tolerance"]),
        "isometric": strain <= 1e-6,  # the check of check_pattern.py
    }


def compare_file(path: Path, out_dir: Path, options: Options) -> CompareResult:
    """Run every method on one input; out_dir is OUT/NAME. An unreadable input raises InputError;
    a method that cannot flatten this surface (Hoschek's on a surface that is not one of
    revolution) gets a row with its reason instead of figures."""
    out_dir = Path(out_dir)
    rows: list[dict[str, Any]] = []
    patterns: dict[str, Pattern] = {}
    outputs: list[Path] = []
    from .pipeline import flatten_file

    for method in COMPARED:
        started = time.perf_counter()
        try:
            result = flatten_file(Path(path), out_dir / method.value, dataclasses.replace(options, method=method))
        except InputError:
            raise
        except FlattenError as exc:
            rows.append({**{f: None for f in FIELDS}, "method": method.value, "error": str(exc),
                         "seconds": time.perf_counter() - started})
            continue
        seconds = time.perf_counter() - started
        patterns[method.value] = result.pattern
        outputs += result.outputs
        rows.append(pattern_figures(method, result.pattern, seconds))
    for strain in ELASTIC:  # the same surface for an elastic material
        name = f"max-strain {strain:g}"
        started = time.perf_counter()
        try:
            result = flatten_file(Path(path), out_dir / f"max-strain-{strain:g}",
                                  dataclasses.replace(options, method=Method.dc, max_strain=strain))
        except FlattenError as exc:
            rows.append({**{f: None for f in FIELDS}, "method": name, "error": str(exc),
                         "seconds": time.perf_counter() - started})
            continue
        patterns[name] = result.pattern
        outputs += result.outputs
        rows.append(pattern_figures(name, result.pattern, time.perf_counter() - started))
    started = time.perf_counter()
    one_piece = lscm_pattern(Path(path))
    if one_piece is not None:
        patterns["lscm"] = one_piece
        row = pattern_figures("lscm", one_piece, time.perf_counter() - started)
        rows.append({**row, "within_tolerance": None})
    if patterns:  # -t 0.5% became an absolute tolerance in each run
        options = dataclasses.replace(options, tolerance=float(next(iter(patterns.values())).report["tolerance"]))
    outputs += write_comparison(Path(path), out_dir, rows, patterns, options)
    return CompareResult(rows, patterns, outputs)


def lscm_pattern(path: Path) -> Pattern | None:
    """libigl's least-squares conformal map of the whole grid as one piece (a closed direction cut
    along its seam, poles welded), scaled to its 3D area: the distortion a one-piece flattening
    pays. None where the grid is not one disc (a torus)."""
    import igl

    from .methods.common import boundary_loop
    from .model import FlatPiece, PieceStats
    from .readers import GridInput, read_input

    grid = read_input(path)
    if not isinstance(grid, GridInput):
        return None
    points = np.asarray(grid.points, dtype=float)
    nv, nu, _ = points.shape
    size = float(np.linalg.norm(np.ptp(points.reshape(-1, 3), axis=0)))
    idx = np.arange(nv * nu).reshape(nv, nu)
    poles = np.linalg.norm(points - points[:, :1], axis=2).max(axis=1) <= 1e-9 * size
    closed_v = bool(np.all(np.linalg.norm(points[0] - points[-1], axis=1) <= 1e-9 * size))
    closed_u = bool(np.all(np.linalg.norm(points[:, 0] - points[:, -1], axis=1) <= 1e-9 * size))
    if closed_u and closed_v:
        return None
    idx[poles] = idx[poles][:, :1]
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel()
    faces = np.concatenate([np.stack([a, b, d], 1), np.stack([a, d, c], 1)])
    faces = faces[(faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 0] != faces[:, 2])]
    used, faces = np.unique(faces, return_inverse=True)
    faces = faces.reshape(-1, 3)
    vertices = points.reshape(-1, 3)[used]
    loop = boundary_loop(faces, len(vertices))
    far = loop[int(np.argmax(np.linalg.norm(vertices[loop] - vertices[loop[0]], axis=1)))]
    flat, _ = igl.lscm(vertices, faces, np.array([loop[0], far]), np.array([[0.0, 0.0], [1.0, 0.0]]))
    flat = np.asarray(flat, dtype=float)
    t3, t2 = vertices[faces], flat[faces]
    a3 = float(0.5 * np.linalg.norm(np.cross(t3[:, 1] - t3[:, 0], t3[:, 2] - t3[:, 0]), axis=1).sum())
    e1, e2 = t2[:, 1] - t2[:, 0], t2[:, 2] - t2[:, 0]
    signed = float((0.5 * (e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])).sum())
    if signed < 0:
        flat[:, 0] *= -1.0
    flat *= np.sqrt(a3 / max(abs(signed), 1e-300))
    l3 = np.linalg.norm(t3 - np.roll(t3, -1, axis=1), axis=2)
    l2 = np.linalg.norm(flat[faces] - np.roll(flat[faces], -1, axis=1), axis=2)
    edge = float(np.max(np.abs(l2 - l3) / np.maximum(l3, 1e-300)))
    stats = PieceStats((0.0, 1.0), 0.0, 0.0, a3, a3, edge, 0.0, 0.0, True, 0)
    piece = FlatPiece("P1", np.arange(len(vertices)), flat, faces, boundary_loop(faces, len(vertices)),
                      np.zeros((0, 2), dtype=np.int64), stats)
    summary = {"stripe_count": 1, "max_deviation": 0.0, "mean_deviation": 0.0, "max_edge_strain": edge,
               "max_diagonal_strain": 0.0, "within_tolerance": True}
    return Pattern(Path(path).stem, str(path), vertices, [piece], np.zeros(2), {"summary": summary})


def write_comparison(path: Path, out_dir: Path, rows: list[dict[str, Any]], patterns: dict[str, Pattern],
                     options: Options) -> list[Path]:
    """compare.json, compare.md and compare.png in out_dir."""
    from .writers.atomic import atomic_output, atomic_write_text
    from .writers.report import to_json_value

    out_dir.mkdir(parents=True, exist_ok=True)
    units = options.length_units.value
    head = {"input": str(path), "tolerance": options.tolerance, "metric": options.metric.value, "units": units}
    json_path, md_path, png_path = out_dir / "compare.json", out_dir / "compare.md", out_dir / "compare.png"
    atomic_write_text(json_path, json.dumps(to_json_value({**head, "methods": rows}), indent=2) + "\n")
    atomic_write_text(md_path, comparison_markdown(path, rows, options))
    with atomic_output(png_path) as tmp:
        draw_comparison(tmp, rows, patterns, options)
    return [json_path, md_path, png_path]


def _num(value: Any, digits: int = 4) -> str:
    if value is None:
        return "–"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int):
        return str(value)
    number = float(value)
    if not math.isfinite(number):
        return "–"
    if number != 0 and abs(number) < 1e-3:
        return f"{number:.1e}"
    return f"{number:.{digits}g}"


def comparison_markdown(path: Path, rows: list[dict[str, Any]], options: Options) -> str:
    """The comparison table for people."""
    units = options.length_units.value
    lines = [f"# Method comparison: {Path(path).name}", "",
             f"Tolerance {options.tolerance:g} {units} ({options.metric.value} metric). Lengths in {units}, areas in "
             f"{units}², strains relative (0.01 = 1 %). A pattern is isometric when its edge strain is at most 1e-6. "
             "Max strain: the principal stretches of the worst flat triangle put onto its 3D shape. The "
             "max-strain rows are elastic pieces (--max-strain); lscm is libigl's conformal map as one piece.",
             "",
             "| method | pieces | max deviation | mean deviation | max edge strain | max strain | max diagonal strain "
             "| overlap area | seam length | seconds | within tolerance | isometric |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for row in rows:
        cells = [row["method"]] + [_num(row.get(f)) for f in FIELDS[1:]]
        cells += [_num(row.get("within_tolerance")), _num(row.get("isometric"))]
        lines.append("| " + " | ".join(cells) + " |")
    notes = [f"- **{row['method']}**: {row['error']}" for row in rows if row.get("error")]
    if notes:
        lines += ["", "Not run:", "", *notes]
    lines.append("")
    return "\n".join(lines)


def draw_comparison(path: Path, rows: list[dict[str, Any]], patterns: dict[str, Pattern], options: Options) -> None:
    """The flat patterns side by side as one PNG; the one-piece pattern coloured by strain."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import PolyCollection

    units = options.length_units.value
    columns = min(4, len(rows))
    lines = -(-len(rows) // columns)
    fig, axes = plt.subplots(lines, columns, figsize=(5.2 * columns, 5.6 * lines), squeeze=False)
    fig.subplots_adjust(left=0.01, right=0.99, top=0.92, bottom=0.06, wspace=0.08, hspace=0.3)
    for ax in axes.ravel()[len(rows):]:
        ax.set_axis_off()
    for ax, row in zip(axes.ravel(), rows, strict=False):
        ax.set_aspect("equal")
        ax.set_axis_off()
        pattern = patterns.get(row["method"])
        if pattern is None:
            ax.set_title(f"{row['method']}: not run", fontsize=11)
            ax.text(0.5, 0.5, _wrap(str(row.get("error", "")), 40), ha="center", va="center", fontsize=9,
                    transform=ax.transAxes)
            continue
        strained = not row["isometric"]
        for piece in pattern.pieces:
            flat = np.asarray(piece.flat, dtype=float)
            tri = flat[np.asarray(piece.triangles, dtype=np.int64)]
            if strained:
                strain = _triangle_strain(pattern, piece)
                coll = PolyCollection(list(tri), array=strain, cmap="magma_r", edgecolors="none", linewidths=0)
                coll.set_clim(0.0, max(float(np.percentile(strain, 99)), 1e-6))
                ax.add_collection(coll)
            else:
                ax.add_collection(PolyCollection(list(tri), facecolors="#9ecae1", edgecolors="none"))
            ax.fill(*flat[np.asarray(piece.outline, dtype=np.int64)].T, facecolor="none", edgecolor="#08306b",
                    linewidth=0.6)
        if strained:
            bar = fig.colorbar(coll, ax=ax, orientation="horizontal", fraction=0.05, pad=0.02)
            bar.set_label("edge strain per triangle")
        ax.autoscale_view()
        ax.set_title(f"{row['method']}: {row['pieces']} piece{'s' if row['pieces'] != 1 else ''}\n"
                     f"max dev {row['max_deviation']:.3g} {units}, max strain {_num(row['max_edge_strain'], 3)}",
                     fontsize=11)
    fig.savefig(path, dpi=110, format="png")
    plt.close(fig)


def _triangle_strain(pattern: Pattern, piece: Any) -> np.ndarray:
    """(t,) the largest relative edge-length change of every triangle of a piece."""
    tri = np.asarray(piece.triangles, dtype=np.int64)
    p3 = np.asarray(pattern.points_3d, dtype=float)[np.asarray(piece.vertex_ids, dtype=np.int64)][tri]
    p2 = np.asarray(piece.flat, dtype=float)[tri]
    l3 = np.linalg.norm(p3 - np.roll(p3, -1, axis=1), axis=2)
    l2 = np.linalg.norm(p2 - np.roll(p2, -1, axis=1), axis=2)
    return np.max(np.abs(l2 - l3) / np.maximum(l3, 1e-300), axis=1)


def _wrap(text: str, width: int) -> str:
    import textwrap

    return "\n".join(textwrap.wrap(text, width))
