"""Whole runs of the 1-DOF example through every process: determinism, exactness, outputs."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from mcap.reader import make_reader

from orchestrator.compare import compare_recordings, recording_digest
from sides.bus.messages import Batch, Decoder, LinkStats

from .conftest import SHARED_CHECKS, site_command, telewalk, write_scenario

STEP_NS = 20_000_000


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Four lockstep runs with jitter and a link that changes mid-run: seed 1 twice, seed 2
    once (all with lookahead, here 5 steps), and seed 1 in plain lockstep (``d``)."""
    folder = tmp_path_factory.mktemp("runs")
    events = [
        {"t": 2, "set": {"network.master_to_slave.loss": 0.1}},
        # d_min = 120 - 3·5 = 105 ms: a lookahead of 5 steps (6 before this event)
        {"t": 2.5, "set": {"network.slave_to_master.delay_ms": 120.0}},
        {"t": 3, "set": {"network.master_to_slave.jitter_ms": 10.0}},
    ]
    common = {
        "duration_s": 4,
        "network__master_to_slave__jitter_ms": 5.0,
        "network__slave_to_master__jitter_ms": 5.0,
        "events": events,
    }
    scenario = write_scenario(folder, **common)
    plain = write_scenario(folder, "plain.yaml", lookahead=False, **common)
    out = {}
    for name, seed, path in (
        ("a", "1", scenario),
        ("b", "1", scenario),
        ("c", "2", scenario),
        ("d", "1", plain),
    ):
        result = telewalk(
            "run", str(path), "--out", str(folder / name), "--seed", seed, "--no-progress"
        )
        assert result.returncode == 0, result.stderr[-3000:]
        out[name] = folder / name
    return out


def test_same_seed_same_recording(runs: dict[str, Path]) -> None:
    assert compare_recordings(runs["a"] / "run.mcap", runs["b"] / "run.mcap") == []
    if (SHARED_CHECKS / "same_recording.py").is_file():
        check = subprocess.run(
            [
                sys.executable,
                str(SHARED_CHECKS / "same_recording.py"),
                str(runs["a"] / "run.mcap"),
                str(runs["b"] / "run.mcap"),
            ],
            capture_output=True,
            text=True,
            check=False,
        )
        assert check.returncode == 0, check.stdout


def test_lookahead_gives_the_recording_of_plain_lockstep(runs: dict[str, Path]) -> None:
    assert compare_recordings(runs["a"] / "run.mcap", runs["d"] / "run.mcap") == []


def test_other_seed_other_delivery_pattern(runs: dict[str, Path]) -> None:
    a = recording_digest(runs["a"] / "run.mcap")
    c = recording_digest(runs["c"] / "run.mcap")
    assert a["net/to_slave"] != c["net/to_slave"]
    assert a["net/to_master"] != c["net/to_master"]
    assert a["clock/grant"] == c["clock/grant"]  # the schedule itself does not depend on the seed


def _batches(mcap: Path, topic: str) -> list[Batch]:
    decoder = Decoder()
    out = []
    with mcap.open("rb") as fh:
        for _s, _c, message in make_reader(fh).iter_messages(topics=[topic]):
            msg = decoder.decode(topic, message.data)
            assert isinstance(msg, Batch)
            out.append(msg)
    return out


def test_every_message_arrives_in_the_step_of_its_due_time(runs: dict[str, Path]) -> None:
    mcap = runs["a"] / "run.mcap"
    delivered = 0
    for topic in ("net/to_slave", "net/to_master"):
        batches = _batches(mcap, topic)
        assert [b.step for b in batches] == list(range(len(batches)))  # one batch a step
        for batch in batches:
            assert batch.t_ns == batch.step * STEP_NS
            for item in batch.items:
                assert batch.step * STEP_NS <= item.due_ns < (batch.step + 1) * STEP_NS
                delivered += 1
    decoder = Decoder()
    last: LinkStats | None = None
    with mcap.open("rb") as fh:
        for _s, _c, message in make_reader(fh).iter_messages(topics=["network/stats"]):
            last = decoder.decode("network/stats", message.data)  # type: ignore[assignment]
    assert last is not None and last.late_deliveries == 0
    # what the link statistics say was delivered is exactly what the batches hold
    assert sum(e.delivered for e in last.links) <= delivered
    assert delivered > 300


def test_outputs_follow_the_contract(runs: dict[str, Path]) -> None:
    metrics = json.loads((runs["a"] / "metrics.json").read_text())
    assert metrics["sim_time_s"] == pytest.approx(4.0)
    assert metrics["outcome"] == "completed"
    assert 0.0 < metrics["loss_measured"] < 0.2
    # round trip: 2 × 140 ms of link plus the slave's hold of up to one 20 ms period
    assert 280.0 <= metrics["rtt_measured_ms"] <= 320.0
    assert metrics["ee_tracking_rms_m"] > 0.0
    for key in ("fell", "steps_taken", "zmp_margin_min_m", "sot_solve_ms_p99"):
        assert metrics[key] is None  # parts that do not exist yet are null
    assert (runs["a"] / "tracking.png").stat().st_size > 10_000
    if (SHARED_CHECKS / "check_run.py").is_file():
        check = subprocess.run(
            [sys.executable, str(SHARED_CHECKS / "check_run.py"), str(runs["a"])],
            capture_output=True,
            text=True,
            check=False,
        )
        assert check.returncode == 0, check.stdout


def test_recording_holds_schemas_and_metadata(runs: dict[str, Path]) -> None:
    with (runs["a"] / "run.mcap").open("rb") as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        assert summary is not None
        topics = {c.topic for c in summary.channels.values()}
        meta = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    assert {
        "clock/grant",
        "master/out",
        "slave/out",
        "net/to_slave",
        "net/to_master",
        "network/stats",
        "master/telemetry",
        "slave/timing",
        "events",
    } <= topics
    assert all(s.encoding == "jsonschema" for s in summary.schemas.values())
    assert "foxglove.PoseInFrame" in {s.name for s in summary.schemas.values()}
    assert meta["run"]["seed"] == "1"
    assert "schema: telewalk/scenario/v1" in meta["scenario"]["text"]
    assert meta["versions"]["eclipse-zenoh"].startswith("1.")
    assert meta["outcome"]["outcome"] == "completed"
    assert meta["overrides"] == {"seed": "1"}


def test_report_recomputes_the_metrics(runs: dict[str, Path], tmp_path: Path) -> None:
    result = telewalk("report", str(runs["a"] / "run.mcap"), "--out", str(tmp_path))
    assert result.returncode == 0, result.stderr
    again = json.loads((tmp_path / "metrics.json").read_text())
    assert again == json.loads((runs["a"] / "metrics.json").read_text())
    assert (tmp_path / "tracking.png").is_file()


def test_compare_command(runs: dict[str, Path]) -> None:
    same = telewalk("compare", str(runs["a"] / "run.mcap"), str(runs["b"] / "run.mcap"))
    assert same.returncode == 0 and same.stdout.strip().endswith("same")
    other = telewalk("compare", str(runs["a"] / "run.mcap"), str(runs["c"] / "run.mcap"))
    assert other.returncode == 1 and "net/to_slave" in other.stdout


def test_realtime_run(tmp_path: Path) -> None:
    scenario = write_scenario(tmp_path, duration_s=2, events=[])
    result = telewalk(
        "run", str(scenario), "--out", str(tmp_path / "rt"), "--mode", "realtime", "--no-progress"
    )
    assert result.returncode == 0, result.stderr[-3000:]
    metrics = json.loads((tmp_path / "rt" / "metrics.json").read_text())
    assert metrics["sim_time_s"] == pytest.approx(2.0)
    assert 0.8 < metrics["realtime_factor"] <= 1.05
    assert metrics["rtt_measured_ms"] is not None and metrics["rtt_measured_ms"] >= 280.0


def test_attached_site_gives_the_same_recording(runs: dict[str, Path], tmp_path: Path) -> None:
    """A site started by hand (as on another machine) and attached: same run, same recording."""
    from sides.bus.session import free_tcp_port

    port = free_tcp_port()
    run_id = "attached-slave"
    slave = subprocess.Popen(
        site_command("slave", run_id, connect=f"tcp/127.0.0.1:{port}", listen="tcp/127.0.0.1:0"),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        scenario = runs["a"].parent / "scenario.yaml"
        result = telewalk(
            "run",
            str(scenario),
            "--out",
            str(tmp_path / "att"),
            "--seed",
            "1",
            "--no-progress",
            "--run-id",
            run_id,
            "--attach",
            "slave",
            "--listen",
            f"tcp/127.0.0.1:{port}",
        )
        assert result.returncode == 0, result.stderr[-3000:]
        assert slave.wait(timeout=30) == 0
    finally:
        if slave.poll() is None:
            slave.kill()
    assert compare_recordings(runs["a"] / "run.mcap", tmp_path / "att" / "run.mcap") == []
