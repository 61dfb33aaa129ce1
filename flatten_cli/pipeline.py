"""The one path from an input file to its output files:
reader -> GridSurface -> stripes -> flat pieces -> layout -> writers."""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from . import progress
from .layout import layout_pieces
from .model import FlatPiece, Pattern
from .options import Method, Options, Units
from .pattern import cutting_pieces, cutting_report, prepare_pieces
from .readers import GridInput, read_input
from .stripes import Stripe
from .striping import assemble_pieces, flatten_surface
from .surface import GridSurface

__all__ = ["RunResult", "flatten_file", "grid_area", "resolved_tolerance", "units_warning"]

PLAUSIBLE_DIAGONAL_MM = (5.0, 50_000.0)  # a part smaller than a fingernail or longer than a hull: units, likely


@dataclass
class RunResult:
    pattern: Pattern
    outputs: list[Path]
    surface: Any = None  # the surface that was flattened (the preview measures the stripes against it)

    @property
    def within_tolerance(self) -> bool:
        return bool(self.pattern.report["summary"]["within_tolerance"])


def grid_area(points: np.ndarray) -> float:
    """Area of the grid's triangulation; points (nv, nu, 3)."""
    a, b, c, d = points[:-1, :-1], points[:-1, 1:], points[1:, :-1], points[1:, 1:]
    t1 = np.linalg.norm(np.cross(b - a, d - a), axis=-1)
    t2 = np.linalg.norm(np.cross(d - a, c - a), axis=-1)
    return float(0.5 * (t1.sum() + t2.sum()))


def _stripe_entry(piece: FlatPiece) -> dict[str, Any]:
    s = piece.stats
    return {
        "id": piece.id, "v_range": list(s.v_range), "max_deviation": s.max_deviation,
        "mean_deviation": s.mean_deviation, "area_3d": s.area_3d, "area_flat": s.area_flat,
        "max_edge_strain": s.max_edge_strain, "developability": s.developability,
        "diagonal_strain": s.diagonal_strain, "within_tolerance": s.within_tolerance,
        "rulings": s.rulings, "ruled_fallback": s.ruled_fallback,
        **({} if s.strain is None else {"max_strain": s.strain["max"], "strain_p95": s.strain["p95"],
                                        "area_change": s.strain["area_change"], "strain": dict(s.strain)}),
    }


def _report(path: Path, options: Options, units: Units, kind: str, surface: GridSurface, direction: str,
            pieces: list[FlatPiece], stripes: list[Stripe], sheet: np.ndarray, seconds: float,
            gap: float) -> dict[str, Any]:
    pts = surface.points.reshape(-1, 3)
    entries = [_stripe_entry(p) for p in pieces]
    area_3d = sum(p.stats.area_3d for p in pieces)
    area_flat = sum(p.stats.area_flat for p in pieces)
    if stripes:
        # The mean over the whole surface weights each stripe by its area.
        weights = np.array([s.lower.length + s.upper.length for s in stripes]) + 1e-300
        max_dev = max(s.max_deviation for s in stripes)
        mean_dev = float(np.average([s.mean_deviation for s in stripes], weights=weights))
    else:  # a method without stripes (hoschek, gaussian): from its pieces, weighted by area
        max_dev = max(p.stats.max_deviation for p in pieces)
        mean_dev = float(np.average([p.stats.mean_deviation for p in pieces],
                                    weights=[p.stats.area_3d + 1e-300 for p in pieces]))
    return {
        "input": str(path), "units": units.value, "method": options.method.value,
        "split": options.split.value, "direction": direction, "prefer": options.prefer.value,
        "tolerance": options.tolerance,
        "metric": options.metric.value,
        "surface": {
            "kind": kind, "area": grid_area(surface.points), "bbox": [pts.min(0).tolist(), pts.max(0).tolist()],
            "closed_u": surface.closed_u, "closed_v": surface.closed_v, "grid": list(surface.points.shape[:2]),
            "poles": int(surface.poles.sum()), "interpolation_gap": gap,
        },
        "stripes": entries,
        "summary": {
            "stripe_count": len(pieces),
            "strip_count": len(stripes) or len(pieces),
            "max_deviation": max_dev,
            "mean_deviation": mean_dev,
            "area_3d": area_3d, "area_flat": area_flat,
            "max_edge_strain": max(p.stats.max_edge_strain for p in pieces),
            "max_diagonal_strain": max(p.stats.diagonal_strain for p in pieces),
            "developability": max(p.stats.developability for p in pieces),
            "ruled_fallbacks": sum(1 for s in stripes if s.rulings.fallback),
            "within_tolerance": all(p.stats.within_tolerance for p in pieces),
            **({} if not options.max_strain else {
                "max_strain": max((p.stats.strain or {}).get("max", 0.0) for p in pieces),
                "strain_limit": options.max_strain}),
            "sheet": sheet.tolist(),
            "utilisation": area_flat / float(sheet[0] * sheet[1]) if sheet.prod() > 0 else 0.0,
            "seconds": seconds,
        },
    }


def resolved_tolerance(data: Any, options: Options) -> float:
    """The absolute tolerance: options.tolerance, or its share of the input's bounding-box diagonal."""
    if options.tolerance_relative is None:
        return options.tolerance
    pts = np.asarray(data.points, dtype=float).reshape(-1, 3)
    return float(options.tolerance_relative * np.linalg.norm(pts.max(axis=0) - pts.min(axis=0)))


def units_warning(data: Any, units: Units, path: Path | str) -> str | None:
    """One line when the input's size suggests other units than ``units`` (a scan in metres read as mm)."""
    from .options import UNIT_MM

    pts = np.asarray(data.points, dtype=float).reshape(-1, 3)
    diagonal = float(np.linalg.norm(pts.max(axis=0) - pts.min(axis=0)))
    in_mm = diagonal * UNIT_MM[units]
    low, high = PLAUSIBLE_DIAGONAL_MM
    if low <= in_mm <= high:
        return None
    guess = min(UNIT_MM, key=lambda u: abs(np.log(max(diagonal * UNIT_MM[u], 1e-300) / 1000.0)))
    size = f"{diagonal:.4g} {units.value}" + (f" = {in_mm:.4g} mm" if units != Units.mm else "")
    hint = (f"--units {guess.value} would make it {diagonal * UNIT_MM[guess]:.4g} mm" if guess != units
            else "give --units")
    return (f"{path}: warning: the bounding-box diagonal is {size}, outside {low:g}-{high:g} mm:"
            f" are the units right? {hint}")


def flatten_file(path: Path, out_dir: Path | None, options: Options) -> RunResult:
    """Flatten one input file and write its pattern files into out_dir (None: write nothing).
    With options.preview, also its pictures and NAME.report.html."""
    started = time.perf_counter()
    progress.report("reading", str(path))
    grid = read_input(path)
    from .budget import check_budget, estimate_input

    need, what = estimate_input(grid)
    check_budget(need, options.max_memory, what)
    units = options.units or Units(grid.units or "mm")
    options = dataclasses.replace(options, units=units, tolerance=resolved_tolerance(grid, options))
    patch = None
    if not isinstance(grid, GridInput):  # meshes, cross-sections, STEP: several parts (meshes/flatten.py)
        if options.method != Method.dc:
            from .errors import OptionsError

            raise OptionsError(f"--method {options.method.value} works on grids (.npz, .npy, grid .csv, .vts); "
                               f"this input is a {grid.kind}: use --method dc")
        from .meshes.flatten import flatten_parts

        progress.report("dividing", f"a {grid.kind}")
        parts = flatten_parts(grid, options)
        surface, gap, patch = parts.surface, parts.gap, parts.patch
    else:
        surface = GridSurface(grid.points, grid.u, grid.v)
        gap = surface.interpolation_gap()
    details: dict[str, Any] = {}
    if patch is not None:
        stripes, direction, points_3d, pieces = parts.stripes, parts.direction, parts.points_3d, parts.pieces
    elif options.max_strain > 0:  # elastic material: regions of the surface, stretched into shape
        from .elastic.pieces import elastic_grid

        if options.method != Method.dc:
            from .errors import OptionsError

            raise OptionsError(f"--max-strain makes its own pieces; it does not combine with --method "
                               f"{options.method.value}")
        progress.report("elastic pieces", f"within a strain of {options.max_strain:g}")
        elastic = elastic_grid(surface, options)
        stripes, direction, points_3d, pieces = [], elastic.direction, elastic.points_3d, elastic.pieces
        details = {"elastic": elastic.details}
    elif options.method == Method.dc:
        found = flatten_surface(surface, options, margin=gap)
        assert found is not None  # (no cap: some direction always serves)
        stripes, direction = found
        points_3d, pieces = assemble_pieces(stripes, options)
    else:  # the paper's comparison methods (flatten_cli/methods)
        from .methods import method_function

        done = method_function(options.method)(surface, options, gap)
        stripes, direction, points_3d, pieces, details = (done.stripes, done.direction, done.points_3d,
                                                          done.pieces, done.details)
    cut_block = parts.cuts if patch is not None else None
    style_lines = parts.style_lines if patch is not None else []
    if options.cuts and cut_block is None:  # style lines: the pieces cut along them (cuts/)
        from .cuts import cut_along

        progress.report("style lines", "cutting the pieces along them")
        points_3d, pieces, cut_block, style_lines = cut_along(points_3d, pieces, options)
    # pieces for cutting: some cut along rulings; cut lines, notches, labels, grain lines
    progress.report("cutting lines", f"{len(pieces)} pieces: seams, notches, labels")
    pieces = cutting_pieces(pieces, points_3d, options)
    pieces, seams = prepare_pieces(pieces, points_3d, options, Path(path).stem)
    progress.report("nesting" if options.layout.value == "nest" else "laying out", f"{len(pieces)} pieces")
    placed, sheet = layout_pieces(pieces, options)
    name = Path(path).stem
    # The surface reported is the input grid in its own orientation.
    report = _report(Path(path), options, units, grid.kind, surface, direction, placed, stripes, sheet,
                     time.perf_counter() - started, gap)
    if patch is not None:
        patch(report)
    if details:
        report["method_details"] = details
    if cut_block is not None:
        report["cuts"] = cut_block
    warning = units_warning(grid, units, path)
    report["warnings"] = [warning] if warning else []
    cutting_report(report, placed, seams, options, sheet)
    pattern = Pattern(name, str(path), points_3d, placed, sheet, report, style_lines)
    from .writers import write_pattern

    progress.report("writing", str(out_dir) if out_dir is not None else "")
    outputs = write_pattern(pattern, out_dir, options) if out_dir is not None else []
    if options.preview and out_dir is not None:
        from .preview import write_previews

        outputs += write_previews(pattern, out_dir, _reference(grid, surface))
    report["summary"]["seconds"] = time.perf_counter() - started
    return RunResult(pattern, outputs, _reference(grid, surface))


@dataclass
class _Triangles:
    vertices: np.ndarray
    faces: np.ndarray


def _reference(data: Any, surface: Any) -> Any:
    """What a picture measures the stripes against: a mesh input itself (its runs and curved caps
    are parts of it), every face's own triangulation of a STEP file, else the surface flattened."""
    if getattr(data, "kind", None) == "mesh":
        return data
    if getattr(data, "kind", None) == "step":
        offsets = np.cumsum([0] + [len(f.mesh_vertices) for f in data.faces])
        return _Triangles(np.vstack([f.mesh_vertices for f in data.faces]),
                          np.vstack([f.mesh_triangles + o for f, o in zip(data.faces, offsets, strict=False)]))
    return surface
