"""``telewalk paper`` (orchestrator/paper.py): the paper's two experiments and their figures."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from orchestrator.paper import PAPER_SCENARIOS, reproduce
from tests.conftest import ROOT, telewalk


def test_a_missing_scenario_folder_exits_2_naming_the_file(tmp_path: Path) -> None:
    done = telewalk("paper", "--scenarios", str(tmp_path / "nowhere"), "--no-progress")
    assert done.returncode == 2
    assert "fig6-operator-leads.yaml" in done.stderr
    assert "Traceback" not in done.stderr


@pytest.mark.slow
def test_both_experiments_run_and_give_the_figures_and_the_table(tmp_path: Path) -> None:
    """The two scenarios shortened to 3 s (no cameras): both complete and the figures'
    folder holds each tracking plot, the table of both runs and the overlay."""
    scenarios = tmp_path / "scenarios"
    scenarios.mkdir()
    for name in PAPER_SCENARIOS:
        doc = yaml.safe_load((ROOT / "scenarios" / f"{name}.yaml").read_text())
        doc["duration_s"] = 3
        doc["slave"]["cameras"] = {"rate_hz": 0}
        (scenarios / f"{name}.yaml").write_text(yaml.safe_dump(doc, sort_keys=False))
    figures = tmp_path / "figures"
    assert reproduce(scenarios, tmp_path / "runs", figures, progress=False) == 0
    for name in PAPER_SCENARIOS:
        assert (figures / f"{name}.png").stat().st_size > 0
    text = (figures / "table.md").read_text()
    assert all(name in text for name in PAPER_SCENARIOS)
    assert (figures / "overlay.png").stat().st_size > 0
