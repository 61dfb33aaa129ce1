"""Writing files so that a failed run leaves nothing half-written.

Every output is first written under a hidden temporary name in the same folder (so the final
rename stays on one file system and is atomic), then moved into place with os.replace.
"""

from __future__ import annotations

import os
import uuid
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path

__all__ = ["temp_name", "atomic_output", "atomic_write_text", "replace_together"]


def temp_name(path: Path) -> Path:
    """A fresh hidden name next to ``path`` that no output glob (``*.dxf`` ...) matches."""
    return path.with_name(f".{path.name}.{os.getpid()}-{uuid.uuid4().hex[:12]}.tmp")


def _remove(path: Path) -> None:
    try:
        path.unlink()
    except FileNotFoundError:
        pass


@contextmanager
def atomic_output(path: Path) -> Iterator[Path]:
    """Yield a temporary path to write; on success it replaces ``path``, on error it is removed.

    An existing ``path`` is left untouched when the block raises.
    """
    path = Path(path)
    tmp = temp_name(path)
    try:
        yield tmp
        os.replace(tmp, path)
    except BaseException:
        _remove(tmp)
        raise


def atomic_write_text(path: Path, text: str, encoding: str = "utf-8") -> None:
    """Write ``text`` to ``path`` atomically (with "\\n" line ends on every platform)."""
    with atomic_output(path) as tmp:
        with open(tmp, "w", encoding=encoding, newline="\n") as stream:
            stream.write(text)


@contextmanager
def replace_together(paths: Sequence[Path]) -> Iterator[list[Path]]:
    """Yield one temporary path per final path; move them all into place only if the block succeeds.

    Used when several files form one result: a failure in any of them removes every temporary
    file of the block, so no final file is written at all.
    """
    finals = [Path(p) for p in paths]
    temps = [temp_name(p) for p in finals]
    try:
        yield temps
        for tmp, final in zip(temps, finals, strict=True):
            os.replace(tmp, final)
    except BaseException:
        for tmp in temps:
            _remove(tmp)
        raise
