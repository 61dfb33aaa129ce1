"""The memory budget (`--max-memory`): what an input may use, and the up-front estimates checked
against it before the work starts, so that no input ends in the kernel's OOM killer.

The estimates are per stored element, measured on this machine with `/usr/bin/time -v` (peak
resident memory of a whole run, the interpreter and libraries included):
- grids: 232 MB for 361 x 721 points, 633 MB for 721 x 1441 (sphere, -t 1): about 120 MB plus
  500 bytes a point;
- meshes: the facet division keeps several copies of the triangles (cleaning, simplification,
  distance trees): see MESH_BYTES_PER_TRIANGLE;
- a ruling search between two directrices of m and n points: three (m, n) float64 tables.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

from .errors import BudgetError, OptionsError

__all__ = ["DEFAULT_SHARE", "machine_memory", "parse_size", "default_budget", "check_budget", "estimate_input",
           "format_size"]

DEFAULT_SHARE = 0.5  # of the machine's memory: room for a second worker and the system
BASE_BYTES = 150 * 2**20  # the interpreter, numpy, scipy, VTK
GRID_BYTES_PER_POINT = 600
MESH_BYTES_PER_TRIANGLE = 2_500
SECTION_BYTES_PER_POINT = 4_000  # smoothing splines and the section grid over the scan's points
_SIZE = re.compile(r"^\s*([0-9]*\.?[0-9]+)\s*([kmgt]?)i?b?\s*$", re.IGNORECASE)


def machine_memory() -> int:
    """Bytes of memory this process may use: the physical memory, or a cgroup's limit if lower."""
    total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    for limit_file in ("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory/memory.limit_in_bytes"):
        try:
            text = Path(limit_file).read_text().strip()
        except OSError:
            continue
        if text.isdigit():
            total = min(total, int(text))
    return int(total)


def default_budget() -> int:
    return int(DEFAULT_SHARE * machine_memory())


def parse_size(text: str) -> int:
    """Bytes from '4G', '500M', '2.5GB', '1024' (bytes); OptionsError for anything else."""
    match = _SIZE.match(str(text))
    if not match:
        raise OptionsError(f"expected a size such as 4G, 500M or 2.5GB, got {text!r}")
    value = float(match.group(1)) * 1024 ** "_kmgt".index((match.group(2) or "_").lower())
    if value < 2**20:
        raise OptionsError(f"{text!r} is less than 1 MB; no input fits in that")
    return int(value)


def format_size(size: float) -> str:
    for unit, scale in (("GB", 2**30), ("MB", 2**20)):
        if size >= scale:
            return f"{size / scale:.3g} {unit}"
    return f"{size / 1024:.3g} KB"


def check_budget(need: float, budget: int | None, what: str) -> None:
    """BudgetError (exit 3) when ``need`` bytes are more than the budget (None: the default)."""
    limit = default_budget() if budget is None else budget
    if need > limit:
        raise BudgetError(f"{what} would need about {format_size(need)}, more than the memory budget of "
                          f"{format_size(limit)} (--max-memory; the default is half the machine's memory)")


def estimate_input(data: object) -> tuple[float, str]:
    """(bytes, what) a run of this input needs at its peak, from its size alone."""
    kind = getattr(data, "kind", "")
    if kind == "grid":
        points = data.points  # type: ignore[attr-defined]
        n = int(points.shape[0]) * int(points.shape[1])
        return BASE_BYTES + GRID_BYTES_PER_POINT * n, f"a grid of {points.shape[0]} x {points.shape[1]} points"
    if kind == "mesh":
        t = len(data.faces)  # type: ignore[attr-defined]
        return BASE_BYTES + MESH_BYTES_PER_TRIANGLE * t, f"a mesh of {t} triangles"
    if kind == "sections":
        n = int(sum(len(s) for s in data.sections))  # type: ignore[attr-defined, misc]
        return BASE_BYTES + SECTION_BYTES_PER_POINT * n, f"{len(data.sections)} sections of {n} points"  # type: ignore[attr-defined]
    if kind == "step":
        n = int(sum(len(f.mesh_triangles) for f in data.faces))  # type: ignore[attr-defined, misc]
        return BASE_BYTES + MESH_BYTES_PER_TRIANGLE * n, f"a STEP file of {n} triangles"
    return float(BASE_BYTES), "this input"
