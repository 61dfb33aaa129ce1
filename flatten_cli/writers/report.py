"""NAME.report.json (the tolerance report of CONTRACT.md), NAME.report.md (the same for people) and,
with the pictures of --preview, NAME.report.html (one self-contained page to open in a browser)."""

from __future__ import annotations

import base64
import html
import json
import math
from collections.abc import Mapping, Sequence
from enum import Enum
from pathlib import Path, PurePath
from typing import Any

import numpy as np

from ..model import Pattern
from ..options import Options
from .atomic import atomic_write_text

__all__ = ["to_json_value", "write_report_json", "write_report_md", "report_markdown", "report_html",
           "write_report_html", "preview_pictures"]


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


ISOMETRIC_STRAIN = 1e-6  # above this edge strain the flat pieces are distortions, not unrollings


def _verdict_and_summary(pattern: Pattern) -> tuple[bool, str, str, list[tuple[str, str]]]:
    """(passed, "PASS" | "FAIL", the verdict's sentence, summary rows), all plain text."""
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
    passed = bool(summary.get("within_tolerance", not outside))
    if passed:
        sentence = f"all {count} stripes are within the tolerance of {_num(tolerance)} {units}"
    elif not outside and summary.get("not_covered"):
        sentence = f"part of the surface is covered by no piece: {'; '.join(map(str, summary['not_covered']))}"
    else:
        ids = ", ".join(str(i) for i in outside) or "see the table"
        sentence = (
            f"{len(outside) or 'some'} of {count} stripes exceed the tolerance of "
            f"{_num(tolerance)} {units} ({ids})"
        )
    rows = [
        ("input", str(name)),
        ("stripes", _num(count)),
        ("max deviation", f"{_num(summary.get('max_deviation'))} {units}"),
        ("mean deviation", f"{_num(summary.get('mean_deviation'))} {units}"),
        ("tolerance", f"{_num(tolerance)} {units} ({metric})"),
        ("area 3D", f"{_num(summary.get('area_3d'), 6)} {units}²"),
        ("area flat", f"{_num(summary.get('area_flat'), 6)} {units}²"),
        ("surface", f"{surface.get('kind', '–')}, area {_num(surface.get('area'), 6)} {units}²"
         + (", closed in u" if surface.get("closed_u") else "")),
        ("method", str(report.get("method", "–"))),
        ("direction", str(report.get("direction", "–"))),
        ("split", str(report.get("split", "–"))),
        ("metric", str(metric)),
        ("units", str(units or "–")),
        ("seconds", _num(summary.get("seconds"), 3)),
    ]
    if "utilisation" in summary:
        rows.append(("layout", f"{summary.get('layout', '–')}, sheet "
                     + " x ".join(_num(x, 6) for x in summary.get("sheet") or []) + f" {units}, utilisation "
                     f"{_num(summary.get('utilisation'), 3)} (cut area; {_num(summary.get('utilisation_outline'), 3)}"
                     " by outlines)"))
    if "shared_edges" in summary:
        rows.append(("seams", f"{_num(summary.get('shared_edges'))} shared edges,"
                     f" {_num(summary.get('notches'))} notches,"
                     f" worst length mismatch {_num(summary.get('worst_seam_mismatch'))} {units}"
                     f" ({'match' if summary.get('seams_match') else 'DO NOT MATCH'})"))
    strain = summary.get("max_edge_strain")
    if isinstance(strain, (int, float)) and strain > ISOMETRIC_STRAIN:
        # A one-piece method (Gaussian) stretches the material: say so next to the verdict.
        sentence += (f"; but the pattern is NOT isometric: edges stretch or shrink by up to "
                     f"{100 * strain:.3g}% when the pieces are bent back")
    return passed, "PASS" if passed else "FAIL", f"{sentence} ({metric} metric).", rows


def _stripe_table(pattern: Pattern) -> tuple[list[str], list[list[str]]]:
    """Column titles and plain-text cells of the per-stripe table (optional columns only when
    some stripe has them)."""
    stripes = [s for s in _as_dict(pattern.report).get("stripes") or [] if isinstance(s, Mapping)]
    columns = [c for c in _STRIPE_COLUMNS if any(c[1] in s for s in stripes)]
    plain = {_cell: str}
    cells = [[plain.get(show, show)(stripe.get(key)) for _, key, show in columns] for stripe in stripes]
    return [title for title, _, _ in columns], cells


def preview_pictures(name: str) -> list[tuple[str, str]]:
    """(caption, file name) of the pictures --preview writes next to the report of ``name``."""
    return [("The stripes in 3D, coloured by their deviation from the surface", f"{name}.preview.png"),
            ("The flat pattern on the sheet, pieces coloured by their maximum deviation", f"{name}.pattern.png")]


def report_markdown(pattern: Pattern, pictures: Sequence[tuple[str, str]] = ()) -> str:
    """The markdown text of the report of ``pattern``; ``pictures`` (caption, relative path) are
    embedded after the summary."""
    report = _as_dict(pattern.report)
    stripes = [s for s in report.get("stripes") or [] if isinstance(s, Mapping)]
    name = report.get("input") or pattern.input_path or pattern.name
    passed, word, sentence, rows = _verdict_and_summary(pattern)
    lines = [f"# Flattening report: {_cell(PurePath(str(name)).name)}", ""]
    lines += [f"**{word}**: {_cell(sentence)}", ""]
    lines += [f"> **Warning**: {_cell(w)}\n" for w in report.get("warnings") or []]
    lines += ["## Summary", "", "| | |", "|---|---|"]
    rows = [(key, _cell(value)) for key, value in rows]
    lines += [f"| {key} | {value} |" for key, value in rows]
    if pictures:
        lines += ["", "## Pictures", ""]
        for caption, target in pictures:
            lines += [f"![{_cell(caption)}]({PurePath(str(target)).as_posix()})", "", f"*{_cell(caption)}*", ""]
        lines.pop()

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
    """Write the report of ``pattern`` as markdown: verdict, summary and one row per stripe; with
    ``options.preview``, the two pictures written next to it."""
    pictures = preview_pictures(pattern.name) if getattr(options, "preview", False) else []
    atomic_write_text(path, report_markdown(pattern, pictures))


# ---- html -----------------------------------------------------------------------------------

_CSS = """
body { font-family: system-ui, sans-serif; margin: 2em auto; max-width: 1200px; color: #222; }
h1 { font-size: 1.5em; } h2 { font-size: 1.2em; margin-top: 1.6em; }
.pass { color: #05762d; } .fail { color: #b00020; }
table { border-collapse: collapse; font-size: 0.9em; }
td, th { border: 1px solid #ccc; padding: 0.25em 0.6em; text-align: right; }
td:first-child, th:first-child { text-align: left; }
tr.outside td { background: #fde4e4; }
figure { margin: 1em 0; } figure img { max-width: 100%; border: 1px solid #ddd; }
figcaption { font-style: italic; color: #555; }
"""


def _image_src(picture: str | Path) -> str:
    """A data: URI of a PNG, so the page needs no other file; a relative link when unreadable."""
    try:
        data = Path(picture).read_bytes()
    except OSError:
        return html.escape(PurePath(str(picture)).name, quote=True)
    return "data:image/png;base64," + base64.b64encode(data).decode("ascii")


def report_html(pattern: Pattern, pictures: Sequence[tuple[str, str | Path]] = ()) -> str:
    """The report of ``pattern`` as one HTML page: verdict, summary, pictures (embedded), stripes."""
    report = _as_dict(pattern.report)
    name = PurePath(str(report.get("input") or pattern.input_path or pattern.name)).name
    passed, word, sentence, rows = _verdict_and_summary(pattern)
    esc = html.escape
    out = ["<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
           f"<title>Flattening report: {esc(name)}</title>", f"<style>{_CSS}</style></head><body>",
           f"<h1>Flattening report: {esc(name)}</h1>",
           f'<p class="{"pass" if passed else "fail"}"><strong>{word}</strong>: {esc(sentence)}</p>',
           "<h2>Summary</h2>", "<table>"]
    out += [f"<tr><th>{esc(key)}</th><td>{esc(value)}</td></tr>" for key, value in rows]
    out.append("</table>")
    if pictures:
        out.append("<h2>Pictures</h2>")
        for caption, picture in pictures:
            out.append(f'<figure><img src="{_image_src(picture)}" alt="{esc(caption, quote=True)}">'
                       f"<figcaption>{esc(caption)}</figcaption></figure>")
    out.append("<h2>Stripes</h2>")
    titles, cells = _stripe_table(pattern)
    stripes = [s for s in report.get("stripes") or [] if isinstance(s, Mapping)]
    if not cells:
        out.append("<p>No stripes.</p>")
    else:
        out.append("<table><tr>" + "".join(f"<th>{esc(t)}</th>" for t in titles) + "</tr>")
        for stripe, row in zip(stripes, cells, strict=True):
            marker = ' class="outside"' if stripe.get("within_tolerance") is False else ""
            out.append(f"<tr{marker}>" + "".join(f"<td>{esc(c)}</td>" for c in row) + "</tr>")
        out.append("</table>")
    out += ["</body></html>", ""]
    return "\n".join(out)


def write_report_html(pattern: Pattern, path: Path, options: Options | None = None,
                      pictures: Sequence[tuple[str, str | Path]] | None = None) -> None:
    """Write NAME.report.html; ``pictures`` (caption, PNG path) are embedded, by default the two
    --preview pictures next to ``path``."""
    if pictures is None:
        pictures = [(caption, Path(path).with_name(file)) for caption, file in preview_pictures(pattern.name)]
    atomic_write_text(path, report_html(pattern, pictures))
