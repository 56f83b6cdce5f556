"""The structure of the scenario models, as the error wording and the dotted paths see it.

These helpers walk a model class by the names used in files (a field's alias, if it has
one) without building an instance, so that a path such as ``master.operator.path.0.x`` or
the location of a pydantic error can be checked against the format alone. They take the
root model as an argument, so nothing here imports the models themselves.
"""

from __future__ import annotations

import types
import typing
from collections.abc import Sequence
from typing import Any

from pydantic import BaseModel

__all__ = ["field_types", "is_model", "type_at", "unwrap"]


def field_types(model: type[BaseModel]) -> dict[str, Any]:
    """The fields of a model by the name used in files (the alias, if any) → annotation."""
    return {(info.alias or name): info.annotation for name, info in model.model_fields.items()}


def unwrap(annotation: Any) -> Any:
    """``X | None`` → X (the non-None member)."""
    if typing.get_origin(annotation) in (typing.Union, types.UnionType):
        members = [a for a in typing.get_args(annotation) if a is not type(None)]
        if len(members) == 1:
            return members[0]
    return annotation


def is_model(annotation: Any) -> bool:
    """Whether ``annotation`` is a pydantic model class."""
    return isinstance(annotation, type) and issubclass(annotation, BaseModel)


def type_at(root: type[BaseModel], loc: Sequence[str | int]) -> Any:
    """The annotation at ``loc`` inside ``root`` (None when the loc leaves the model)."""
    current: Any = root
    for part in loc:
        current = unwrap(current)
        origin = typing.get_origin(current)
        if is_model(current) and isinstance(part, str):
            current = field_types(current).get(part)
            if current is None:
                return None
        elif origin is list and isinstance(part, int):
            current = typing.get_args(current)[0]
        elif origin is dict:
            current = typing.get_args(current)[1]
        else:
            return None
    return unwrap(current)
