"""Shared check of the fuzz tests: a reader either reads a usable surface or says why in one
InputError naming the file; nothing else may escape."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from flatten_cli.errors import InputError
from flatten_cli.readers import read_input


def assert_reads_or_input_error(path: Path) -> None:
    try:
        data = read_input(path)
    except InputError as exc:
        assert str(exc).startswith(str(path))
        return
    assert np.isfinite(data.points).all()
    if data.points.ndim == 3:  # a grid
        assert data.points.shape[2] == 3
