"""``telewalk paper``: the paper's two experiments (Sec. V-B, Fig. 6 and 7) run again, and the
figures and the table the README shows made from them.

It runs ``scenarios/fig6-operator-leads.yaml`` and ``scenarios/fig7-collaborator-leads.yaml``
(lockstep, every process local, as ``telewalk run`` does), then writes into the figures'
folder each run's ``tracking.png`` as ``<scenario>.png``, the table of both runs' measures
(``table.md``, :mod:`orchestrator.table`) and their overlay plot (``overlay.png``).
"""

from __future__ import annotations

import shutil
import uuid
from collections.abc import Sequence
from pathlib import Path

from orchestrator.options import EXIT_BAD_INPUT, EXIT_OK, RunOptions
from orchestrator.run import run_scenario
from orchestrator.table import table
from sides.registry import validation_context
from sides.scenario import ScenarioError, load_scenario_text

PAPER_SCENARIOS: tuple[str, ...] = ("fig6-operator-leads", "fig7-collaborator-leads")
"""The scenarios of the paper's Fig. 6 and Fig. 7, in ``scenarios/``."""


def reproduce(
    scenarios_dir: Path,
    runs_dir: Path,
    figures_dir: Path,
    names: Sequence[str] = PAPER_SCENARIOS,
    progress: bool = True,
) -> int:
    """Run ``names`` from ``scenarios_dir`` into ``runs_dir/<name>`` and write the figures and
    the table into ``figures_dir``; returns the worst exit code (DESIGN.md §4), the figures
    written only when every run completed."""
    runs: list[Path] = []
    worst = EXIT_OK
    for name in names:
        path = scenarios_dir / f"{name}.yaml"
        try:
            scenario, text = load_scenario_text(path, context=validation_context())
        except ScenarioError as exc:
            raise ValueError(f"{path}: invalid\n{exc}") from None
        out = runs_dir / name
        opts = RunOptions(
            scenario=scenario,
            scenario_text=text,
            out_dir=out,
            run_id=f"{scenario.name}-{uuid.uuid4().hex[:8]}",
            progress=progress,
        )
        worst = max(worst, run_scenario(opts))
        runs.append(out)
    if worst != EXIT_OK:
        return worst
    figures_dir.mkdir(parents=True, exist_ok=True)
    for name, out in zip(names, runs, strict=True):
        shutil.copyfile(out / "tracking.png", figures_dir / f"{name}.png")
    table(runs, out=figures_dir / "table.md", plot=figures_dir / "overlay.png")
    return EXIT_OK


def main(scenarios_dir: Path, runs_dir: Path, figures_dir: Path, progress: bool) -> int:
    """The CLI's entry: :func:`reproduce`, a bad scenario file exiting 2 with its message."""
    try:
        return reproduce(scenarios_dir, runs_dir, figures_dir, progress=progress)
    except (ValueError, FileNotFoundError) as exc:
        import sys

        print(str(exc), file=sys.stderr)
        return EXIT_BAD_INPUT
