"""Reading scenario files: YAML that keeps the line of every field, then validation.

The YAML is read safely, refuses duplicate keys and reads ``1e3`` as a number (as YAML
1.2 does); a syntax error names the file, line and column. Each schema problem carries the
line of the field it names. Pass the validation context (:mod:`sides.scenario.context`)
to check ``master.device`` and ``slave.robot`` against the variants of this version:
``telewalk`` passes ``sides.registry.validation_context()``.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import yaml

from sides.scenario.errors import ScenarioError
from sides.scenario.model import Scenario, validate_scenario

__all__ = ["load_scenario", "load_scenario_text", "parse_scenario"]


class _Loader(yaml.SafeLoader):
    """Safe YAML that refuses duplicate keys and reads ``1e3`` as a number (as YAML 1.2)."""

    def construct_mapping(self, node: yaml.Node, deep: bool = False) -> dict[Any, Any]:
        if isinstance(node, yaml.MappingNode):
            seen: dict[Any, yaml.Node] = {}
            for key_node, _ in node.value:
                key = self.construct_object(key_node, deep=True)
                try:
                    first = seen.get(key)
                except TypeError:
                    continue
                if first is not None:
                    raise yaml.constructor.ConstructorError(
                        "while constructing a mapping",
                        node.start_mark,
                        f"found duplicate key {key!r} (first at line {first.start_mark.line + 1})",
                        key_node.start_mark,
                    )
                seen[key] = key_node
        return super().construct_mapping(node, deep=deep)


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"),
)


def _node_line(root: yaml.Node | None, loc: tuple[str | int, ...]) -> int | None:
    """The 1-based line of the YAML node at ``loc`` (or of the deepest node on the way)."""
    if root is None:
        return None
    node = root
    line = node.start_mark.line
    for part in loc:
        found: yaml.Node | None = None
        if isinstance(node, yaml.MappingNode):
            for key_node, value_node in node.value:
                if isinstance(key_node, yaml.ScalarNode) and key_node.value == str(part):
                    found, line = value_node, key_node.start_mark.line
                    break
        elif (
            isinstance(node, yaml.SequenceNode)
            and isinstance(part, int)
            and 0 <= part < len(node.value)
        ):
            found = node.value[part]
            line = found.start_mark.line
        if found is None:
            break
        node = found
    return line + 1


def parse_scenario(
    text: str, source: str = "<string>", *, context: dict[str, Any] | None = None
) -> Scenario:
    """Parse and validate a scenario from YAML ``text``.

    Args:
        text: the YAML.
        source: where it came from (a file name), for the messages.
        context: the validation context; None does not check the device and robot names.

    Raises:
        ScenarioError: a YAML syntax error (with line and column), a top level that is not a
            mapping, or every schema problem (each with its line).
    """
    loader = _Loader(text)
    try:
        root = loader.get_single_node()
        data = loader.construct_document(root) if root is not None else None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None) or getattr(exc, "context_mark", None)
        where = f"{source}:{mark.line + 1}:{mark.column + 1}" if mark is not None else source
        problem = getattr(exc, "problem", None) or str(exc)
        context_text = getattr(exc, "context", None)
        context_mark = getattr(exc, "context_mark", None)
        if context_text and context_mark is not None and context_mark is not mark:
            context_text += (
                f" (from line {context_mark.line + 1}, column {context_mark.column + 1})"
            )
        detail = f"{context_text}: {problem}" if context_text else str(problem)
        raise ScenarioError([f"{where}: YAML syntax error: {detail}"], source) from None
    finally:
        loader.dispose()
    scenario = validate_scenario(data, source, lambda loc: _node_line(root, loc), context=context)
    scenario._source_text = text
    return scenario


def load_scenario_text(
    path: str | Path, *, context: dict[str, Any] | None = None
) -> tuple[Scenario, str]:
    """Load a scenario file and also return its text (the recorder stores it in the MCAP).

    Raises:
        ScenarioError: a missing or unreadable file, or an invalid scenario.
    """
    path = Path(path)
    source = str(path)
    try:
        text = path.read_bytes().decode("utf-8")
    except FileNotFoundError:
        raise ScenarioError([f"{source}: no such scenario file"], source) from None
    except IsADirectoryError:
        raise ScenarioError([f"{source}: is a directory, not a scenario file"], source) from None
    except UnicodeDecodeError as exc:
        raise ScenarioError(
            [f"{source}: not UTF-8 text (byte {exc.start}: {exc.reason})"], source
        ) from None
    except OSError as exc:
        raise ScenarioError([f"{source}: cannot read: {exc.strerror or exc}"], source) from None
    return parse_scenario(text, source, context=context), text


def load_scenario(path: str | Path, *, context: dict[str, Any] | None = None) -> Scenario:
    """Load and validate a scenario file (its text stays in ``Scenario.source_text``).

    Raises:
        ScenarioError: a missing or unreadable file, a YAML syntax error, a top level that is
            not a mapping, or every schema problem.
    """
    return load_scenario_text(path, context=context)[0]
