"""Grids stored as NumPy files: `.npz` (key `points`, optional `u`, `v`, `units`) and `.npy`."""

from __future__ import annotations

import io
import os

import numpy as np

from ..errors import InputError
from .base import GridInput, one_line, read_bytes, validate_grid

__all__ = ["read_npz", "read_npy"]

_NPY_MAGIC = b"\x93NUMPY"
_ZIP_MAGICS = (b"PK\x03\x04", b"PK\x05\x06")  # a member first, or an empty archive
_KEYS = ("points", "u", "v", "units")


def read_npz(path: str | os.PathLike[str]) -> GridInput:
    """Read a grid from an `.npz` archive: `points` (nv, nu, 3), optional `u` (nu,), `v` (nv,), `units`.

    A plain `.npy` array under this suffix is accepted as the points.
    """
    return _read_numpy(path)


def read_npy(path: str | os.PathLike[str]) -> GridInput:
    """Read a grid from an `.npy` file holding the (nv, nu, 3) points array itself.

    An `.npz` archive under this suffix is read as in `read_npz`.
    """
    return _read_numpy(path)


def _read_numpy(path: str | os.PathLike[str]) -> GridInput:
    data = read_bytes(path)
    arrays, names = _decode(path, data)
    if "points" not in arrays:
        listed = ", ".join(sorted(names)[:10]) if names else "nothing, the archive is empty"
        raise InputError(path, f"no array named 'points' in the .npz archive (found: {listed})")
    return validate_grid(path, arrays["points"], arrays.get("u"), arrays.get("v"), arrays.get("units"))


def _decode(path: str | os.PathLike[str], data: bytes) -> tuple[dict[str, np.ndarray], list[str]]:
    """The arrays of an .npy file ({"points": array}) or the known keys of an .npz archive,
    and the names of all members."""
    if data.startswith(_NPY_MAGIC):
        what = "an .npy array"
    elif data.startswith(_ZIP_MAGICS):
        what = "an .npz archive"
    elif data[:1] == b"\x80":
        # np.load would fall back to unpickling, which can run code: refuse it plainly.
        raise InputError(
            path, "holds pickled Python objects, which are not loaded (save arrays with np.save or np.savez)"
        )
    else:
        raise InputError(
            path,
            f"not a NumPy .npy or .npz file (it starts with {data[:8]!r} instead of the NumPy "
            "or zip signature)",
        )
    try:
        loaded = np.load(io.BytesIO(data), allow_pickle=False)
        if isinstance(loaded, np.ndarray):
            return {"points": np.array(loaded)}, ["points"]
        with loaded:
            names = list(loaded.files)
            # Members are decompressed lazily, so read them inside the guard.
            arrays = {key: np.array(loaded[key]) for key in _KEYS if key in names}
        return arrays, names
    except MemoryError:
        raise InputError(path, f"{what} that declares an array too large to load") from None
    except Exception as exc:
        # A damaged file can make numpy or zipfile raise nearly anything (BadZipFile, zlib.error,
        # EOFError, ValueError for a bad header or refused object arrays, struct.error, ...);
        # each of them only means these bytes are not a readable grid.
        raise InputError(path, f"cannot be read as {what} ({one_line(exc)})") from None
