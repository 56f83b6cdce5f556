"""Shared helpers of the test suite.

Slow checks are marked ``@pytest.mark.slow`` and left out unless ``--full``
is given (CI runs the fast subset; ``.ci/run --full`` runs everything).
"""

from __future__ import annotations

import logging
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
import yaml

from sides.registry import validation_context
from sides.runtime import Outbox, SiteContext
from sides.scenario import Scenario, parse_scenario

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "scenarios" / "examples" / "bilateral-1dof.yaml"
SHARED_CHECKS = ROOT.parent / "shared" / "checks"


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption("--full", action="store_true", help="also run the slow checks")


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    if config.getoption("--full"):
        return
    skip = pytest.mark.skip(reason="slow: run with --full")
    for item in items:
        if "slow" in item.keywords:
            item.add_marker(skip)


def set_dotted(doc: dict[str, Any], path: str, value: Any) -> None:
    """Set ``doc[a][b][c] = value`` for ``path`` ``a.b.c`` (creating mappings on the way)."""
    *head, last = path.split(".")
    node = doc
    for part in head:
        node = node.setdefault(part, {})
    node[last] = value


def example_scenario(changes: dict[str, Any] | None = None, **top: Any) -> Scenario:
    """The example scenario, parsed, with dotted-path ``changes`` and top-level fields ``top``."""
    doc = yaml.safe_load(EXAMPLE.read_text())
    doc.update(top)
    for path, value in (changes or {}).items():
        set_dotted(doc, path, value)
    return parse_scenario(yaml.safe_dump(doc, sort_keys=False), context=validation_context())


def site_context(role: str, scenario: Scenario) -> SiteContext:
    """A participant's context without a bus: what the runtime hands to a site."""
    return SiteContext(
        role=role, scenario=scenario, outbox=Outbox(), log=logging.getLogger(f"test.{role}")
    )


def write_scenario(
    folder: Path, name: str = "scenario.yaml", *, source: Path = EXAMPLE, **changes: Any
) -> Path:
    """The scenario ``source`` (the 1-DOF example by default) with ``changes`` (dotted paths,
    ``__`` for ``.``) written to ``folder / name``."""
    doc = yaml.safe_load(source.read_text())
    for key, value in changes.items():
        set_dotted(doc, key.replace("__", "."), value)
    path = folder / name
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


def telewalk_command(*args: str) -> list[str]:
    """The command line of ``telewalk ARGS`` with this interpreter."""
    return [sys.executable, "-m", "orchestrator.cli", *args]


def site_command(role: str, run_id: str, *, connect: str, listen: str) -> list[str]:
    """The command line of a site started by hand, as on another machine."""
    return telewalk_command(
        "site", role, "--run-id", run_id, "--connect", connect, "--listen", listen
    )


def telewalk(*args: str, timeout: float = 180.0) -> subprocess.CompletedProcess[str]:
    """Run the ``telewalk`` command (the installed entry point's module) and capture it."""
    return subprocess.run(
        telewalk_command(*args),
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=timeout,
        check=False,
    )


@pytest.fixture
def rng() -> Any:
    """A seeded numpy generator: the same random cases in every run."""
    import numpy as np

    return np.random.default_rng(20240601)
