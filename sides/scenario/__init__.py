"""Scenario files, format v1 (DESIGN.md §3, contract): the schema, a leaf of the project.

A scenario is a YAML file that says everything a run needs: the link, the two sites, the
simulated humans and the time-triggered events. It is validated as a whole before anything
starts; every problem is reported at once, each naming the field (dotted path, list
indices as ``[i]``), the value given and what was expected, and all of them raise
:class:`ScenarioError` (the CLI exits 2). A value that this version cannot run yet
(``coupling: posture_reflecting``, a ``master.device`` or ``slave.robot`` that is not an
available variant) is refused the same way, never silently ignored.

This package imports nothing of the project (only pydantic and PyYAML), so every layer
may use it. What it cannot know, the master devices and robots this version has, the
caller passes as pydantic's validation context (:mod:`sides.scenario.context`):
``sides.registry.validation_context()`` gives the registered variants. Without a context
the names are not checked; ``telewalk run``, ``telewalk validate``, ``telewalk fmu export``
and the sites always pass one.

Modules: :mod:`~sides.scenario.sections` (the link, sites, people, events),
:mod:`~sides.scenario.model` (the whole scenario), :mod:`~sides.scenario.overrides`
(dotted-path changes), :mod:`~sides.scenario.errors` (the error and its wording),
:mod:`~sides.scenario.context` (the validation context), :mod:`~sides.scenario.loader`
(YAML with line numbers), :mod:`~sides.scenario.schema` (the JSON Schema).

Public API::

    load_scenario(path, context=...) -> Scenario
    load_scenario_text(path, context=...) -> (Scenario, text)   # the text goes to MCAP metadata
    parse_scenario(text, source="<string>", context=...) -> Scenario
    validate_scenario(data, context=...) -> Scenario
    Scenario.model_validate(data, context=variants_context({...}))
    scenario_json_schema() -> dict
    Scenario.step_ns / duration_ns / n_steps / events_in_step(k)
    Scenario.apply_set({"dotted.path": value, ...}) -> Scenario
    Scenario.with_overrides(mode=..., seed=...) -> Scenario
    ScenarioError(problems)                                     # .problems: list[str]
"""

from __future__ import annotations

from sides.scenario.context import VARIANTS, variants_context
from sides.scenario.errors import ScenarioError
from sides.scenario.loader import load_scenario, load_scenario_text, parse_scenario
from sides.scenario.model import SCHEMA_ID, Scenario, validate_scenario
from sides.scenario.overrides import FIXED_PATHS
from sides.scenario.schema import (
    SCHEMA_PATH,
    SCHEMA_URI,
    scenario_json_schema,
    scenario_json_schema_text,
)
from sides.scenario.sections import (
    LINK_KEYS,
    Admittance,
    Cameras,
    Collaborator,
    Device1Dof,
    Environment1Dof,
    Event,
    Gripper,
    HandAdmittance,
    Head,
    Launch,
    LinkDirection,
    Master,
    Network,
    Operator,
    PathPoint,
    Realtime,
    Slave,
    Slave1Dof,
)

__all__ = [
    "FIXED_PATHS",
    "LINK_KEYS",
    "SCHEMA_ID",
    "SCHEMA_PATH",
    "SCHEMA_URI",
    "VARIANTS",
    "Admittance",
    "Cameras",
    "Collaborator",
    "Device1Dof",
    "Environment1Dof",
    "Event",
    "Gripper",
    "HandAdmittance",
    "Head",
    "Launch",
    "LinkDirection",
    "Master",
    "Network",
    "Operator",
    "PathPoint",
    "Realtime",
    "Scenario",
    "ScenarioError",
    "Slave",
    "Slave1Dof",
    "load_scenario",
    "load_scenario_text",
    "parse_scenario",
    "scenario_json_schema",
    "scenario_json_schema_text",
    "validate_scenario",
    "variants_context",
]
