"""``scenarios/walk-together.yaml`` end to end: the operator leads the walking robot
2 m forward and back through every process (master site, network, robot site, orchestrator)
over the paper's link. A 100 s run of every process: slow (``--full``)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from orchestrator.compare import compare_recordings

from .conftest import ROOT, SHARED_CHECKS, telewalk

WALK_TOGETHER = ROOT / "scenarios" / "walk-together.yaml"
#: The run's bounds: at least this many steps, this far each way, this close hand tracking.
MIN_STEPS = 10
MIN_TRAVEL_EACH_WAY_M = 1.5
MAX_EE_TRACKING_RMS_M = 0.05
#: A 95 s scenario at a realtime factor of about 0.6 on 2 cores; room for a loaded machine.
RUN_TIMEOUT_S = 900.0
#: What one test may take: its runs (the first made in the setup of whichever test comes
#: first) and comparing two recordings of ~70 000 messages, s (pytest's default 300 s is less
#: than two runs).
COMPARE_TIMEOUT_S = 300.0


def _run(out: Path, *extra: str, scenario: Path = WALK_TOGETHER) -> dict:
    done = telewalk(
        "run", str(scenario), "--out", str(out), "--no-progress", *extra, timeout=RUN_TIMEOUT_S
    )
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads((out / "metrics.json").read_text())


def _check_bounds(metrics: dict) -> None:
    assert metrics["fell"] is False
    assert metrics["steps_taken"] >= MIN_STEPS
    assert metrics["waist_travel_out_m"] >= MIN_TRAVEL_EACH_WAY_M
    assert metrics["waist_travel_back_m"] >= MIN_TRAVEL_EACH_WAY_M
    assert metrics["ee_tracking_rms_m"] <= MAX_EE_TRACKING_RMS_M


@pytest.fixture(scope="module")
def first_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict]:
    out = tmp_path_factory.mktemp("walk-together") / "a"
    return out, _run(out)


@pytest.mark.slow
@pytest.mark.timeout(RUN_TIMEOUT_S)
def test_the_operator_leads_the_robot_2_m_forward_and_back(
    first_run: tuple[Path, dict],
) -> None:
    out, metrics = first_run
    _check_bounds(metrics)
    assert metrics["pg_solve_ms_p99"] > 0.0
    if (SHARED_CHECKS / "check_run.py").is_file():
        check = subprocess.run(
            [sys.executable, str(SHARED_CHECKS / "check_run.py"), str(out), "fell", "==", "false"],
            capture_output=True,
            text=True,
            check=False,
        )
        assert check.returncode == 0, check.stdout + check.stderr


@pytest.mark.slow
@pytest.mark.timeout(2 * RUN_TIMEOUT_S + COMPARE_TIMEOUT_S)
def test_the_walk_together_repeats_exactly_for_one_seed(
    first_run: tuple[Path, dict], tmp_path: Path
) -> None:
    out, _ = first_run
    _run(tmp_path / "b")
    assert compare_recordings(out / "run.mcap", tmp_path / "b" / "run.mcap") == []


@pytest.mark.slow
@pytest.mark.timeout(RUN_TIMEOUT_S + COMPARE_TIMEOUT_S)
def test_lookahead_gives_the_recording_of_plain_lockstep(
    first_run: tuple[Path, dict], tmp_path: Path
) -> None:
    out, _ = first_run
    text = WALK_TOGETHER.read_text().replace("step_ms: 20\n", "step_ms: 20\nlookahead: false\n")
    assert "lookahead: false" in text
    plain = tmp_path / "plain.yaml"
    plain.write_text(text)
    _run(tmp_path / "plain", scenario=plain)
    assert compare_recordings(out / "run.mcap", tmp_path / "plain" / "run.mcap") == []


@pytest.mark.slow
@pytest.mark.timeout(RUN_TIMEOUT_S)
@pytest.mark.parametrize("seed", [2, 3, 4, 5])
def test_the_bounds_hold_for_other_seeds(seed: int, tmp_path: Path) -> None:
    """Seed 1 is the fast test's; a result that holds for one seed only is tuned to it."""
    _check_bounds(_run(tmp_path / f"seed{seed}", "--seed", str(seed)))
