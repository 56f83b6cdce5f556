"""The scenario's error type and the wording of its problems.

Every problem a scenario can have becomes one readable line that names the field (a
dotted path, list indices as ``[i]``, a key holding a dot in quotes), the value given and
what was expected, and, when the scenario came from YAML, its line. All of them are raised
together as one :class:`ScenarioError` (the CLI exits 2).

The checks of the models raise their own problems with :func:`problem` (one) or
:func:`raise_problems` (several, each at its own location), so that pydantic collects
them with its own errors; :func:`translate` turns the lot into lines.
"""

from __future__ import annotations

import difflib
from collections.abc import Callable, Sequence
from typing import Any

from pydantic import BaseModel, ValidationError
from pydantic_core import InitErrorDetails, PydanticCustomError

from sides.scenario.fields import field_types, is_model, type_at

__all__ = [
    "LineOf",
    "Problem",
    "ScenarioError",
    "fmt",
    "message",
    "problem",
    "raise_problems",
    "render_path",
    "show",
    "suggest",
    "translate",
]

Problem = tuple[tuple[str | int, ...], str, Any]
"""One problem found by a check: (location relative to what it checked, message, value)."""

LineOf = Callable[[tuple[str | int, ...]], int | None]
"""The source line of a location, when known."""

_KIND = "scenario"  # the pydantic error type of the problems our checks raise


class ScenarioError(Exception):
    """A scenario that cannot be run: one readable line per problem.

    Attributes:
        problems: every problem found, each naming the field path, the value given and
            what was expected.
        source: the file (or ``"<string>"``) the scenario came from, when known.
    """

    def __init__(self, problems: Sequence[str], source: str | None = None) -> None:
        self.problems: list[str] = list(problems) or ["invalid scenario"]
        self.source = source
        super().__init__("\n".join(self.problems))

    def __str__(self) -> str:
        return "\n".join(self.problems)


def problem(message: str) -> PydanticCustomError:
    """A validation error of ours: the message already names the values."""
    return PydanticCustomError(_KIND, "{detail}", {"detail": message})


def raise_problems(title: str, problems: list[Problem]) -> None:
    """Raise every (relative loc, message, value) at once, as one ValidationError."""
    if problems:
        raise ValidationError.from_exception_data(
            title,
            [
                InitErrorDetails(type=problem(msg), loc=loc, input=value)
                for loc, msg, value in problems
            ],
        )


def fmt(value: Any) -> str:
    """A number as short as it reads (``20``, ``0.005``); anything else as its text."""
    return f"{value:g}" if isinstance(value, int | float) else str(value)


def show(value: Any, limit: int = 60) -> str:
    """A value as a problem quotes it: its repr, cut at ``limit`` characters."""
    text = "none" if value is None else repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def suggest(word: str, choices: list[str]) -> str:
    """``"; did you mean 'x'?"`` for the choice closest to a misspelt ``word``, or ``""``."""
    close = difflib.get_close_matches(word, choices, n=1)
    return f"; did you mean {close[0]!r}?" if close else ""


def render_path(loc: Sequence[str | int]) -> str:
    """('events', 0, 'set', 'a.b') → "events[0].set['a.b']"."""
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        elif "." in part or not part:
            out += f"[{part!r}]"
        else:
            out += f".{part}" if out else part
    return out


def _render(loc: Sequence[str | int], message: str, line: int | None = None) -> str:
    where = render_path(loc) or "scenario"
    suffix = f" (line {line})" if line is not None else ""
    return f"{where}: {message}{suffix}"


_EXPECTED: dict[str, Callable[[dict[str, Any]], str]] = {
    "greater_than": lambda c: f"a number > {fmt(c['gt'])}",
    "greater_than_equal": lambda c: f"a number >= {fmt(c['ge'])}",
    "less_than": lambda c: f"a number < {fmt(c['lt'])}",
    "less_than_equal": lambda c: f"a number <= {fmt(c['le'])}",
    "finite_number": lambda c: "a finite number",
    "float_type": lambda c: "a number",
    "float_parsing": lambda c: "a number",
    "int_type": lambda c: "an integer",
    "int_parsing": lambda c: "an integer",
    "int_from_float": lambda c: "an integer",
    "string_type": lambda c: "a string",
    "bool_type": lambda c: "true or false",
    "dict_type": lambda c: "a mapping",
    "model_type": lambda c: "a mapping",
    "model_attributes_type": lambda c: "a mapping",
    "list_type": lambda c: "a list",
    "literal_error": lambda c: str(c["expected"]),
    "string_pattern_mismatch": lambda c: f"a string matching {c['pattern']}",
    "too_short": lambda c: f"at least {c['min_length']} item(s)",
    "too_long": lambda c: f"at most {c['max_length']} item(s)",
}


def message(error: Any, root: type[BaseModel]) -> str:
    """One pydantic error (without its location) as 'got …; expected …'.

    ``root`` is the model the error's location starts from; an unknown field lists the
    fields of its parent there.
    """
    kind = error["type"]
    ctx = error.get("ctx") or {}
    loc = tuple(error["loc"])
    if kind == _KIND:
        return str(ctx.get("detail", error["msg"]))
    if kind == "missing":
        return "required field is missing"
    if kind == "extra_forbidden":
        parent = type_at(root, loc[:-1])
        if is_model(parent):
            fields = list(field_types(parent))
            name = str(loc[-1])
            return f"unknown field{suggest(name, fields)} (valid fields: {', '.join(fields)})"
        return "unknown field"
    if kind in _EXPECTED:
        expected = _EXPECTED[kind](ctx)
    else:
        msg = str(error["msg"])
        expected = msg.removeprefix("Input should be ").removeprefix("Value error, ")
    return f"got {show(error.get('input'))}; expected {expected}"


def translate(
    exc: ValidationError, root: type[BaseModel], line_of: LineOf | None = None
) -> list[str]:
    """Every error of ``exc`` (raised validating ``root``) as one line, with its line."""
    problems = []
    for error in exc.errors(include_url=False):
        loc = tuple(error["loc"])
        problems.append(_render(loc, message(error, root), line_of(loc) if line_of else None))
    return problems
