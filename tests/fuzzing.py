"""Shared parts of the fuzz tests: near-valid files made by byte edits, and the check that a
reader either reads a usable surface or says why in one InputError naming the file; nothing
else may escape."""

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


def edited(data: bytes, edits: list[tuple[str, float, bytes]]) -> bytes:
    """data after each edit (op, where in [0, 1], payload): flip a byte, cut the rest, or insert."""
    out = bytearray(data)
    for op, where, payload in edits:
        at = min(int(where * len(out)), max(len(out) - 1, 0))
        if op == "flip" and out:
            out[at] ^= payload[0] or 0xFF
        elif op == "cut":
            del out[at:]
        else:
            out[at:at] = payload
    return bytes(out)
