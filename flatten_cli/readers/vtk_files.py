"""Grids stored as VTK XML structured grids (`.vts`), read with pyvista.

A surface grid has dimensions (nu, nv, 1) with x (the u index) fastest, so its points reshape
to (nv, nu, 3) directly. An optional field-data string array "units" gives the units.
"""

from __future__ import annotations

import contextlib
import os
import warnings
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from .base import GridInput, one_line, read_bytes, validate_grid
from .vts_layout import check_vts_layout

__all__ = ["read_vts"]


@contextlib.contextmanager
def _quiet_vtk(pv: Any) -> Iterator[None]:
    """No VTK log lines or pyvista warnings on the terminal: failures are reported as InputError."""
    verbosity = getattr(pv, "vtk_verbosity", None)  # pyvista >= 0.45
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with verbosity("off") if verbosity is not None else contextlib.nullcontext():
            yield


def read_vts(path: str | os.PathLike[str]) -> GridInput:
    """Read a grid from a VTK structured grid file with dimensions (nu, nv, 1)."""
    p = Path(path)
    # VTK aborts the process on sizes it cannot allocate: check them all before it reads.
    check_vts_layout(p, read_bytes(p))
    import pyvista as pv  # lazy: importing VTK takes a second and only this format needs it

    with _quiet_vtk(pv):
        # Our own catcher without logging; pyvista's reader.read() would re-run a failed update
        # under a catcher that logs every VTK error to the root logger.
        catcher = pv.VtkErrorCatcher(raise_errors=False, send_to_logging=False)
        try:
            with catcher:
                reader = pv.XMLStructuredGridReader(str(p))
                reader.reader.Update()
                data = pv.wrap(reader.reader.GetOutputDataObject(0))
            if not isinstance(data, pv.StructuredGrid):
                raise TypeError(f"the file holds a {type(data).__name__}")
            points = np.array(data.points, dtype=np.float64)
            dims = tuple(int(d) for d in data.dimensions)
            fields = data.field_data
            units = np.array(fields["units"]) if "units" in fields.keys() else None
        except Exception as exc:
            # VTK and pyvista report damaged files with many error types (and turn damaged
            # strings into UnicodeDecodeError); all of them mean "bad bytes".
            raise InputError(p, f"cannot be read as a VTK structured grid ({one_line(exc)})") from None
    if catcher.error_events:
        alert = " ".join(str(catcher.error_events[0].alert).split())[:200]
        raise InputError(p, f"cannot be read as a VTK structured grid (.vts): {alert}")

    if points.size == 0:
        raise InputError(p, "the structured grid holds no points")
    if points.shape != (int(np.prod(dims)), 3):
        raise InputError(p, f"the grid's dimensions {dims} do not match its {len(points)} points")
    nx, ny, nz = dims
    block = points.reshape(nz, ny, nx, 3)  # VTK order: x fastest, z slowest
    if nz == 1:
        grid = block[0]
    elif ny == 1:
        grid = block[:, 0]
    elif nx == 1:
        grid = block[:, :, 0]
    else:
        raise InputError(
            p, f"a volume grid with dimensions {dims}; expected a surface with dimensions (nu, nv, 1)"
        )
    return validate_grid(p, grid, units=units)
