"""The JSON Schema of scenario format v1, for editors and other tools.

It is generated from the models and committed as ``scenarios/schema/scenario-v1.schema.json``
(``telewalk schema --write`` regenerates it there; a test checks that it is up to date).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from sides.scenario.model import Scenario

__all__ = ["SCHEMA_PATH", "SCHEMA_URI", "scenario_json_schema", "scenario_json_schema_text"]

SCHEMA_URI = "urn:telewalk:scenario:v1"
"""The ``$id`` of the JSON Schema."""

SCHEMA_PATH = (
    Path(__file__).resolve().parents[2] / "scenarios" / "schema" / "scenario-v1.schema.json"
)
"""Where the generated JSON Schema is committed (in a checkout of the repository)."""


def scenario_json_schema() -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of scenario format v1.

    It carries the structure, types and ranges; the checks across fields (the lockstep
    bound, events, available devices and robots) are made by
    :func:`sides.scenario.load_scenario`.
    """
    schema = Scenario.model_json_schema(by_alias=True)
    schema.pop("title", None)
    description = schema.pop("description", "")
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "$id": SCHEMA_URI,
        "title": "telewalk scenario v1",
        "description": description
        + " Checks across fields (the lockstep delay bound, events, available devices and "
        "robots) are made by `telewalk validate FILE`.",
        **schema,
    }


def scenario_json_schema_text() -> str:
    """The JSON Schema as the text committed in ``scenarios/schema/``."""
    return json.dumps(scenario_json_schema(), indent=2, ensure_ascii=False) + "\n"
