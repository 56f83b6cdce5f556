"""Exceptions of the FMU package (DESIGN.md §5).

- :class:`FmuError`: base of every error raised by ``fmus``;
- :class:`BuildError`: compiling C sources failed (compiler missing, or it refused the
  sources); carries the command and the compiler's stderr;
- :class:`ParameterError`: a model refused its parameters; also a :class:`ValueError`,
  and names the field at fault.
"""

from __future__ import annotations

from collections.abc import Sequence


class FmuError(Exception):
    """Base of the errors of the ``fmus`` package."""


class BuildError(FmuError):
    """Compiling C sources into a shared library failed.

    Attributes:
        command: the compiler command line that failed (empty when none was run).
        stderr: what the compiler wrote on stderr ("" when it could not be started).
    """

    def __init__(self, message: str, command: Sequence[str] = (), stderr: str = "") -> None:
        """``message`` states what failed; the compiler's stderr is appended to it."""
        self.command: tuple[str, ...] = tuple(command)
        self.stderr: str = stderr
        full = f"{message}\n{stderr.rstrip()}" if stderr.strip() else message
        super().__init__(full)


class ParameterError(FmuError, ValueError):
    """A model refused a parameter.

    Attributes:
        field: the name of the parameter at fault (e.g. ``"delay_ms"``).
    """

    def __init__(self, field: str, message: str) -> None:
        """``message`` names the field and the value, e.g. "delay_ms: must be >= 0, got -1"."""
        self.field: str = field
        super().__init__(message)
