"""Faults: a site killed mid-run, bad scenario files, garbage published on every key."""

from __future__ import annotations

import json
import os
import random
import re
import signal
import subprocess
import threading
import time
import uuid
from pathlib import Path

import pytest
from mcap.reader import make_reader

from orchestrator.compare import compare_recordings
from sides.bus.messages import (
    IDENTITY,
    ArmReference,
    Batch,
    Delivery,
    Done,
    Event,
    EventBody,
    Grant,
    MasterOut,
    Pose,
    SlaveOut,
    Telemetry,
    Timing,
)
from sides.bus.session import BusConfig, free_tcp_port, open_session

from .conftest import ROOT, site_command, telewalk, telewalk_command, write_scenario

#: A lost site must be reported within this wall time, s.
REPORT_BOUND_S = 1.0


class Lines:
    """Collects a process's stderr lines with the monotonic time each arrived."""

    def __init__(self, stream: object) -> None:
        self.lines: list[tuple[float, str]] = []
        self._thread = threading.Thread(target=self._read, args=(stream,), daemon=True)
        self._thread.start()

    def _read(self, stream: object) -> None:
        for line in stream:  # type: ignore[attr-defined]
            self.lines.append((time.monotonic(), line))

    def wait_for(self, pattern: str, timeout_s: float) -> tuple[float, str]:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            for t, line in list(self.lines):
                if re.search(pattern, line):
                    return t, line
            time.sleep(0.01)
        text = "".join(line for _, line in self.lines)
        raise AssertionError(f"no line matching {pattern!r} within {timeout_s} s:\n{text[-3000:]}")


@pytest.mark.parametrize("victim", ["slave", "network"])
def test_killed_site_is_reported_and_run_fails(tmp_path: Path, victim: str) -> None:
    """SIGKILL one site mid-run: reported within 1 s, exit 1 naming it, the MCAP still opens.

    The slave is attached (started here, as on another machine); the network is a
    local child of the orchestrator (its pid is in the orchestrator's log).
    """
    port = free_tcp_port()
    run_id = f"kill-{victim}-{uuid.uuid4().hex[:8]}"
    scenario = write_scenario(tmp_path, duration_s=120, events=[])
    out = tmp_path / "out"
    attached = None
    args = [
        "run",
        str(scenario),
        "--out",
        str(out),
        "--run-id",
        run_id,
        "--no-progress",
        "--listen",
        f"tcp/127.0.0.1:{port}",
    ]
    if victim == "slave":
        attached = subprocess.Popen(
            site_command(
                "slave", run_id, connect=f"tcp/127.0.0.1:{port}", listen="tcp/127.0.0.1:0"
            ),
            cwd=ROOT,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        args += ["--attach", "slave"]
    orch = subprocess.Popen(telewalk_command(*args), cwd=ROOT, stderr=subprocess.PIPE, text=True)
    lines = Lines(orch.stderr)
    try:
        lines.wait_for("all sites are up", timeout_s=60)
        time.sleep(1.5)  # mid-run
        if attached is not None:
            pid = attached.pid
        else:
            _, line = lines.wait_for(rf"started {victim} site \(pid (\d+)\)", timeout_s=1)
            pid = int(re.search(r"pid (\d+)", line).group(1))  # type: ignore[union-attr]
        killed_at = time.monotonic()
        os.kill(pid, signal.SIGKILL)
        reported_at, line = lines.wait_for(rf"ERROR.*the {victim} site", timeout_s=10)
        assert orch.wait(timeout=60) == 1
    finally:
        for p in (orch, attached):
            if p is not None and p.poll() is None:
                p.kill()
    assert reported_at - killed_at < REPORT_BOUND_S, line
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["outcome"] == "failed" and victim in metrics["failure"]
    assert 0.5 < metrics["sim_time_s"] < 120
    with (out / "run.mcap").open("rb") as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        grants = sum(1 for _ in reader.iter_messages(topics=["clock/grant"]))
    # everything up to the fault: every granted step but the one in flight is recorded
    assert grants >= round(metrics["sim_time_s"] / 0.02)
    aborts = [json.loads(line) for line in _topic_data(out / "run.mcap", "events")]
    assert any(a["event"]["kind"] == "abort" and victim in a["event"]["reason"] for a in aborts)
    # the survivors were stopped in a safe state and exited
    for role in {"master", "slave", "network"} - {victim}:
        log = out / "logs" / f"{role}.log"
        if log.is_file():
            assert "safe state" in log.read_text()


def _topic_data(mcap: Path, topic: str) -> list[bytes]:
    with mcap.open("rb") as fh:
        return [m.data for _s, _c, m in make_reader(fh).iter_messages(topics=[topic])]


BAD_CASES = {
    "unknown field": ({"network__master_to_slave__dealy_ms": 140}, "dealy_ms"),
    "wrong type": ({"duration_s": "ten"}, "duration_s"),
    "negative delay": ({"network__slave_to_master__delay_ms": -5}, "slave_to_master.delay_ms"),
    "lockstep bound": ({"network__master_to_slave__delay_ms": 10}, "master_to_slave"),
    "event sets seed": ({"events": [{"t": 1, "set": {"seed": 3}}]}, "seed"),
}


@pytest.mark.parametrize("case", sorted(BAD_CASES))
def test_bad_scenario_exits_2_naming_the_field(tmp_path: Path, case: str) -> None:
    changes, field = BAD_CASES[case]
    scenario = write_scenario(tmp_path, **changes)
    out = tmp_path / "out"
    result = telewalk("run", str(scenario), "--out", str(out), "--no-progress")
    assert result.returncode == 2
    assert field in result.stderr
    assert not out.exists()  # nothing started, nothing written
    assert telewalk("validate", str(scenario)).returncode == 2


def test_missing_scenario_file_exits_2(tmp_path: Path) -> None:
    result = telewalk("run", str(tmp_path / "nope.yaml"), "--out", str(tmp_path / "out"))
    assert result.returncode == 2 and "nope.yaml" in result.stderr
    assert not (tmp_path / "out").exists()


# -- garbage on the bus -----------------------------------------------------------------------

GARBAGE_KEYS = (
    "config",
    "clock/grant",
    "clock/done/master",
    "clock/done/slave",
    "clock/done/network",
    "events",
    "master/out",
    "slave/out",
    "slave/camera/left",
    "net/to_slave",
    "net/to_master",
    "master/telemetry",
    "slave/telemetry",
    "network/stats",
    "master/timing",
    "alive/master",
    "no/such/key",
)


def _templates() -> list[bytes]:
    arm = ArmReference(wrench=(1.0, 2.0, 3.0, 0.1, 0.2, 0.3), gripper=0.5)
    pose = Pose(position=(0.1, 0.2, 0.3), orientation=IDENTITY)
    msgs = [
        Grant(t_ns=20_000_000, seq=1, step=1, h_ns=20_000_000),
        Done(t_ns=20_000_000, seq=1, site="master", step=1, counts={"master/out": 1}),
        Event(t_ns=0, seq=0, event=EventBody(kind="set", set={"network.rate_hz": 1.5})),
        MasterOut(t_ns=20_000_000, seq=1, right=arm, left=arm),
        SlaveOut(
            t_ns=20_000_000, seq=1, right=pose, left=pose, body=pose, master_seq=0, master_t_ns=0
        ),
        Batch(t_ns=0, seq=0, step=0, items=[Delivery(key="master/out", due_ns=1, payload="{}")]),
        Telemetry(t_ns=0, seq=0, site="master", values={"x": 1.5}),
        Timing(t_ns=0, seq=0, site="master", values={"step_ms": 1.5}),
    ]
    return [m.encode() for m in msgs]


def _garbage(rng: random.Random, templates: list[bytes]) -> bytes:
    kind = rng.randrange(3)
    if kind == 0:
        return rng.randbytes(rng.randrange(1, 200))
    template = rng.choice(templates)
    if kind == 1:
        return template[: rng.randrange(1, len(template) - 1)]  # truncated
    return re.sub(rb"-?\d+(\.\d+)?(e-?\d+)?", b"NaN", template)  # NaN-filled


def _inject(port: int, run_id: str, stop: threading.Event, sent: list[int]) -> None:
    """Publish garbage on every key once every site of the run is up, until ``stop``."""
    session = open_session(BusConfig(connect=[f"tcp/127.0.0.1:{port}"], listen=["tcp/127.0.0.1:0"]))
    up: set[str] = set()
    token_sub = session.liveliness().declare_subscriber(
        f"telewalk/{run_id}/alive/*", lambda s: up.add(str(s.key_expr)), history=True
    )
    rng = random.Random(7)
    templates = _templates()
    try:
        while len(up) < 4 and not stop.is_set():  # orchestrator and the three sites
            time.sleep(0.01)
        while not stop.is_set():
            for suffix in GARBAGE_KEYS:
                session.put(f"telewalk/{run_id}/{suffix}", _garbage(rng, templates))
                sent[0] += 1
            time.sleep(0.005)
    finally:
        token_sub.undeclare()
        session.close()


def test_garbage_on_every_key_is_dropped_and_the_recording_is_clean(tmp_path: Path) -> None:
    scenario = write_scenario(tmp_path, duration_s=12, events=[])
    clean = telewalk("run", str(scenario), "--out", str(tmp_path / "clean"), "--no-progress")
    assert clean.returncode == 0, clean.stderr[-3000:]

    port, run_id = free_tcp_port(), f"garbage-{uuid.uuid4().hex[:8]}"
    stop, sent = threading.Event(), [0]
    injector = threading.Thread(target=_inject, args=(port, run_id, stop, sent), daemon=True)
    injector.start()
    try:
        dirty = telewalk(
            "run",
            str(scenario),
            "--out",
            str(tmp_path / "dirty"),
            "--no-progress",
            "--run-id",
            run_id,
            "--listen",
            f"tcp/127.0.0.1:{port}",
        )
    finally:
        stop.set()
        injector.join(timeout=10)
    assert dirty.returncode == 0, dirty.stderr[-3000:]
    assert sent[0] > 500
    rejected = json.loads((tmp_path / "dirty" / "metrics.json").read_text())["rejected_messages"]
    # the orchestrator rejected garbage on the keys it records, and the sites on theirs
    for key in ("master/out", "slave/out", "net/to_slave", "clock/done/master", "no/such/key"):
        assert rejected.get(key, 0) > 0, rejected
    assert any(k.startswith("at slave:") for k in rejected), rejected
    assert any(k.startswith("at network:") for k in rejected), rejected
    assert (
        compare_recordings(tmp_path / "clean" / "run.mcap", tmp_path / "dirty" / "run.mcap") == []
    )


def test_sigterm_to_the_orchestrator_stops_everything_and_keeps_the_recording(
    tmp_path: Path,
) -> None:
    scenario = write_scenario(tmp_path, duration_s=120, events=[])
    out = tmp_path / "out"
    orch = subprocess.Popen(
        telewalk_command("run", str(scenario), "--out", str(out), "--no-progress"),
        cwd=ROOT,
        stderr=subprocess.PIPE,
        text=True,
    )
    lines = Lines(orch.stderr)
    try:
        lines.wait_for("all sites are up", timeout_s=60)
        pids = [
            int(m.group(1))
            for _, line in lines.lines
            if (m := re.search(r"started \w+ site \(pid (\d+)\)", line))
        ]
        assert len(pids) == 3
        time.sleep(1.0)
        orch.send_signal(signal.SIGTERM)
        assert orch.wait(timeout=60) == 1
    finally:
        if orch.poll() is None:
            orch.kill()
    lines.wait_for("interrupted by SIGTERM", timeout_s=1)
    for pid in pids:  # every site exited (safely: they got the abort event)
        with pytest.raises(ProcessLookupError):
            os.kill(pid, 0)
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["outcome"] == "failed" and "SIGTERM" in metrics["failure"]
    with (out / "run.mcap").open("rb") as fh:
        summary = make_reader(fh).get_summary()
    assert summary is not None and summary.statistics.message_count > 100
    for role in ("master", "slave", "network"):
        assert "safe state" in (out / "logs" / f"{role}.log").read_text()


@pytest.mark.parametrize(
    ("flags", "words"),
    [
        (["--listen", "garbage"], "garbage"),
        (["--bus-config", "/no/such/zenoh.json5"], "/no/such/zenoh.json5"),
    ],
)
def test_bad_bus_settings_exit_2_naming_them(tmp_path: Path, flags: list[str], words: str) -> None:
    scenario = write_scenario(tmp_path)
    out = tmp_path / "out"
    result = telewalk("run", str(scenario), "--out", str(out), "--no-progress", *flags)
    assert result.returncode == 2 and words in result.stderr
    assert not out.exists()
    site = telewalk("site", "slave", "--run-id", "x", *flags)
    assert site.returncode == 2 and words in site.stderr


def test_report_and_compare_refuse_a_file_that_is_not_a_recording(tmp_path: Path) -> None:
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not an mcap file at all")
    report = telewalk("report", str(junk))
    assert report.returncode == 2 and "junk.mcap" in report.stderr
    compare = telewalk("compare", str(junk), str(junk))
    assert compare.returncode == 2 and "junk.mcap" in compare.stderr


def test_an_attached_site_that_never_comes_fails_the_run_naming_it(tmp_path: Path) -> None:
    scenario = write_scenario(tmp_path, duration_s=2, events=[])
    out = tmp_path / "out"
    began = time.monotonic()
    result = telewalk(
        "run",
        str(scenario),
        "--out",
        str(out),
        "--no-progress",
        "--attach",
        "slave",
        "--start-timeout-s",
        "3",
    )
    assert result.returncode == 1
    assert "slave" in result.stderr and "did not come up" in result.stderr
    assert time.monotonic() - began < 30
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["outcome"] == "failed" and "slave" in metrics["failure"]


def test_a_site_without_its_orchestrator_gives_up_naming_the_run(tmp_path: Path) -> None:
    result = telewalk(
        "site",
        "master",
        "--run-id",
        "nobody-here",
        "--config-timeout-s",
        "1",
        "--connect",
        "tcp/127.0.0.1:9",
        "--listen",
        "tcp/127.0.0.1:0",
    )
    assert result.returncode == 1
    assert "nobody-here" in result.stderr
