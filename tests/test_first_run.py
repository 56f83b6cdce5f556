"""A first run on an empty build cache: the sites build their generated code (FMUs, the
stack's solver) while the orchestrator waits for them, however long the compiler takes,
and a site that dies while building is reported within seconds."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from fmus import cbuild

from .conftest import ROOT, telewalk_command

STANDING = ROOT / "scenarios" / "examples" / "mhi-hrp2-standing.yaml"
#: How soon a site that died while building must be reported, s (a loaded machine's margin).
REPORTED_WITHIN_S = 5.0
#: Busy processes that load both cores during the first run.
LOAD_PROCESSES = 2


def short_standing(folder: Path, duration_s: float) -> Path:
    text = STANDING.read_text()
    lines = [
        f"duration_s: {duration_s}" if line.startswith("duration_s:") else line
        for line in text.splitlines()
    ]
    path = folder / "standing.yaml"
    path.write_text("\n".join(lines) + "\n")
    return path


def cold_env(folder: Path) -> dict[str, str]:
    return {**os.environ, cbuild.BUILD_DIR_ENV: str(folder / "build-cache")}


def test_a_site_that_dies_while_building_is_reported_within_seconds(tmp_path: Path) -> None:
    scenario = short_standing(tmp_path, 1.0)
    cmd = [*telewalk_command("run", str(scenario), "--out", str(tmp_path / "run")), "--no-progress"]
    proc = subprocess.Popen(
        cmd, cwd=ROOT, stderr=subprocess.PIPE, text=True, env=cold_env(tmp_path)
    )
    assert proc.stderr is not None
    pids: dict[str, int] = {}
    lines = []
    killed_at = None
    for line in proc.stderr:
        lines.append(line)
        if "started slave site (pid" in line:
            pids["slave"] = int(line.split("(pid ")[1].split(")")[0])
        if killed_at is None and "the slave site is building" in line:
            os.kill(pids["slave"], signal.SIGKILL)
            killed_at = time.monotonic()
    code = proc.wait(timeout=60)
    reported_after_s = time.monotonic() - killed_at if killed_at else float("inf")
    log = "".join(lines)
    assert killed_at is not None, log[-3000:]
    assert code == 1, log[-3000:]
    assert reported_after_s < REPORTED_WITHIN_S, reported_after_s
    assert "the slave site was killed by signal 9 while building" in log, log[-3000:]


#: The first run under load, s: its cold build took 293 s with two busy loops on this
#: machine's 2 cores (more than pytest's default 300 s with the test around it).
FIRST_RUN_TIMEOUT_S = 900.0


@pytest.mark.slow
@pytest.mark.timeout(FIRST_RUN_TIMEOUT_S)
def test_a_first_run_on_an_empty_cache_completes_on_a_loaded_machine(tmp_path: Path) -> None:
    """No build timeout: the robot site compiles its solver under load for as long as it
    takes (past the 60 s start timeout on a slow day), and the run completes."""
    scenario = short_standing(tmp_path, 1.0)
    load = [
        subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(LOAD_PROCESSES)
    ]
    try:
        result = subprocess.run(
            [
                *telewalk_command("run", str(scenario), "--out", str(tmp_path / "run")),
                "--no-progress",
                "--start-timeout-s",
                "10",  # shorter than any cold build: only the building tokens keep it waiting
            ],
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=FIRST_RUN_TIMEOUT_S,
            env=cold_env(tmp_path),
            check=False,
        )
    finally:
        for p in load:
            p.kill()
            p.wait()
    assert result.returncode == 0, result.stderr[-3000:]
    assert "building its generated code" in result.stderr
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert metrics["outcome"] == "completed"
    assert metrics["fell"] is False
