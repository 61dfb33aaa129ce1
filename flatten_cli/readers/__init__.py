"""Input readers: one module per file format, chosen by suffix through a registry.

Every reader decodes bytes into arrays and hands them to one validation (`validate_grid`,
`validate_mesh`, ...), so all formats fail the same way; only InputError leaves a reader,
whatever the bytes. Formats listed in `_PLANNED` give a clear "not supported yet".
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable
from pathlib import Path

from ..errors import InputError
from .base import UNITS, GridInput, MeshInput, SectionsInput, StepFace, StepInput, validate_grid, validate_mesh
from .csv_files import read_csv
from .mesh_files import read_obj, read_off, read_stl, read_vtp
from .numpy_files import read_npy, read_npz
from .ply import read_ply
from .step_files import read_step
from .vtk_files import read_vts

__all__ = [
    "GridInput",
    "MeshInput",
    "SectionsInput",
    "StepFace",
    "StepInput",
    "InputData",
    "validate_mesh",
    "UNITS",
    "Reader",
    "read_input",
    "register_reader",
    "supported_suffixes",
    "validate_grid",
    "read_npz",
    "read_npy",
    "read_csv",
    "read_vts",
]

InputData = GridInput | MeshInput | SectionsInput | StepInput
Reader = Callable[[Path], InputData]

_READERS: dict[str, Reader] = {
    ".npz": read_npz,
    ".npy": read_npy,
    ".csv": read_csv,  # the header tells a grid (i,j,x,y,z) from cross-sections (section,x,y,z)
    ".vts": read_vts,
    ".obj": read_obj,
    ".stl": read_stl,
    ".ply": read_ply,
    ".off": read_off,
    ".vtp": read_vtp,
    ".step": read_step,
    ".stp": read_step,
}

# Known formats without a reader yet: suffix -> what it holds.
_PLANNED: dict[str, str] = {}


def register_reader(suffixes: Iterable[str], reader: Reader) -> None:
    """Install `reader` for each suffix (".obj", ...), replacing a planned or older entry."""
    for suffix in suffixes:
        key = suffix.lower() if suffix.startswith(".") else "." + suffix.lower()
        _PLANNED.pop(key, None)
        _READERS[key] = reader


def supported_suffixes() -> tuple[str, ...]:
    """The suffixes that have a reader, sorted."""
    return tuple(sorted(_READERS))


def read_input(path: str | os.PathLike[str]) -> InputData:
    """Read one input file by its suffix.

    Raises InputError naming the file for an unknown suffix, a format not supported yet, or any
    content that is not a usable surface.
    """
    p = Path(path)
    suffix = p.suffix.lower()
    reader = _READERS.get(suffix)
    if reader is not None:
        return reader(p)
    supported = ", ".join(supported_suffixes())
    if suffix in _PLANNED:
        raise InputError(
            p, f"{_PLANNED[suffix]} ({suffix}) are not supported yet; supported now: {supported}"
        )
    shown = f"unknown file type {suffix!r}" if suffix else "no file suffix"
    raise InputError(p, f"{shown}; supported: {supported}")
