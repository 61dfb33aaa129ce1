"""`flatten nest RUN_DIR... -o OUT`: the pieces of several runs (a whole job, or copies of one
part) nested together on one marker.

Each run is read back from what it wrote, as `flatten check` reads it: the pieces from
NAME.stripes.obj (3D vertices, flat triangles, outline), their cut lines, notches, grain lines,
rulings and labels from NAME.dxf (each entity given to the piece whose outline it lies on or
nearest). The pieces are then nested (layout.layout_nest: spyrrow, fixed seeds and budget) and
drawn by the same writers as a run: OUT/marker.dxf, OUT/marker.svg, and OUT/marker.json with
every piece's source, position and rotation.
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

from .errors import InputError, OptionsError
from .model import FlatPiece, Label, Pattern, PieceStats
from .options import Options, Units

__all__ = ["MarkerResult", "find_runs", "nest_runs", "read_run"]


@dataclass
class RunPieces:
    """One run read back: its name, units, 3D vertices and pieces (flat as on its own sheet)."""

    name: str
    folder: Path
    units: Units
    points_3d: np.ndarray
    pieces: list[FlatPiece]


@dataclass
class MarkerResult:
    pattern: Pattern
    outputs: list[Path]
    summary: dict[str, Any]


def find_runs(paths: list[Path]) -> list[Path]:
    """Run folders: each path itself when it holds NAME.stripes.obj, else every run folder below it
    (a batch's OUT). InputError for a path that is neither."""
    runs: list[Path] = []
    for path in paths:
        p = Path(path)
        if not p.is_dir():
            raise InputError(p, "no such folder; expected a run's output folder (OUT/NAME) or a batch's OUT")
        if any(p.glob("*.stripes.obj")):
            runs.append(p)
            continue
        below = sorted({obj.parent for obj in p.rglob("*.stripes.obj")})
        if not below:
            raise InputError(p, "holds no run (no NAME.stripes.obj in it or below it)")
        runs += below
    return runs


def _dxf_marks(path: Path) -> dict[str, list[Any]]:
    """The DXF's entities by layer (any flavour's names): loops (k, 2), segments (2, 2), texts (Label)."""
    import ezdxf
    from ezdxf import recover

    from .writers.dxf import ASTM_LAYERS

    try:
        try:
            doc = ezdxf.readfile(str(path))  # (half the time of recover's on a run's own, well-formed file)
        except ezdxf.DXFStructureError:
            doc, _ = recover.readfile(str(path))
    except (OSError, ezdxf.DXFError) as exc:
        raise InputError(path, f"not a readable DXF file ({exc})") from None
    kind_of = {name: kind for kind, name in ASTM_LAYERS.items()}
    found: dict[str, list[Any]] = {"CUT": [], "OUTLINE": [], "RULINGS": [], "NOTCHES": [], "GRAIN": [], "LABELS": []}

    def take(entity: Any) -> None:
        layer = kind_of.get(entity.dxf.layer, entity.dxf.layer)
        kind = entity.dxftype()
        if kind == "INSERT":
            for inner in entity.virtual_entities():
                take(inner)
            return
        if layer not in found or (kind == "TEXT") != (layer == "LABELS"):
            return  # texts of the labels only (ASTM blocks carry piece data as texts on the cut layer)
        if kind == "LWPOLYLINE":
            found[layer].append(np.array([(x, y) for x, y, *_ in entity.get_points()], dtype=float))
        elif kind == "POLYLINE":
            found[layer].append(np.array([tuple(p)[:2] for p in entity.points()], dtype=float))
        elif kind == "LINE":
            found[layer].append(np.array([tuple(entity.dxf.start)[:2], tuple(entity.dxf.end)[:2]], dtype=float))
        elif kind == "TEXT":
            at = entity.dxf.align_point if entity.dxf.hasattr("align_point") else entity.dxf.insert
            found[layer].append(Label(entity.dxf.text, (float(at[0]), float(at[1])),
                                      math.radians(float(entity.dxf.get("rotation", 0.0))),
                                      float(entity.dxf.height), "id"))

    for entity in doc.modelspace():
        take(entity)
    return found


def read_run(folder: Path) -> RunPieces:
    """One run's pieces with their cut lines and marks, from its files."""
    from shapely import STRtree
    from shapely.geometry import Point, Polygon

    from .check import find_run, read_report, read_stripes
    from .methods.common import boundary_loop

    files = find_run(folder)
    report = read_report(files.report)
    if files.dxf is None:
        raise InputError(files.folder, f"holds no {files.name}.dxf; nest reads the pieces' cut lines from it")
    stripes = read_stripes(files.obj)
    units = Units(report.get("units") or "mm")
    pieces: list[FlatPiece] = []
    polygons = []
    for k, name in enumerate(stripes.names):
        rows = np.flatnonzero(stripes.piece == k)
        used, local = np.unique(stripes.tri_vt[rows], return_inverse=True)
        triangles = local.reshape(-1, 3)
        v_of_vt = np.empty(len(stripes.vt), dtype=np.int64)
        v_of_vt[stripes.tri_vt[rows]] = stripes.tri_v[rows]
        flat = stripes.vt[used]
        try:
            outline = boundary_loop(triangles, len(used))
        except ValueError:
            raise InputError(files.obj, f"piece {name}: its triangles are not one disc; cannot nest it") from None
        stats = PieceStats(v_range=(0.0, 0.0), max_deviation=0.0, mean_deviation=0.0, area_3d=0.0,
                           area_flat=0.0, max_edge_strain=0.0, developability=0.0, diagonal_strain=0.0,
                           within_tolerance=True, rulings=0)
        pieces.append(FlatPiece(name, v_of_vt[used], flat, triangles, outline, np.zeros((0, 2), np.int64), stats,
                                {"labels": [], "notches": [], "grain": [], "ruling_ends": []}))
        polygons.append(Polygon(flat[outline]).buffer(0))
    tree = STRtree(polygons)

    def owner(point: np.ndarray) -> int:
        return int(tree.nearest(Point(float(point[0]), float(point[1]))))

    marks = _dxf_marks(files.dxf)
    for loop in marks["CUT"]:
        pieces[_containing(polygons, tree, loop)].edges["cut"] = loop
    for kind in ("NOTCHES", "GRAIN"):
        for seg in marks[kind]:
            pieces[owner(seg.mean(axis=0))].edges[kind.lower()].append(seg)
    for seg in marks["RULINGS"]:
        pieces[owner(seg.mean(axis=0))].edges["ruling_ends"].append(seg)
    for label in marks["LABELS"]:
        pieces[owner(np.asarray(label.at))].edges["labels"].append(label)
    for piece in pieces:
        edges = piece.edges
        edges["notches"] = np.array(edges["notches"], dtype=float).reshape(-1, 2, 2)
        edges["grain"] = np.array(edges["grain"], dtype=float).reshape(-1, 2, 2)
        if len(edges["grain"]):
            d = edges["grain"][0, 1] - edges["grain"][0, 0]
            edges["grain_angle"] = float(math.atan2(d[1], d[0]))
        piece.rulings = _rulings(piece, np.array(edges.pop("ruling_ends"), dtype=float).reshape(-1, 2, 2))
        edges["labels"] = [dataclasses.replace(label, kind="id" if label.text == piece.id else "neighbour")
                           for label in edges["labels"]]
    return RunPieces(files.name, files.folder, units, stripes.v, pieces)


def _containing(polygons: list[Any], tree: Any, loop: np.ndarray) -> int:
    """The piece whose outline the cut loop holds (the largest overlap)."""
    from shapely.geometry import Polygon

    ring = Polygon(loop).buffer(0)
    candidates = [int(k) for k in tree.query(ring)] or list(range(len(polygons)))
    return max(candidates, key=lambda k: ring.intersection(polygons[k]).area)


def _rulings(piece: FlatPiece, ends: np.ndarray) -> np.ndarray:
    """Ruling segments read from the DXF as pairs of the piece's vertices (their ends lie on them)."""
    if not len(ends):
        return np.zeros((0, 2), dtype=np.int64)
    from scipy.spatial import cKDTree

    scale = float(np.ptp(piece.flat, axis=0).max()) or 1.0
    gap, index = cKDTree(piece.flat).query(ends.reshape(-1, 2))
    index = index.reshape(-1, 2)
    ok = (gap.reshape(-1, 2) <= 1e-6 * scale).all(axis=1) & (index[:, 0] != index[:, 1])
    return index[ok]


def _relabelled(piece: FlatPiece, new_id: str) -> FlatPiece:
    labels = [dataclasses.replace(label, text=new_id) if label.kind == "id" else label
              for label in piece.edges.get("labels", [])]
    return dataclasses.replace(piece, id=new_id, edges={**piece.edges, "labels": labels})


def _placement(before: np.ndarray, after: np.ndarray) -> tuple[float, np.ndarray]:
    """The rigid motion (angle in radians, shift (2,)) that takes the points before onto after."""
    a, b = before - before.mean(axis=0), after - after.mean(axis=0)
    angle = math.atan2(float(np.sum(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0])), float(np.sum(a * b)))
    c, s = math.cos(angle), math.sin(angle)
    shift = after.mean(axis=0) - before.mean(axis=0) @ np.array([[c, -s], [s, c]]).T
    return angle, shift


def nest_runs(folders: list[Path], out: Path, options: Options, copies: int = 1) -> MarkerResult:
    """Nest every piece of the runs (copies times each) on one marker; write OUT/marker.*"""
    from .layout import layout_nest
    from .writers.atomic import atomic_output
    from .writers.dxf import write_dxf
    from .writers.svg import write_svg

    started = time.perf_counter()
    if copies < 1:
        raise OptionsError(f"--copies must be 1 or more, got {copies}")
    runs = [read_run(f) for f in find_runs(folders)]
    units = {r.units for r in runs}
    if len(units) > 1:
        raise OptionsError("the runs are in different units (" + ", ".join(sorted(u.value for u in units))
                           + "); nest runs of one unit at a time")
    names = [r.name for r in runs]
    taken: dict[str, int] = {}
    tables, pieces, sources = [], [], []
    offset = 0
    for run in runs:
        taken[run.name] = taken.get(run.name, 0) + 1
        part = run.name if names.count(run.name) == 1 else f"{run.name}{taken[run.name]}"
        for copy in range(copies):
            for piece in run.pieces:
                new_id = f"{part}:{piece.id}" + (f"#{copy + 1}" if copies > 1 else "")
                moved = _relabelled(dataclasses.replace(piece, vertex_ids=piece.vertex_ids + offset), new_id)
                pieces.append(moved)
                sources.append({"run": str(run.folder), "part": part, "id": piece.id, "copy": copy + 1})
        tables.append(run.points_3d)
        offset += len(run.points_3d)
    if not pieces:
        raise InputError(folders[0], "the runs hold no pieces")
    options = dataclasses.replace(options, units=next(iter(units)))
    grain = options.grain is not None
    placed, sheet = layout_nest(pieces, options.gap, options.sheet_width, options.sheet_length,
                                seam_allowance=0.0, grain=grain, settings=options.nest,
                                units=options.length_units)
    rows = []
    cut_area = 0.0
    from shapely.geometry import Polygon

    for piece, moved, source in zip(pieces, placed, sources, strict=True):
        angle, shift = _placement(np.asarray(piece.flat), np.asarray(moved.flat))
        cut = moved.edges.get("cut")
        area = Polygon(cut).area if cut is not None and len(cut) >= 3 else Polygon(moved.flat[moved.outline]).area
        cut_area += area
        rows.append({**source, "marker_id": moved.id, "rotation_deg": math.degrees(angle) % 360.0,
                     "position": [float(shift[0]), float(shift[1])], "cut_area": float(area)})
    width, length = float(sheet[0]), float(sheet[1])
    summary = {"pieces": len(placed), "runs": [str(r.folder) for r in runs], "copies": copies,
               "sheet": [width, length], "utilisation": cut_area / (width * length) if width * length > 0 else 0.0,
               "cut_area": cut_area, "units": options.length_units.value, "gap": options.gap,
               "grain_along_roll": grain, "nest": dataclasses.asdict(options.nest),
               "seconds": time.perf_counter() - started}
    report: dict[str, Any] = {"input": "marker", "units": options.length_units.value, "summary": summary, "stripes": []}
    pattern = Pattern("marker", "marker", np.vstack(tables), placed, sheet, report)
    out.mkdir(parents=True, exist_ok=True)
    outputs = []
    if "dxf" in options.formats:
        write_dxf(pattern, out / "marker.dxf", options)
        outputs.append(out / "marker.dxf")
    if "svg" in options.formats:
        write_svg(pattern, out / "marker.svg", options)
        outputs.append(out / "marker.svg")
    summary["seconds"] = time.perf_counter() - started
    with atomic_output(out / "marker.json") as tmp:
        Path(tmp).write_text(json.dumps({"summary": summary, "pieces": rows}, indent=2) + "\n")
    outputs.append(out / "marker.json")
    return MarkerResult(pattern, outputs, summary)
