"""The validation context: what a scenario is checked against that the schema cannot know.

The schema imports nothing of the project, so it does not know which master devices and
robots this version can run: they are the variants of ``sides.registry``. The caller says
so through pydantic's validation context::

    Scenario.model_validate(doc, context=variants_context({"master": [...], "slave": [...]}))
    load_scenario(path, context=sides.registry.validation_context())

With the variants given, ``master.device`` must be one of the ``master`` variants and
``slave.robot`` one of the ``slave`` variants, or validation refuses them naming the field
and what is available. A role the mapping leaves out, or no context at all, is not checked
(the schema has no list of its own); the runs, ``telewalk validate`` and the sites always
pass ``sides.registry.validation_context()``.

A validated :class:`~sides.scenario.Scenario` keeps the context it was validated with, so
the states its events make (``apply_set``) and its command-line overrides
(``with_overrides``) are checked against the same variants.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

from sides.scenario.errors import problem

__all__ = ["SKIP_EVENT_CHECK", "VARIANTS", "carried", "check_variant", "variants_context"]

VARIANTS = "variants"
"""The context key of the available variants: role (``master``, ``slave``) → names."""

SKIP_EVENT_CHECK = "telewalk_skip_event_check"
"""Context key (internal): the events were checked already, do not apply them again."""


def variants_context(variants: Mapping[str, Iterable[str]]) -> dict[str, Any]:
    """The validation context that checks ``master.device`` and ``slave.robot`` against
    ``variants`` (role → the names available for it, in the order an error lists them)."""
    return {VARIANTS: {role: list(names) for role, names in variants.items()}}


def check_variant(role: str, name: str, context: Any) -> None:
    """Refuse ``name`` when ``context`` lists the variants of ``role`` and it is not one.

    Raises:
        PydanticCustomError: naming the value and what is available.
    """
    table = context.get(VARIANTS) if isinstance(context, Mapping) else None
    if not isinstance(table, Mapping) or role not in table:
        return
    available = list(table[role])
    if name not in available:
        raise problem(
            f"{name!r} is not available in this version (available: {', '.join(available)})"
        )


def carried(context: Any) -> dict[str, Any] | None:
    """The part of a validation ``context`` that later validations of the same run reuse
    (everything but the internal keys), or None without one."""
    if not isinstance(context, Mapping):
        return None
    kept = {key: value for key, value in context.items() if key != SKIP_EVENT_CHECK}
    return kept or None
