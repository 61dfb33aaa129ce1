"""The exception tree. Every error a user can cause is a FlattenError; the CLI turns it into
one line and an exit code, everything else is a bug and keeps its traceback."""

from __future__ import annotations

__all__ = ["FlattenError", "InputError", "OptionsError", "LayoutError", "SchedulerError", "BudgetError"]


class FlattenError(Exception):
    """Base of every error the tool reports to the user."""

    exit_code = 3


class InputError(FlattenError, ValueError):
    """An input file could not be read or is not a usable surface.

    The message names the file and, where it applies, the line or field and what was expected.
    """

    def __init__(self, path: object, problem: str) -> None:
        self.path = str(path)
        self.problem = problem
        super().__init__(f"{self.path}: {problem}")


class OptionsError(FlattenError, ValueError):
    """A combination of options that cannot work for this input."""


class LayoutError(FlattenError, ValueError):
    """The pieces cannot be placed on the material (a piece wider than the sheet)."""


class SchedulerError(OptionsError):
    """--executor dask cannot run: dask.distributed is missing or the scheduler cannot be reached."""

    exit_code = 2


class BudgetError(FlattenError, MemoryError):
    """A stage would need more memory than the input's size justifies (a ruling search over two
    directrices of tens of thousands of points each): refused before anything is allocated."""
