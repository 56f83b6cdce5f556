"""The JSON Schema of the scenario format (sides/scenario/schema.py) and the commands that
write it and validate files (``telewalk schema``, ``telewalk validate``)."""

from __future__ import annotations

import json

import pytest

from orchestrator.cli import COMMANDS, EXIT_BAD_INPUT, EXIT_OK, build_parser
from sides.scenario import SCHEMA_PATH, scenario_json_schema
from tests.conftest import EXAMPLE
from tests.support.scenario import BASE


def _telewalk(*argv: str) -> int:
    """``telewalk ARGV`` in this process (without its logging set-up)."""
    args = build_parser().parse_args(argv)
    return COMMANDS[args.command](args)


def test_schema_file_is_up_to_date():
    committed = json.loads(SCHEMA_PATH.read_text(encoding="utf-8"))
    assert committed == scenario_json_schema(), "run: telewalk schema --write"
    assert committed["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    assert committed["$id"] and committed["title"]
    assert "schema" in committed["required"] and "schema_id" not in committed["properties"]


def test_example_satisfies_the_json_schema():
    jsonschema = pytest.importorskip("jsonschema")
    yaml = pytest.importorskip("yaml")
    schema = scenario_json_schema()
    jsonschema.Draft202012Validator.check_schema(schema)
    jsonschema.Draft202012Validator(schema).validate(yaml.safe_load(EXAMPLE.read_text()))


def test_cli_writes_schema_and_validates(tmp_path, capsys):
    out = tmp_path / "schema" / "s.json"
    assert _telewalk("schema", "--write", str(out)) == EXIT_OK
    assert json.loads(out.read_text()) == scenario_json_schema()
    assert _telewalk("validate", str(EXAMPLE)) == EXIT_OK
    bad = tmp_path / "bad.yaml"
    bad.write_text(BASE + "mode: sometimes\n")
    assert _telewalk("validate", str(bad)) == EXIT_BAD_INPUT
    assert "mode" in capsys.readouterr().err


def test_cli_schema_write_without_a_path_is_the_committed_file():
    assert build_parser().parse_args(["schema", "--write"]).write is True
    assert build_parser().parse_args(["schema"]).write is None
