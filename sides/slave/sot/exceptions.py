"""Exceptions of the Stack of Tasks (paper Sec. III-A).

- :class:`SotError`: base of every error raised by ``sides.slave.sot``;
- :class:`TaskNotFoundError`: a stack operation named a task that is not in the stack
  (also a :class:`KeyError`);
- :class:`DuplicateTaskError`: a task was pushed under a name already in the stack;
- :class:`DimensionError`: an error, a Jacobian, a weight or a limit has the wrong shape
  (also a :class:`ValueError`);
- :class:`StructureError`: the generated solver does not match the stack's structure (number of
  levels, their dimensions, n) and compiling one now was not allowed.
"""

from __future__ import annotations


class SotError(Exception):
    """Base of the errors of the Stack of Tasks."""


class TaskNotFoundError(SotError, KeyError):
    """No task of that name in the stack."""

    def __init__(self, name: str) -> None:
        """``name`` is the task that was asked for."""
        self.name: str = name
        super().__init__(f"no task named {name!r} in the stack")

    def __str__(self) -> str:
        """The message (not KeyError's quoted repr)."""
        return str(self.args[0])


class DuplicateTaskError(SotError, ValueError):
    """A task of that name is already in the stack."""


class DimensionError(SotError, ValueError):
    """An array has the wrong shape for its task or for the robot's n degrees of freedom."""


class StructureError(SotError):
    """No generated solver for the stack's structure, and compiling one mid-run was refused."""
