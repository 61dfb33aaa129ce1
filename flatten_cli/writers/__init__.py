"""Writers of a pattern's output files; they draw what they are given and compute no geometry.

``write_pattern`` writes one input's whole result: the reports and the 3D stripes always, the
DXF and SVG when asked. The files appear together or not at all.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from ..model import Pattern
from ..options import Options
from .atomic import atomic_output, atomic_write_text, replace_together
from .dxf import write_dxf
from .obj import write_obj
from .report import write_report_json, write_report_md
from .svg import write_svg

__all__ = [
    "ALWAYS_WRITTEN",
    "OPTIONAL_FORMATS",
    "output_paths",
    "write_pattern",
    "write_obj",
    "write_dxf",
    "write_svg",
    "write_report_json",
    "write_report_md",
    "atomic_output",
    "atomic_write_text",
    "replace_together",
]

Writer = Callable[[Pattern, Path, Options], None]

ALWAYS_WRITTEN = ("report.json", "report.md", "stripes.obj")
OPTIONAL_FORMATS = ("dxf", "svg")  # chosen with --format


def _writers() -> dict[str, Writer]:
    # looked up at call time, so a test can swap one writer for a failing one
    return {
        "report.json": write_report_json,
        "report.md": write_report_md,
        "stripes.obj": write_obj,
        "dxf": write_dxf,
        "svg": write_svg,
    }


def output_paths(name: str, out_dir: Path, options: Options) -> dict[str, Path]:
    """The files a run writes for pattern ``name``: file kind -> path, in writing order."""
    kinds = list(ALWAYS_WRITTEN) + [f for f in OPTIONAL_FORMATS if f in options.formats]
    return {kind: Path(out_dir) / f"{name}.{kind}" for kind in kinds}


def write_pattern(pattern: Pattern, out_dir: Path, options: Options) -> list[Path]:
    """Write every output file of ``pattern`` into ``out_dir`` (created if missing).

    Formats in ``options.formats`` other than "dxf" and "svg" are not written here.
    Returns the paths written. When any writer raises, none of the files of this call is
    left behind (earlier files of the same names stay as they were) and the error propagates.
    """
    out_dir = Path(out_dir)
    created = not out_dir.exists()
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = output_paths(pattern.name, out_dir, options)
    writers = _writers()
    try:
        with replace_together(list(paths.values())) as temps:
            for kind, tmp in zip(paths, temps, strict=True):
                writers[kind](pattern, tmp, options)
    except BaseException:
        if created and not any(out_dir.iterdir()):
            out_dir.rmdir()  # leave no empty folder that looks like a result
        raise
    return list(paths.values())
