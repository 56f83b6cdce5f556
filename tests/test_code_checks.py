"""The code checks CI runs with the tests: ruff's lint and format, and the import layers
(``[tool.importlinter]`` in pyproject.toml: sites never import each other; what they share
imports no site and not the orchestrator)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from .conftest import ROOT

BIN = Path(sys.executable).parent


def _run(*cmd: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize(
    "args", [("check", "."), ("format", "--check", ".")], ids=["lint", "format"]
)
def test_ruff_is_clean(args: tuple[str, ...]) -> None:
    out = _run(str(BIN / "ruff"), *args)
    assert out.returncode == 0, out.stdout + out.stderr


def test_the_import_layers_hold() -> None:
    out = _run(str(BIN / "lint-imports"))
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr
    assert "0 broken" in out.stdout
