"""Realtime mode's deadlines: a site slowed on purpose is counted, reported and, when hard
real time is asked, fails the run naming that site.

The site is slowed from outside, as a busy machine would: its process is stopped
(SIGSTOP) for a while and continued, so its ticks start late and it runs them back to back
to catch up. Nothing inside the product is replaced.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import threading
import time
from pathlib import Path

import pytest

from .conftest import ROOT, telewalk_command, write_scenario

#: How long the slowed site is stopped, s, and when (wall time after the realtime start).
STALL_S = 0.4
STALL_AFTER_S = 1.0
#: The orchestrator's log line that names a local site's process.
STARTED = re.compile(r"started (\w+) site \(pid (\d+)\)")


def run_with_stalled_site(scenario: Path, out: Path, role: str) -> tuple[int, str]:
    """Run ``scenario`` in realtime mode, stopping ``role``'s process for ``STALL_S`` once it
    runs; returns the exit code and the orchestrator's log."""
    cmd = telewalk_command("run", str(scenario), "--out", str(out), "--mode", "realtime")
    proc = subprocess.Popen([*cmd, "--no-progress"], cwd=ROOT, stderr=subprocess.PIPE, text=True)
    assert proc.stderr is not None
    lines: list[str] = []
    pids: dict[str, int] = {}
    stalled = threading.Event()

    def stall(pid: int) -> None:
        time.sleep(STALL_AFTER_S)
        os.kill(pid, signal.SIGSTOP)
        time.sleep(STALL_S)
        os.kill(pid, signal.SIGCONT)
        stalled.set()

    for line in proc.stderr:
        lines.append(line)
        if match := STARTED.search(line):
            pids[match.group(1)] = int(match.group(2))
        if "all sites are up" in line:
            threading.Thread(target=stall, args=(pids[role],), daemon=True).start()
    code = proc.wait(timeout=120)
    assert stalled.wait(timeout=5), "the site was never stalled"
    return code, "".join(lines)


@pytest.fixture
def scenario(tmp_path: Path) -> Path:
    return write_scenario(tmp_path, duration_s=4, events=[])


def test_a_stalled_site_misses_deadlines_and_the_report_counts_them(
    scenario: Path, tmp_path: Path
) -> None:
    code, log = run_with_stalled_site(scenario, tmp_path / "rt", "master")
    assert code == 0, log[-3000:]
    metrics = json.loads((tmp_path / "rt" / "metrics.json").read_text())
    # a 20 ms tick stopped for 0.4 s: about 20 ticks start more than a tick late
    assert metrics["deadlines_missed_master"] >= 10
    assert metrics["deadlines_missed"] >= metrics["deadlines_missed_master"]
    assert metrics["late_ms_max"] >= 0.5 * STALL_S * 1e3
    assert metrics["late_ms_p999"] is not None
    assert metrics["delivery_late_ms_max"] is not None
    # the site caught up: it simulated the whole scenario, which is what completes the run
    assert metrics["outcome"] == "completed"
    assert metrics["sim_time_s"] == pytest.approx(4.0)
    assert "behind the wall clock" in (tmp_path / "rt" / "logs" / "master.log").read_text()


def test_hard_real_time_fails_the_run_naming_the_site(tmp_path: Path) -> None:
    scenario = write_scenario(
        tmp_path, duration_s=4, events=[], realtime={"hard": True, "max_late_ms": 100.0}
    )
    code, log = run_with_stalled_site(scenario, tmp_path / "rt", "slave")
    assert code == 1, log[-3000:]
    metrics = json.loads((tmp_path / "rt" / "metrics.json").read_text())
    assert metrics["outcome"] == "failed"
    assert "the slave site fell" in metrics["failure"]
    assert "max_late_ms = 100" in metrics["failure"]


def test_lockstep_reports_no_deadlines(tmp_path: Path) -> None:
    scenario = write_scenario(tmp_path, duration_s=0.5, events=[])
    result = subprocess.run(
        [*telewalk_command("run", str(scenario), "--out", str(tmp_path / "ls")), "--no-progress"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert result.returncode == 0, result.stderr[-3000:]
    metrics = json.loads((tmp_path / "ls" / "metrics.json").read_text())
    for key in ("deadlines_missed", "deadlines_missed_master", "late_ms_max", "late_ms_p999"):
        assert metrics[key] is None, key
