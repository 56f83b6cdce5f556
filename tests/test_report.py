"""The metrics of the robot's parts, from what the robot site records (DESIGN.md §4)."""

from __future__ import annotations

from pathlib import Path

import pytest

from orchestrator.recorder import Recorder
from orchestrator.report import compute_metrics, read_run
from sides.bus.messages import Telemetry, Timing

STEP_NS = 20_000_000


def _record(path: Path, telemetry: list[dict], timing: list[dict]) -> Path:
    rec = Recorder(path, {})
    for k, values in enumerate(telemetry):
        msg = Telemetry(t_ns=k * STEP_NS, seq=k, site="slave", values=values)
        rec.write("slave/telemetry", msg, msg.encode())
    for k, values in enumerate(timing):
        msg = Timing(t_ns=k * STEP_NS, seq=k, site="slave", values=values)
        rec.write("slave/timing", msg, msg.encode())
    rec.close()
    return path


def test_robot_metrics_from_its_telemetry_and_timing(tmp_path: Path) -> None:
    telemetry = [{"fell": 0.0, "zmp_margin_m": 0.05 - 0.001 * k} for k in range(30)]
    timing = [{"sot_solve_ms": 0.1 + (0.5 if k == 99 else 0.0)} for k in range(100)]
    m = compute_metrics(read_run(_record(tmp_path / "a.mcap", telemetry, timing)))
    assert m["fell"] is False
    assert m["zmp_margin_min_m"] == pytest.approx(0.05 - 0.029)
    assert 0.1 < m["sot_solve_ms_p99"] <= 0.6
    assert m["pg_solve_ms_p99"] is None  # no walking yet: null, not made up


def test_a_fall_is_reported(tmp_path: Path) -> None:
    telemetry = [{"fell": 0.0}, {"fell": 0.0}, {"fell": 1.0}]
    m = compute_metrics(read_run(_record(tmp_path / "b.mcap", telemetry, [])))
    assert m["fell"] is True
    assert m["zmp_margin_min_m"] is None and m["sot_solve_ms_p99"] is None


def test_without_a_robot_the_robot_keys_are_null(tmp_path: Path) -> None:
    m = compute_metrics(read_run(_record(tmp_path / "c.mcap", [], [])))
    for key in ("fell", "zmp_margin_min_m", "sot_solve_ms_p99", "pg_solve_ms_p99"):
        assert m[key] is None


def test_the_camera_frames_sent_and_received_are_reported_when_the_cameras_are_on() -> None:
    """Frames sent: the robot's camera messages recorded; received and rejected: the master's
    counters (cumulative, so their largest value); all null with the cameras off."""
    from orchestrator.report import RunData, compute_metrics

    off = compute_metrics(RunData())
    assert off["camera_frames_sent"] is None and off["camera_frames_received"] is None
    data = RunData()
    data.camera_frames_sent = 10
    data.timing["master"]["frames_received"] = [3.0, 9.0]
    data.timing["master"]["frames_rejected"] = [0.0, 1.0]
    metrics = compute_metrics(data)
    assert (metrics["camera_frames_sent"], metrics["camera_frames_received"]) == (10, 9)
    assert metrics["camera_frames_rejected"] == 1
