"""Benchmark of the co-simulation backbone; prints a table.

    .venv/bin/python tests/benchmarks/bench_backbone.py [--duration-s 20] [--pings 2000]

1. **Lockstep overhead per communication step**: the 1-DOF example over the
   real network site; per step, the orchestrator's wall time from grant to
   complete step minus the sites' own compute (the slower of master and slave,
   plus the network's step), i.e. what orchestrator + bus + network add; and
   each process's main-thread CPU per step (where the time goes on 2 cores).
2. **Message latency on loopback**: a MasterOut-sized message bounced
   between two processes with the control-traffic settings (real-time
   priority, express); one-way = round trip / 2.
   Next to it, the floor: the same messages over the same bus between four
   bare processes (``bare_lockstep.py``: no runtime, no link model, no
   recording), i.e. what Python and Zenoh alone cost per step here.
3. **Realtime pacing jitter**: the example in realtime mode; how late each
   site's step started against its schedule, next to a bare sleep loop on the
   same machine (what the operating system alone gives).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

import numpy as np
import zenoh
from mcap.reader import make_reader
from rich.console import Console
from rich.table import Table

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from sides.bus.messages import IDENTITY, ArmReference, MasterOut  # noqa: E402
from sides.bus.session import BusConfig, free_tcp_port, open_session  # noqa: E402
from tests.benchmarks.bare_lockstep import run_orchestrator as bare_lockstep  # noqa: E402
from tests.conftest import write_scenario  # noqa: E402

ECHO = """
import sys, zenoh
from sides.bus.session import BusConfig, open_session
s = open_session(BusConfig(connect=[sys.argv[1]], listen=["tcp/127.0.0.1:0"]))
pub = s.declare_publisher("bench/pong", priority=zenoh.Priority.REAL_TIME, express=True,
                          congestion_control=zenoh.CongestionControl.BLOCK)
sub = s.declare_subscriber("bench/ping")
print("ready", flush=True)
for sample in sub:  # never publish from inside a callback
    if sample.payload.to_bytes() == b"stop":
        break
    pub.put(sample.payload)
"""


def _timing(mcap: Path) -> dict[str, dict[str, list[float]]]:
    out: dict[str, dict[str, list[float]]] = defaultdict(lambda: defaultdict(list))
    with mcap.open("rb") as fh:
        for _s, channel, message in make_reader(fh).iter_messages(log_time_order=True):
            if channel.topic.endswith("/timing"):
                doc = json.loads(message.data)
                for k, v in doc["values"].items():
                    out[doc["site"]][k].append(v)
    return out


def _run(scenario: Path, out: Path, *extra: str) -> None:
    cmd = [
        sys.executable,
        "-m",
        "orchestrator.cli",
        "--log-level",
        "WARNING",
        "run",
        str(scenario),
        "--out",
        str(out),
        "--no-progress",
        *extra,
    ]
    subprocess.run(cmd, cwd=ROOT, check=True)


def lockstep_overhead(folder: Path, duration_s: float) -> dict[str, np.ndarray]:
    scenario = write_scenario(folder, "lockstep.yaml", duration_s=duration_s, events=[])
    _run(scenario, folder / "lockstep")
    t = _timing(folder / "lockstep" / "run.mcap")
    wall = np.asarray(t["orchestrator"]["step_wall_ms"])
    sites = np.maximum(np.asarray(t["master"]["step_ms"]), np.asarray(t["slave"]["step_ms"]))
    network = np.asarray(t["network"]["step_ms"])
    n = min(len(wall), len(sites), len(network))
    rows = {
        "step wall time": wall[:n],
        "site compute (slower site + network)": sites[:n] + network[:n],
        "lockstep overhead": wall[:n] - sites[:n] - network[:n],
    }
    for process in ("master", "slave", "network", "orchestrator"):
        rows[f"main-thread CPU per step: {process}"] = np.asarray(t[process]["cpu_ms"])
    return rows


def loopback_latency(pings: int) -> np.ndarray:
    port = free_tcp_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    session = open_session(BusConfig(listen=[endpoint]))
    echo = subprocess.Popen(
        [sys.executable, "-c", ECHO, endpoint], cwd=ROOT, stdout=subprocess.PIPE, text=True
    )
    try:
        assert echo.stdout is not None and echo.stdout.readline().strip() == "ready"
        pub = session.declare_publisher(
            "bench/ping",
            priority=zenoh.Priority.REAL_TIME,
            express=True,
            congestion_control=zenoh.CongestionControl.BLOCK,
        )
        sub = session.declare_subscriber("bench/pong")
        arm = ArmReference(wrench=(1.0, 2.0, 3.0, 0.1, 0.2, 0.3), gripper=1.0)
        payload = MasterOut(t_ns=0, seq=0, right=arm, left=arm, head=IDENTITY).encode()
        rtts = []
        deadline = time.monotonic() + 10.0
        while sub.try_recv() is None and time.monotonic() < deadline:  # wait for the route
            pub.put(payload)
            time.sleep(0.05)
        while sub.try_recv() is not None:
            pass
        for _ in range(pings):
            began = time.perf_counter()
            pub.put(payload)
            sub.recv()
            rtts.append(time.perf_counter() - began)
            time.sleep(0.001)
        pub.put(b"stop")
        return np.asarray(rtts) * 1e3 / 2.0
    finally:
        try:
            echo.wait(timeout=10)
        except subprocess.TimeoutExpired:
            echo.kill()
        session.close()


def realtime_pacing(folder: Path, duration_s: float) -> dict[str, np.ndarray]:
    scenario = write_scenario(folder, "realtime.yaml", duration_s=duration_s, events=[])
    _run(scenario, folder / "realtime", "--mode", "realtime")
    t = _timing(folder / "realtime" / "run.mcap")
    return {
        f"{site} step start lateness": np.asarray(t[site]["late_ms"])
        for site in ("master", "slave", "network")
    }


def sleep_loop_lateness(duration_s: float, period_s: float = 0.02) -> np.ndarray:
    """How late a bare ``time.sleep`` loop wakes on this machine: the floor for pacing."""
    late = []
    start = time.perf_counter()
    for k in range(1, int(duration_s / period_s)):
        target = start + k * period_s
        while (remaining := target - time.perf_counter()) > 0:
            time.sleep(remaining)
        late.append((time.perf_counter() - target) * 1e3)
    return np.asarray(late)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration-s", type=float, default=20.0, help="simulated time per run")
    parser.add_argument("--pings", type=int, default=2000, help="round trips for the latency")
    args = parser.parse_args()
    table = Table(title="telewalk backbone (times in ms)")
    for col in ("measure", "n", "median", "p99", "max"):
        table.add_column(col, justify="right" if col != "measure" else "left")
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        rows = {
            **lockstep_overhead(folder, args.duration_s),
            "bare protocol step (Python + Zenoh floor)": bare_lockstep(int(args.duration_s * 50)),
            "message latency one-way (loopback)": loopback_latency(args.pings),
            **realtime_pacing(folder, min(args.duration_s, 10.0)),
            "bare sleep loop lateness (machine floor)": sleep_loop_lateness(
                min(args.duration_s, 10.0)
            ),
        }
    for name, values in rows.items():
        table.add_row(
            name,
            str(len(values)),
            f"{np.median(values):.3f}",
            f"{np.percentile(values, 99):.3f}",
            f"{np.max(values):.3f}",
        )
    Console().print(table)


if __name__ == "__main__":
    main()
