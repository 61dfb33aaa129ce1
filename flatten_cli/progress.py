"""The stages of one input as it runs (reading, dividing, stripes n so far, measuring, laying out,
writing), for a person at a terminal: the library reports them here, and only `flatten run`
listens (a rich status line, on a terminal, for an input that takes more than about 2 s)."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager

__all__ = ["report", "listening"]

_listener: Callable[[str, str], None] | None = None


def report(stage: str, detail: str = "") -> None:
    """Say that the input reached ``stage`` (``detail``: how far within it). Free when no one listens."""
    if _listener is not None:
        _listener(stage, detail)


@contextmanager
def listening(callback: Callable[[str, str], None]) -> Iterator[None]:
    """Send every report to ``callback`` (stage, detail) while the block runs."""
    global _listener
    before, _listener = _listener, callback
    try:
        yield
    finally:
        _listener = before
