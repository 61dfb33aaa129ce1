"""Cut curves read from CSV (`curve,x,y,z`), OBJ polylines (`l`) and DXF 3D polylines, lines and
splines. Every reader returns CutCurves; a bad file is one InputError naming it and what is wrong."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ..readers.base import one_line, read_bytes
from ..readers.csv_files import CURVE_HEADER

__all__ = ["CutCurve", "read_cuts", "is_curve_file", "CLOSING_STEPS"]

CLOSING_STEPS = 1.5  # a curve whose last point is within this many steps of its first is closed (as sections)


@dataclass
class CutCurve:
    """One style line: its name, its points in order (m, 3), closed or not, and where it came from."""

    name: str
    points: np.ndarray
    closed: bool
    source: str

    @property
    def length(self) -> float:
        p = np.vstack([self.points, self.points[:1]]) if self.closed else self.points
        return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())


def is_curve_file(path: str | os.PathLike[str]) -> bool:
    """Whether a file is a CSV of cut curves (its first line the header curve,x,y,z), not a surface."""
    if Path(path).suffix.lower() != ".csv":
        return False
    try:
        with open(path, "rb") as stream:
            head = stream.read(256).decode("utf-8-sig", errors="replace")
    except OSError:
        return False
    first = next((line for line in head.splitlines() if line.strip()), "")
    return tuple(c.strip().lower() for c in first.split(",")) == CURVE_HEADER


def _finish(path: str, name: str, points: np.ndarray, closed: bool | None = None) -> CutCurve:
    """Repeated points dropped, the closing rule applied, at least two distinct points."""
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    if not np.all(np.isfinite(pts)):
        raise InputError(path, f"curve {name}: a coordinate is not a finite number")
    if len(pts):
        pts = pts[np.concatenate([[True], np.any(np.diff(pts, axis=0) != 0, axis=1)])]
    if len(pts) < 2:
        raise InputError(path, f"curve {name} has {len(pts)} distinct point(s); a cut needs at least 2")
    steps = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    gap = float(np.linalg.norm(pts[-1] - pts[0]))
    if closed is None:
        closed = len(pts) >= 4 and gap <= CLOSING_STEPS * float(np.median(steps))
    if closed and len(pts) > 2 and gap <= 1e-9 * float(steps.sum()):
        pts = pts[:-1]  # the repeated first point: the loop closes by itself
    if closed and len(pts) < 3:
        raise InputError(path, f"curve {name}: a closed curve needs at least 3 distinct points")
    return CutCurve(name, pts, bool(closed), path)


def _read_csv(path: str, data: bytes) -> list[CutCurve]:
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise InputError(path, f"not UTF-8 text (offset {exc.start}); expected CSV with header curve,x,y,z") from None
    lines = text.replace("\r\n", "\n").replace("\r", "\n").split("\n")
    h = next((k for k, line in enumerate(lines) if line.strip()), None)
    if h is None:
        raise InputError(path, "file holds only blank lines; expected the header curve,x,y,z")
    header = tuple(c.strip().lower() for c in lines[h].split(","))
    if header != CURVE_HEADER:
        raise InputError(path, f"line {h + 1}: expected the header curve,x,y,z, found {','.join(header)[:60]}")
    order: list[str] = []
    points: dict[str, list[tuple[float, float, float]]] = {}
    for k in range(h + 1, len(lines)):
        line = lines[k].strip()
        if not line:
            continue
        fields = [f.strip() for f in line.split(",")]
        if len(fields) != 4:
            raise InputError(path, f"line {k + 1}: expected 4 fields curve,x,y,z, got {len(fields)}")
        name = fields[0]
        if not name:
            raise InputError(path, f"line {k + 1}, column curve: empty; expected a curve id or name")
        try:
            xyz = tuple(float(f) for f in fields[1:])
        except ValueError:
            bad = next(n for n, f in zip("xyz", fields[1:], strict=True) if not _is_number(f))
            raise InputError(path, f"line {k + 1}, column {bad}: {fields[1 + 'xyz'.index(bad)][:40]!r} "
                                   "is not a number") from None
        if name not in points:
            order.append(name)
            points[name] = []
        points[name].append(xyz)  # type: ignore[arg-type]
    if not order:
        raise InputError(path, "no curve points after the header curve,x,y,z")
    return [_finish(path, _tidy_name(name), np.array(points[name])) for name in order]


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _tidy_name(name: str) -> str:
    """A curve id as given (a number like 1.0 reads as 1), spaces made underscores."""
    try:
        value = float(name)
        if value.is_integer():
            return f"C{int(value)}"
    except ValueError:
        pass
    return "_".join(name.split())


def _read_obj(path: str, data: bytes) -> list[CutCurve]:
    text = data.decode("utf-8", errors="replace")
    vertices: list[tuple[float, float, float]] = []
    lines_of: list[tuple[str, list[int], int]] = []
    group = ""
    for k, raw in enumerate(text.splitlines()):
        parts = raw.split("#", 1)[0].split()
        if not parts:
            continue
        if parts[0] == "v":
            try:
                vertices.append((float(parts[1]), float(parts[2]), float(parts[3])))
            except (IndexError, ValueError):
                raise InputError(path, f"line {k + 1}: a vertex needs three numbers, "
                                       f"got {raw.strip()[:60]!r}") from None
        elif parts[0] in ("o", "g"):
            group = "_".join(parts[1:])
        elif parts[0] == "l":
            try:
                ids = [int(p.split("/")[0]) for p in parts[1:]]
            except ValueError:
                raise InputError(path, f"line {k + 1}: a polyline takes vertex numbers, "
                                       f"got {raw.strip()[:60]!r}") from None
            lines_of.append((group, ids, k + 1))
    if not lines_of:
        raise InputError(path, "no polyline (`l` element) in the OBJ file; cuts are polylines")
    v = np.array(vertices, dtype=float).reshape(-1, 3)
    chains: list[tuple[str, list[int]]] = []
    for group, ids, line in lines_of:
        resolved = [i - 1 if i > 0 else len(v) + i for i in ids]
        if any(not 0 <= i < len(v) for i in resolved):
            raise InputError(path, f"line {line}: a polyline vertex number is out of range (1..{len(v)})")
        if chains and chains[-1][0] == group and chains[-1][1][-1] == resolved[0] and group:
            chains[-1][1].extend(resolved[1:])  # `l a b` `l b c` ... of one named object is one curve
        else:
            chains.append((group, resolved))
    curves = []
    for n, (group, ids) in enumerate(chains):
        name = group if group and sum(1 for g, _ in chains if g == group) == 1 else f"{group or 'C'}{n + 1}"
        closed = len(ids) > 3 and ids[0] == ids[-1]
        curves.append(_finish(path, _tidy_name(name), v[ids], True if closed else None))
    return curves


def _read_dxf(path: str) -> list[CutCurve]:
    import ezdxf
    from ezdxf import recover

    try:
        doc, _ = recover.readfile(path)
    except (OSError, ezdxf.DXFError) as exc:
        raise InputError(path, f"not a readable DXF file ({one_line(exc)})") from None
    curves: list[CutCurve] = []
    segments: list[np.ndarray] = []
    entities: list[Any] = list(doc.modelspace())  # (each kind read through its own methods below)
    for entity in entities:
        kind = entity.dxftype()
        name = f"{entity.dxf.layer}-{len(curves) + 1}" if entity.dxf.hasattr("layer") else f"C{len(curves) + 1}"
        if kind == "POLYLINE":
            pts = np.array([tuple(p)[:3] for p in entity.points()], dtype=float)
            curves.append(_finish(path, name, pts, bool(entity.is_closed) or None))
        elif kind == "LWPOLYLINE":
            elevation = float(entity.dxf.get("elevation", 0.0))
            pts = np.array([(x, y, elevation) for x, y, *_ in entity.get_points()], dtype=float)
            curves.append(_finish(path, name, pts, bool(entity.closed) or None))
        elif kind == "SPLINE":
            pts = np.array([tuple(p) for p in entity.construction_tool().approximate(400)], dtype=float)
            curves.append(_finish(path, name, pts, bool(entity.closed) or None))
        elif kind == "LINE":
            segments.append(np.array([tuple(entity.dxf.start), tuple(entity.dxf.end)], dtype=float))
    curves += [_finish(path, f"L{k + 1}", chain) for k, chain in enumerate(_chain_lines(segments))]
    if not curves:
        raise InputError(path, "no POLYLINE, LWPOLYLINE, SPLINE or LINE entity in the DXF modelspace")
    return curves


def _chain_lines(segments: list[np.ndarray]) -> list[np.ndarray]:
    """LINE entities joined end to end (where an end meets another's start or end exactly) into polylines."""
    chains: list[list[np.ndarray]] = []
    for seg in segments:
        for chain in chains:
            if np.allclose(chain[-1], seg[0]):
                chain.append(seg[1])
                break
            if np.allclose(chain[-1], seg[1]):
                chain.append(seg[0])
                break
        else:
            chains.append([seg[0], seg[1]])
    return [np.array(c) for c in chains]


def read_cuts(paths: list[str | os.PathLike[str]]) -> list[CutCurve]:
    """Every curve of every cut file, names made unique across files."""
    curves: list[CutCurve] = []
    for path in paths:
        p = str(path)
        suffix = Path(p).suffix.lower()
        if suffix == ".csv":
            found = _read_csv(p, read_bytes(p))
        elif suffix == ".obj":
            found = _read_obj(p, read_bytes(p))
        elif suffix == ".dxf":
            read_bytes(p)
            found = _read_dxf(p)
        else:
            raise InputError(p, f"cut curves are read from .csv (curve,x,y,z), .obj (l polylines) or .dxf, "
                                f"not {suffix or 'a file without suffix'}")
        taken = {c.name for c in curves}
        for curve in found:
            if curve.name in taken:
                curve.name = f"{Path(p).stem}-{curve.name}"
            taken.add(curve.name)
        curves += found
    return curves
