"""STEP CAD files (`.step`, `.stp`), read with gmsh (OpenCASCADE), imported lazily."""

from __future__ import annotations

import os

from ..errors import InputError
from .base import StepInput, read_bytes

__all__ = ["read_step"]


def read_step(path: str | os.PathLike[str]) -> StepInput:
    read_bytes(path)
    raise InputError(path, "STEP files are not supported yet")
