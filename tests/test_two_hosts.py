"""A run over two hosts: the slave site in one network namespace, the rest in another.

The two "machines" are network namespaces joined by a veth pair (made here,
torn down after), so the sites reach each other only through real interface
addresses: this checks the endpoints, the gossip between peers and the
attach path of a run spread over several machines. Skipped where the test
cannot create namespaces (not root, no iproute2).
"""

from __future__ import annotations

import shutil
import subprocess
import uuid
from collections.abc import Iterator
from pathlib import Path

import pytest

from orchestrator.compare import compare_recordings

from .conftest import ROOT, site_command, telewalk, telewalk_command, write_scenario

SUBNET = "10.231.77"
PORT = 7447


def _ip(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(["ip", *args], capture_output=True, text=True, check=False)


@pytest.fixture
def two_hosts() -> Iterator[tuple[str, str]]:
    if shutil.which("ip") is None:
        pytest.skip("iproute2 is not installed")
    tag = uuid.uuid4().hex[:6]
    a, b = f"tw_a_{tag}", f"tw_b_{tag}"
    if _ip("netns", "add", a).returncode != 0:
        pytest.skip("cannot create network namespaces here")
    try:
        assert _ip("netns", "add", b).returncode == 0
        veth_a, veth_b = f"twa{tag}", f"twb{tag}"
        steps = [
            ("link", "add", veth_a, "type", "veth", "peer", "name", veth_b),
            ("link", "set", veth_a, "netns", a),
            ("link", "set", veth_b, "netns", b),
            ("-n", a, "addr", "add", f"{SUBNET}.1/24", "dev", veth_a),
            ("-n", b, "addr", "add", f"{SUBNET}.2/24", "dev", veth_b),
            ("-n", a, "link", "set", veth_a, "up"),
            ("-n", b, "link", "set", veth_b, "up"),
            ("-n", a, "link", "set", "lo", "up"),
            ("-n", b, "link", "set", "lo", "up"),
        ]
        for step in steps:
            result = _ip(*step)
            assert result.returncode == 0, f"ip {' '.join(step)}: {result.stderr}"
        yield a, b
    finally:
        _ip("netns", "del", a)
        _ip("netns", "del", b)


def _in(ns: str, *cmd: str) -> list[str]:
    return ["ip", "netns", "exec", ns, *cmd]


def test_run_over_two_hosts_records_what_a_local_run_records(
    two_hosts: tuple[str, str], tmp_path: Path
) -> None:
    host_a, host_b = two_hosts
    scenario = write_scenario(tmp_path, duration_s=3, events=[])
    local = telewalk("run", str(scenario), "--out", str(tmp_path / "local"), "--no-progress")
    assert local.returncode == 0, local.stderr[-3000:]

    run_id = "two-hosts"
    slave = subprocess.Popen(
        _in(
            host_b,
            *site_command(
                "slave",
                run_id,
                connect=f"tcp/{SUBNET}.1:{PORT}",
                listen=f"tcp/{SUBNET}.2:{PORT}",
            ),
        ),
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        remote = subprocess.run(
            _in(
                host_a,
                *telewalk_command(
                    "run",
                    str(scenario),
                    "--out",
                    str(tmp_path / "remote"),
                    "--no-progress",
                    "--run-id",
                    run_id,
                    "--attach",
                    "slave",
                    "--listen",
                    f"tcp/{SUBNET}.1:{PORT}",
                ),
            ),
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=180,
            check=False,
        )
        assert remote.returncode == 0, remote.stderr[-3000:]
        slave_out, _ = slave.communicate(timeout=30)
        assert slave.returncode == 0, slave_out[-3000:]
    finally:
        if slave.poll() is None:
            slave.kill()
    assert (
        compare_recordings(tmp_path / "local" / "run.mcap", tmp_path / "remote" / "run.mcap") == []
    )
