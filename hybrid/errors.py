"""Errors a user can cause, carrying where in their input the problem is.

Every module raises :class:`InputError` (or a subclass) for bad user input so the
CLI can print one message and exit with code 2 instead of a traceback. Location
fields are optional because not every source knows a line (a YAML field path or a
CLI option is just as precise).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

EXIT_OK = 0
EXIT_FAILED = 1  # ran fine, but no valid result (infeasible, validation failed)
EXIT_INPUT = 2  # the user's input is wrong
EXIT_INTERRUPTED = 130


@dataclass
class HybridError(Exception):
    """Base class: an error with a location in the user's input."""

    message: str
    file: str | Path | None = None
    line: int | None = None
    column: int | None = None
    field: str | None = None

    def __post_init__(self) -> None:
        super().__init__(self.message)

    def location(self) -> str:
        parts: list[str] = []
        if self.file is not None:
            loc = str(self.file)
            if self.line is not None:
                loc += f":{self.line}"
                if self.column is not None:
                    loc += f":{self.column}"
            parts.append(loc)
        if self.field:
            parts.append(f"field '{self.field}'")
        return ", ".join(parts)

    def __str__(self) -> str:
        loc = self.location()
        return f"{loc}: {self.message}" if loc else self.message


class InputError(HybridError):
    """Bad user input: a file, a field, an option. CLI exit code 2."""


class PDDLError(InputError):
    """Malformed or inconsistent PDDL."""


class SceneError(InputError):
    """Malformed scene file or a scene that does not match the problem."""


class PluginError(InputError):
    """Unknown or broken plugin (search strategy, objective, backend)."""
