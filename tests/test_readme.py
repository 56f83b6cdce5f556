"""The README opens with the two set-up commands, and .ci/run runs the second one."""

from __future__ import annotations

import re

from .conftest import ROOT


def _readme_commands() -> list[str]:
    text = (ROOT / "README.md").read_text()
    return re.findall(r"```bash\n(.+?)\n```", text, flags=re.S)[:2]


def test_readme_opens_with_the_main_job_and_the_tests() -> None:
    text = (ROOT / "README.md").read_text()
    assert text.startswith("# telewalk\n\n```bash\n")
    main_job, tests = _readme_commands()
    assert "telewalk run scenarios/" in main_job and "pip install" in main_job
    assert "pytest" in tests and "pip install" in tests
    scenario = re.search(r"telewalk run (\S+)", main_job).group(1)  # type: ignore[union-attr]
    assert (ROOT / scenario).is_file()


def test_ci_runs_the_readme_test_command() -> None:
    _, tests = _readme_commands()
    ci = (ROOT / ".ci" / "run").read_text()
    assert tests + ' "$@"' in ci
