"""Dotted-path changes of a scenario: the ``set`` of an event and ``Scenario.apply_set``.

A change names a field by its dotted path in the file (``network.master_to_slave.loss``,
``master.operator.path.0.x``; a dict field takes the rest of the path as its key, as in
``network.rates_hz.slave/camera/left``) and gives its new value. Some fields are fixed for
the whole run (:data:`FIXED_PATHS`): no event may set them, nor a block that holds one.

The functions take the root model class as an argument and work on plain data (a model
dump), so this module does not import the models.
"""

from __future__ import annotations

import copy
import typing
from typing import Any

from pydantic import BaseModel, ValidationError

from sides.scenario.errors import Problem, message, render_path, show, suggest
from sides.scenario.fields import field_types, is_model, unwrap

__all__ = ["FIXED_PATHS", "apply_changes", "fixed_path", "resolve"]

FIXED_PATHS: tuple[str, ...] = (
    "schema",
    "name",
    "seed",
    "mode",
    "step_ms",
    "lookahead",
    "realtime",
    "duration_s",
    "coupling",
    "launch",
    "events",
    "master.device",
    "slave.robot",
)
"""Scenario paths that are fixed for a run: an event may not set them (nor anything in them)."""


def fixed_path(path: str) -> str | None:
    """Why ``path`` may not be set by an event, or None."""
    for fixed in FIXED_PATHS:
        if path == fixed:
            return f"{path} cannot be changed by an event (it is fixed for the whole run)"
        if path.startswith(fixed + "."):
            return f"{path} cannot be changed by an event ({fixed} is fixed for the whole run)"
        if fixed.startswith(path + "."):
            return (
                f"{path} cannot be changed by an event: it holds {fixed}, which is fixed for "
                "the whole run (set the fields inside it instead)"
            )
    return None


def resolve(
    root: type[BaseModel], state: dict[str, Any] | None, path: str
) -> tuple[tuple[str | int, ...] | None, str]:
    """The loc that dotted ``path`` names inside ``root``, or (None, why not).

    With ``state`` (a dump of ``root``) the path must also exist in it (no step through a
    null block, list indices in range); with None only the structure of the format is
    checked. A dict field takes the rest of the path as its key (``network.rates_hz.slave/out``).
    """
    parts = path.split(".")
    if not path or any(not p for p in parts):
        return None, "not a dotted path to a scenario field (e.g. network.master_to_slave.loss)"
    current: Any = root
    data: Any = state
    loc: list[str | int] = []
    for i, part in enumerate(parts):
        where = render_path(tuple(loc)) or "the scenario"
        current = unwrap(current)
        origin = typing.get_origin(current)
        if is_model(current):
            fields = field_types(current)
            if part not in fields:
                return None, (
                    f"no such field: {where} has no field {part!r}"
                    f"{suggest(part, list(fields))} (fields: {', '.join(fields)})"
                )
            loc.append(part)
            current = fields[part]
            if state is not None:
                data = data.get(part) if isinstance(data, dict) else None
                if data is None and i + 1 < len(parts):
                    return None, f"no such field: {render_path(tuple(loc))} is not set (null)"
        elif origin is dict:
            loc.append(".".join(parts[i:]))
            return tuple(loc), ""
        elif origin is list:
            in_range = part.isdigit() and (
                state is None or (isinstance(data, list) and int(part) < len(data))
            )
            if not in_range:
                size = f" of {len(data)} item(s)" if isinstance(data, list) else ""
                return None, f"no such field: {where} is a list{size}, {part!r} is not an index"
            loc.append(int(part))
            current = typing.get_args(current)[0]
            if state is not None:
                data = data[int(part)]
        else:
            return None, f"no such field: {where} is a value, it has no field {part!r}"
    return tuple(loc), ""


def _put(state: dict[str, Any], loc: tuple[str | int, ...], value: Any) -> None:
    target: Any = state
    for part in loc[:-1]:
        target = target[part]
    target[loc[-1]] = copy.deepcopy(value)


def apply_changes(
    root: type[BaseModel],
    state: dict[str, Any],
    changes: dict[str, Any],
    *,
    revalidate: bool,
    context: dict[str, Any] | None = None,
) -> tuple[dict[str, Any], list[Problem]]:
    """Apply dotted-path ``changes`` to a copy of ``state`` (a dump of ``root``).

    Returns the new state and the problems, each as (loc relative to the changes: the path
    string as one key, message, value). With ``revalidate`` the new state is validated as a
    whole ``root`` (without its events), with the validation ``context`` given.
    """
    new_state = copy.deepcopy(state)
    errors: list[Problem] = []
    applied: dict[str, Any] = {}
    for path, value in changes.items():
        if not isinstance(path, str):
            errors.append(((str(path),), f"got {show(path)}; expected a dotted path string", path))
            continue
        why = fixed_path(path)
        if why:
            errors.append(((path,), why, value))
            continue
        loc, why = resolve(root, new_state, path)
        if loc is None:
            errors.append(((path,), why, value))
            continue
        _put(new_state, loc, value)
        applied[path] = value
    if not revalidate or not applied:
        return new_state, errors
    try:
        root.model_validate(dict(new_state, events=[]), context=context)
    except ValidationError as exc:
        errors.extend(_changes_errors(root, exc, applied))
    return new_state, errors


def _changes_errors(
    root: type[BaseModel], exc: ValidationError, changes: dict[str, Any]
) -> list[Problem]:
    """Attribute the errors of a re-validated scenario to the changed paths."""
    locs: dict[str, tuple[str | int, ...]] = {}
    for path in changes:
        loc, _ = resolve(root, None, path)
        locs[path] = loc or (path,)
    out: list[Problem] = []
    for error in exc.errors(include_url=False):
        inner_loc = tuple(error["loc"])
        text = message(error, root)
        owner = next(
            (p for p, loc in locs.items() if inner_loc[: len(loc)] == loc),
            None,
        )
        if owner is not None:
            rest = inner_loc[len(locs[owner]) :]
            shown = f"{render_path(rest).lstrip('.')}: {text}" if rest else text
            out.append(((owner,), shown, changes[owner]))
        else:
            where = render_path(inner_loc) or "the scenario"
            target = (next(iter(changes)),) if len(changes) == 1 else ()
            shown = ", ".join(f"{p}={show(v)}" for p, v in changes.items())
            out.append((target, f"setting {shown} breaks {where}: {text}", None))
    return out
