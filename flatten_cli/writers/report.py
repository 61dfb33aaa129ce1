"""NAME.report.json (the tolerance report of CONTRACT.md) and NAME.report.md (the same for people)."""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from enum import Enum
from pathlib import Path, PurePath
from typing import Any

import numpy as np

from ..model import Pattern
from ..options import Options
from .atomic import atomic_write_text

__all__ = ["to_json_value", "write_report_json", "write_report_md", "report_markdown"]


def to_json_value(value: Any) -> Any:
    """``value`` with numpy scalars/arrays, tuples, enums and paths turned into plain JSON types.

    Non-finite floats become None: JSON has no NaN, and a reader choking on one is worse.
    """
    if isinstance(value, Mapping):
        return {str(k.value if isinstance(k, Enum) else k): to_json_value(v) for k, v in value.items()}
    if isinstance(value, np.ndarray):
        return to_json_value(value.tolist())
    if isinstance(value, list | tuple | set | frozenset):
        return [to_json_value(v) for v in value]
    if isinstance(value, Enum):
        return to_json_value(value.value)
    if isinstance(value, bool | np.bool_):
        return bool(value)
    if isinstance(value, int | np.integer):
        return int(value)
    if isinstance(value, float | np.floating):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, PurePath):
        return str(value)
    if value is None or isinstance(value, str):
        return value
    if isinstance(value, np.generic):
        return to_json_value(value.item())
    raise TypeError(f"cannot write {type(value).__name__} into the JSON report: {value!r}")


def write_report_json(pattern: Pattern, path: Path, options: Options | None = None) -> None:
    """Write ``pattern.report`` as indented JSON, keys in the order they were built."""
    text = json.dumps(to_json_value(pattern.report), indent=2, sort_keys=False, allow_nan=False)
    atomic_write_text(path, text + "\n")


# ---- markdown -------------------------------------------------------------------------------


def _num(value: Any, digits: int = 4) -> str:
    """A number for people: 4 significant digits; missing values as a dash."""
    if value is None:
        return "–"
    if isinstance(value, bool | np.bool_):
        return "yes" if value else "no"
    if isinstance(value, int | np.integer):
        return str(int(value))
    try:
        number = float(value)
    except (TypeError, ValueError):
        return _cell(value)
    if not math.isfinite(number):
        return "–"
    return f"{number:.{digits}g}"


def _cell(value: Any) -> str:
    """Text that cannot break a markdown table row."""
    return str(value).replace("|", "\\|").replace("\n", " ")


def _range(value: Any) -> str:
    if isinstance(value, list | tuple | np.ndarray) and len(value) == 2:
        return f"{_num(value[0])} – {_num(value[1])}"
    return _num(value)


def _as_dict(value: Any) -> Mapping[str, Any]:
    return value if isinstance(value, Mapping) else {}


_STRIPE_COLUMNS = (
    ("id", "id", _cell),
    ("v range", "v_range", _range),
    ("max dev", "max_deviation", _num),
    ("mean dev", "mean_deviation", _num),
    ("area 3D", "area_3d", _num),
    ("area flat", "area_flat", _num),
    ("max edge strain", "max_edge_strain", _num),
    ("diagonal strain", "diagonal_strain", _num),
    ("developability", "developability", _num),
    ("rulings", "rulings", _num),
    ("ruled fallback", "ruled_fallback", _num),
    ("within tolerance", "within_tolerance", _num),
)


def report_markdown(pattern: Pattern) -> str:
    """The markdown text of the report of ``pattern``."""
    report = _as_dict(pattern.report)
    summary = _as_dict(report.get("summary"))
    surface = _as_dict(report.get("surface"))
    stripes = [s for s in report.get("stripes") or [] if isinstance(s, Mapping)]
    units = report.get("units", "")
    tolerance = report.get("tolerance")
    metric = report.get("metric", "max")
    name = report.get("input") or pattern.input_path or pattern.name
    count = summary.get("stripe_count", len(stripes))

    outside = [s.get("id", "?") for s in stripes if s.get("within_tolerance") is False]
    passed = summary.get("within_tolerance", not outside)
    lines = [f"# Flattening report: {_cell(PurePath(str(name)).name)}", ""]
    if passed:
        verdict = f"**PASS**: all {count} stripes are within the tolerance of {_num(tolerance)} {units}"
    else:
        ids = ", ".join(_cell(i) for i in outside) or "see the table"
        verdict = (
            f"**FAIL**: {len(outside) or 'some'} of {count} stripes exceed the tolerance of "
            f"{_num(tolerance)} {units} ({ids})"
        )
    lines += [verdict + f" ({metric} metric).", "", "## Summary", "", "| | |", "|---|---|"]
    rows = [
        ("input", _cell(name)),
        ("stripes", _num(count)),
        ("max deviation", f"{_num(summary.get('max_deviation'))} {units}"),
        ("mean deviation", f"{_num(summary.get('mean_deviation'))} {units}"),
        ("tolerance", f"{_num(tolerance)} {units} ({metric})"),
        ("area 3D", f"{_num(summary.get('area_3d'), 6)} {units}²"),
        ("area flat", f"{_num(summary.get('area_flat'), 6)} {units}²"),
        ("surface", f"{_cell(surface.get('kind', '–'))}, area {_num(surface.get('area'), 6)} {units}²"
         + (", closed in u" if surface.get("closed_u") else "")),
        ("method", _cell(report.get("method", "–"))),
        ("direction", _cell(report.get("direction", "–"))),
        ("split", _cell(report.get("split", "–"))),
        ("metric", _cell(metric)),
        ("units", _cell(units or "–")),
        ("seconds", _num(summary.get("seconds"), 3)),
    ]
    lines += [f"| {key} | {value} |" for key, value in rows]

    lines += ["", "## Stripes", ""]
    if not stripes:
        lines.append("No stripes.")
    else:
        # optional columns only when some stripe has them
        columns = [c for c in _STRIPE_COLUMNS if any(c[1] in s for s in stripes)]
        lines.append("| " + " | ".join(title for title, _, _ in columns) + " |")
        lines.append("|" + "|".join("---" for _ in columns) + "|")
        for stripe in stripes:
            cells = [show(stripe.get(key)) for _, key, show in columns]
            lines.append("| " + " | ".join(cells) + " |")
    lines.append("")
    return "\n".join(lines)


def write_report_md(pattern: Pattern, path: Path, options: Options | None = None) -> None:
    """Write the report of ``pattern`` as markdown: verdict, summary and one row per stripe."""
    atomic_write_text(path, report_markdown(pattern))
