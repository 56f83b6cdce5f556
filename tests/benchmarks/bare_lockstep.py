"""The lockstep protocol of DESIGN.md §2 with nothing around it: the floor of the benchmark.

Four processes — orchestrator, master, slave, network — exchange exactly the
messages of a telewalk lockstep step (grant; out, done, telemetry and timing
from each site; two delivery batches and the network's done) with the same
codec and the same Zenoh settings, but with no runtime, no participant, no
link model and no recording. What a step costs here is what Python and Zenoh
cost on this machine; ``bench_backbone.py`` prints it next to telewalk's own
overhead.

    .venv/bin/python tests/benchmarks/bare_lockstep.py orchestrator STEPS
"""

from __future__ import annotations

import queue
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import zenoh

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from sides.bus.messages import (  # noqa: E402
    IDENTITY,
    ArmReference,
    Batch,
    Decoder,
    Delivery,
    Done,
    Grant,
    MasterOut,
    Telemetry,
    Timing,
)
from sides.bus.session import BusConfig, free_tcp_port, open_session  # noqa: E402

CONTROL = {
    "express": True,
    "priority": zenoh.Priority.REAL_TIME,
    "congestion_control": zenoh.CongestionControl.BLOCK,
}
STEP_NS = 20_000_000
START_TIMEOUT_S = 30.0


def _site(role: str, endpoint: str, steps: int) -> None:
    """Master or slave: wait for grant k and batch k, publish out, done, telemetry, timing."""
    session = open_session(BusConfig(connect=[endpoint], listen=["tcp/127.0.0.1:0"]))
    inbox: queue.SimpleQueue[tuple[str, bytes]] = queue.SimpleQueue()
    subs = [
        session.declare_subscriber(
            f"bare/{key}",
            zenoh.handlers.Callback(
                lambda s, tag=tag: inbox.put((tag, s.payload.to_bytes())), indirect=False
            ),
        )
        for tag, key in (("clock/grant", "clock/grant"), ("net/to_slave", f"net/to_{role}"))
    ]
    pubs = {
        name: session.declare_publisher(f"bare/{role}/{name}", **CONTROL)
        for name in ("out", "done", "telemetry", "timing")
    }
    token = session.liveliness().declare_token(f"bare/alive/{role}")
    decoder = Decoder()
    arm = ArmReference(wrench=(1.0, 2.0, 3.0, 0.1, 0.2, 0.3), gripper=1.0)
    counts = {f"{role}/out": 1, f"{role}/telemetry": 1, f"{role}/timing": 1}
    for k in range(steps):
        for _ in range(2):  # the grant and the batch, in either order
            tag, raw = inbox.get()
            decoder.decode(tag, raw)
        t = (k + 1) * STEP_NS
        pubs["out"].put(MasterOut(t_ns=t, seq=k, right=arm, left=arm, head=IDENTITY).encode())
        pubs["done"].put(Done(t_ns=t, seq=k, site=role, step=k, counts=counts).encode())
        pubs["telemetry"].put(
            Telemetry(t_ns=t, seq=k, site=role, values={"x_m": 0.1, "v_m_s": 0.0}).encode()
        )
        pubs["timing"].put(Timing(t_ns=t, seq=k, site=role, values={"step_ms": 0.1}).encode())
    time.sleep(0.2)
    token.undeclare()
    for sub in subs:
        sub.undeclare()
    session.close()


def _network(endpoint: str, steps: int) -> None:
    """Network: wait for grant k and both sites' out and done, publish batches k + 1, done."""
    session = open_session(BusConfig(connect=[endpoint], listen=["tcp/127.0.0.1:0"]))
    grants = session.declare_subscriber("bare/clock/grant")
    dones = session.declare_subscriber("bare/*/done")
    outs = session.declare_subscriber("bare/*/out")
    to = {r: session.declare_publisher(f"bare/net/to_{r}", **CONTROL) for r in ("master", "slave")}
    done = session.declare_publisher("bare/clock/done/network", **CONTROL)
    token = session.liveliness().declare_token("bare/alive/network")
    decoder = Decoder()
    for k in range(steps):
        decoder.decode("clock/grant", grants.recv().payload.to_bytes())
        if k == 0:  # the first batches, once every peer is surely connected
            for pub in to.values():
                pub.put(Batch(t_ns=0, seq=0, step=0, items=[]).encode())
        for _ in range(2):
            decoder.decode("clock/done/master", dones.recv().payload.to_bytes())
        raws = [outs.recv().payload.to_bytes() for _ in range(2)]
        for raw in raws:
            decoder.decode("master/out", raw)
        t = (k + 1) * STEP_NS
        item = Delivery(key="master/out", due_ns=t, payload=raws[0].decode())
        for pub in to.values():
            pub.put(Batch(t_ns=t, seq=k + 1, step=k + 1, items=[item]).encode())
        counts = {"net/to_master": 1, "net/to_slave": 1}
        done.put(Done(t_ns=t, seq=k, site="network", step=k, counts=counts).encode())
    time.sleep(0.2)
    token.undeclare()
    session.close()


def run_orchestrator(steps: int) -> np.ndarray:
    """Run the four processes; returns each step's wall time, grant to network done, in ms."""
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    session = open_session(BusConfig(listen=[endpoint]))
    up: set[str] = set()
    live = session.liveliness().declare_subscriber(
        "bare/alive/*", lambda s: up.add(str(s.key_expr)), history=True
    )
    inbox: queue.SimpleQueue[tuple[str, bytes]] = queue.SimpleQueue()
    everything = session.declare_subscriber(
        "bare/**",
        zenoh.handlers.Callback(
            lambda s: inbox.put((str(s.key_expr), s.payload.to_bytes())), indirect=False
        ),
    )
    grant = session.declare_publisher("bare/clock/grant", **CONTROL)
    procs = [
        subprocess.Popen([sys.executable, __file__, role, str(steps), endpoint], cwd=ROOT)
        for role in ("master", "slave", "network")
    ]
    try:
        deadline = time.monotonic() + START_TIMEOUT_S
        while len(up) < len(procs):
            if time.monotonic() > deadline:
                raise RuntimeError("the bare lockstep processes did not come up")
            time.sleep(0.01)
        time.sleep(0.5)  # let the peers finish connecting to each other
        decoder = Decoder()
        walls = []
        for k in range(steps):
            began = time.perf_counter()
            grant.put(Grant(t_ns=k * STEP_NS, seq=k, step=k, h_ns=STEP_NS).encode())
            while True:
                key, raw = inbox.get(timeout=START_TIMEOUT_S)
                suffix = key.removeprefix("bare/")
                name = suffix.partition("/")[2]
                # Both sites send a MasterOut-sized message; decode each as what it is.
                as_key = {"done": "clock/done/master", "out": "master/out"}.get(name, suffix)
                decoder.decode(as_key, raw)
                if suffix == "clock/done/network":
                    break
            walls.append((time.perf_counter() - began) * 1e3)
        return np.asarray(walls)
    finally:
        for proc in procs:
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
        everything.undeclare()
        live.undeclare()
        session.close()


if __name__ == "__main__":
    role, n = sys.argv[1], int(sys.argv[2])
    if role == "orchestrator":
        w = run_orchestrator(n)
        print(f"bare lockstep step: median {np.median(w):.3f} ms, p99 {np.percentile(w, 99):.3f}")
    elif role == "network":
        _network(sys.argv[3], n)
    else:
        _site(role, sys.argv[3], n)
