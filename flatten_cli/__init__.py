"""flatten_cli: curved surfaces to flat cutting patterns made of developable stripes."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"
__all__ = ["__version__", "flatten_file", "Options", "FlattenError", "InputError"]

if TYPE_CHECKING:
    from .errors import FlattenError, InputError
    from .options import Options
    from .pipeline import flatten_file


def __getattr__(name: str) -> Any:
    # Heavy modules load on first use, so `flatten --help` stays fast.
    if name == "flatten_file":
        from .pipeline import flatten_file

        return flatten_file
    if name == "Options":
        from .options import Options

        return Options
    if name in ("FlattenError", "InputError"):
        from . import errors

        return getattr(errors, name)
    raise AttributeError(name)
