"""A small valid scenario (the 1-DOF example's sites) and helpers that parse it with extra
YAML and collect its problems, as the scenario tests use them."""

from __future__ import annotations

import textwrap
from typing import Any

import pytest

from sides.registry import validation_context
from sides.scenario import Scenario, ScenarioError, parse_scenario

BASE = """\
schema: telewalk/scenario/v1
name: test
duration_s: 1
seed: 0
master:
  device: mass_1dof
  mass_1dof: {}
slave:
  robot: mass_1dof
  mass_1dof: {}
"""

#: What ``telewalk`` validates against: the variants of sides.registry.
REGISTRY = validation_context()


def scenario(extra: str = "", base: str = BASE, context: dict[str, Any] | None = None) -> Scenario:
    """``base`` plus the dedented YAML ``extra``, parsed against ``context`` (the registry's
    variants unless given)."""
    return parse_scenario(
        base + textwrap.dedent(extra), context=REGISTRY if context is None else context
    )


def problems(extra: str = "", base: str = BASE, context: dict[str, Any] | None = None) -> list[str]:
    """The problems :func:`scenario` raises (it must raise)."""
    with pytest.raises(ScenarioError) as info:
        scenario(extra, base, context)
    assert str(info.value) == "\n".join(info.value.problems)
    return info.value.problems


def one_problem(extra: str = "", base: str = BASE, context: dict[str, Any] | None = None) -> str:
    """The one problem :func:`scenario` raises."""
    found = problems(extra, base, context)
    assert len(found) == 1, found
    return found[0]
