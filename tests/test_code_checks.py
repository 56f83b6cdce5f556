"""The code checks CI runs with the tests: ruff's lint and format, the import layers
(``[tool.importlinter]`` in pyproject.toml: the orchestrator, the sites, what they share, and
fmus and the scenario schema at the bottom, imports pointing down only; sites never import
each other; what they share imports no site and not the orchestrator), and the type checker
(``[tool.mypy]``: mypy on sides, orchestrator and fmus, clean, with at most a few
``# type: ignore`` comments left in them, each saying why). And no test or benchmark
monkeypatches a product object: they drive the product through its public seams (a step
rule, a hand holder, a clock, an environment variable), so what they measure is what runs."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

from .conftest import ROOT

BIN = Path(sys.executable).parent
#: The packages mypy checks (``[tool.mypy] files``) and the most type: ignores left in them.
PRODUCT_PACKAGES = ("sides", "orchestrator", "fmus")
MAX_TYPE_IGNORES = 5
#: The longest product module, lines: a room one reader can hold (about 500).
MAX_PRODUCT_FILE_LINES = 520
_TYPE_IGNORE = re.compile(r"type:\s*ignore")
#: An ignore that names its error codes and says why after them: ``[codes]  # reason``.
_REASONED_IGNORE = re.compile(r"type:\s*ignore\[[\w\-, ]+\]\s*#\s*\S")
#: What patching a product object looks like in a test or a benchmark: pytest's setattr,
#: unittest.mock, and assigning to a method (mypy's ``method-assign``). Environment variables
#: (``monkeypatch.setenv``) are the process's, not the product's.
_PATCHING = re.compile(
    r"monkeypatch\.(setattr|setitem|delattr|delitem)\b|\bmock\.patch|unittest\.mock|"
    r"from unittest import mock|method-assign"
)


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


def test_the_type_checker_is_clean() -> None:
    out = _run(str(BIN / "mypy"))  # files, plugins and options: [tool.mypy]
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr


def test_few_type_ignores_are_left() -> None:
    found: list[tuple[str, str]] = []
    for package in PRODUCT_PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
                for _ in _TYPE_IGNORE.finditer(line):
                    found.append((f"{path.relative_to(ROOT)}:{number}", line.strip()))
    listing = "\n".join(f"{where}: {line}" for where, line in found)
    assert len(found) <= MAX_TYPE_IGNORES, (
        f"{len(found)} type: ignore comments, at most {MAX_TYPE_IGNORES}:\n{listing}"
    )
    unexplained = [(where, line) for where, line in found if not _REASONED_IGNORE.search(line)]
    assert not unexplained, "type: ignore without [codes]  # reason:\n" + "\n".join(
        f"{where}: {line}" for where, line in unexplained
    )


def test_no_test_or_benchmark_patches_a_product_object() -> None:
    this = Path(__file__).resolve()
    found = [
        f"{path.relative_to(ROOT)}:{number}: {line.strip()}"
        for path in sorted((ROOT / "tests").rglob("*.py"))
        if path.resolve() != this
        for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1)
        if _PATCHING.search(line)
    ]
    assert not found, "patching a product object (use a public seam):\n" + "\n".join(found)


def test_no_product_file_is_over_about_500_lines() -> None:
    long = [
        f"{path.relative_to(ROOT)}: {n} lines"
        for package in PRODUCT_PACKAGES
        for path in sorted((ROOT / package).rglob("*.py"))
        if (n := len(path.read_text(encoding="utf-8").splitlines())) > MAX_PRODUCT_FILE_LINES
    ]
    assert not long, f"split these (at most {MAX_PRODUCT_FILE_LINES} lines):\n" + "\n".join(long)


#: Packages that cost about a second or more to import and that a process's start does not
#: need: each is imported by the one function that uses it.
HEAVY_AT_START = ("scipy.signal", "control", "matplotlib")


@pytest.mark.parametrize(
    "module",
    [
        "orchestrator.cli",
        "orchestrator.run",
        "sides.slave.site",
        "sides.master.site",
        "sides.network.site",
    ],
)
def test_a_process_starts_without_the_heavy_packages(module: str) -> None:
    """Every `telewalk` command and every site process imports one of these first."""
    code = (
        f"import sys, {module}; print(' '.join(m for m in {HEAVY_AT_START!r} if m in sys.modules))"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == [], f"{module} imports {done.stdout.strip()} at start"
