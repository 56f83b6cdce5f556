"""Benchmark of the C link model (fmus/c/link/tw_link.c); prints a table, asserts nothing.

    .venv/bin/python tests/benchmarks/bench_link.py [--n-c 2000000] [--n-py 100000]

Cost per call of

1. the **packet face**, one round = offer(i, t_i) + advance(t_i): in C alone (a loop inside
   the library, ``tw_link_bench_packet``), through raw ctypes calls, through
   :class:`fmus.link_model.PacketModel` and through the network site's
   :class:`sides.network.link.PacketLink`;
2. the **vector channel** step ``tw_channel_step`` for N = 1 and N = 32: in C alone
   (``tw_channel_bench_step``), through raw ctypes, through :meth:`Channel.step` and per
   step of one batched :meth:`Channel.run` call.

The link is the paper's (Sec. V-A): 50 Hz, 140 ± 2 ms one way, 0.5 % loss. The packet face
gets a sample every 20 ms (one tick per round); the channel steps every 1 ms (1 kHz
samples thinned to 50 Hz), as an FMI importer with a 1 ms step would call it. Each figure
is the median over ``--repeats`` runs.
"""

from __future__ import annotations

import argparse
import ctypes
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from fmus import link_binding as link_model  # noqa: E402
from fmus.link_model import Channel, ModelParams, PacketModel, library  # noqa: E402
from sides.network.link import LinkParams, PacketLink  # noqa: E402

MS = 1_000_000
PACKET_STEP_NS = 20 * MS
CHANNEL_STEP_NS = 1 * MS
WIDTHS = (1, 32)
SEED = 1
CONSOLE_WIDTH = 110
PAPER = {"rate_hz": 50.0, "delay_ms": 140.0, "jitter_ms": 2.0, "loss": 0.005, "burst_length": 1.0}


def median_ns_per_call(run: Callable[[int], object], n: int, repeats: int) -> float:
    """Median over ``repeats`` of (wall time of ``run(n)``) / n, in ns."""
    samples = []
    for _ in range(repeats):
        start = time.perf_counter_ns()
        run(n)
        samples.append((time.perf_counter_ns() - start) / n)
    return statistics.median(samples)


def packet_rows(n_c: int, n_py: int, repeats: int) -> list[tuple[str, float]]:
    """(label, ns per offer+advance round) for the packet face."""
    lib = library()
    params = ModelParams(**PAPER)

    def in_c(n: int) -> object:
        return PacketModel(params, SEED).bench(n, PACKET_STEP_NS)

    def raw_ctypes(n: int) -> None:
        model = PacketModel(params, SEED)
        handle = model._handle
        out = (link_model._Tx * link_model.TX_CHUNK)()
        offer, advance = lib.tw_link_offer, lib.tw_link_advance
        for i in range(n):
            t = i * PACKET_STEP_NS
            offer(handle, i, t)
            advance(handle, t, out, link_model.TX_CHUNK)

    def binding(n: int) -> None:
        model = PacketModel(params, SEED)
        for i in range(n):
            t = i * PACKET_STEP_NS
            model.offer(i, t)
            model.advance(t)

    def site_api(n: int) -> None:
        link = PacketLink(LinkParams(**PAPER), SEED)
        for i in range(n):
            t = i * PACKET_STEP_NS
            link.offer(i, t)
            link.advance(t)

    return [
        ("C loop, tw_link_bench_packet", median_ns_per_call(in_c, n_c, repeats)),
        (
            "raw ctypes: tw_link_offer + tw_link_advance",
            median_ns_per_call(raw_ctypes, n_py, repeats),
        ),
        ("PacketModel.offer + .advance", median_ns_per_call(binding, n_py, repeats)),
        ("PacketLink (the network site's API)", median_ns_per_call(site_api, n_py, repeats)),
    ]


def channel_rows(width: int, n_c: int, n_py: int, repeats: int) -> list[tuple[str, float]]:
    """(label, ns per step) for the vector channel of ``width`` doubles."""
    lib = library()
    params = ModelParams(**PAPER, width=width)

    def in_c(n: int) -> object:
        return Channel(params, SEED).bench(n, CHANNEL_STEP_NS)

    def raw_ctypes(n: int) -> None:
        ch = Channel(params, SEED)
        handle = ch._handle
        u = (ctypes.c_double * width)()
        y = (ctypes.c_double * width)()
        valid, age = ctypes.c_int(0), ctypes.c_double(0.0)
        step, pv, pa = lib.tw_channel_step, ctypes.byref(valid), ctypes.byref(age)
        for i in range(n):
            u[0] = i
            step(handle, i * CHANNEL_STEP_NS, CHANNEL_STEP_NS, u, y, pv, pa)

    def binding(n: int) -> None:
        ch = Channel(params, SEED)
        u = np.zeros(width)
        for i in range(n):
            u[0] = i
            ch.step(i * CHANNEL_STEP_NS, CHANNEL_STEP_NS, u)

    inputs = np.arange(max(n_c, n_py) * width, dtype=float).reshape(-1, width)

    def batched(n: int) -> None:
        Channel(params, SEED).run(0, CHANNEL_STEP_NS, inputs[:n])

    return [
        ("C loop, tw_channel_bench_step", median_ns_per_call(in_c, n_c, repeats)),
        ("Channel.run (batched in C), per step", median_ns_per_call(batched, n_c, repeats)),
        ("raw ctypes: tw_channel_step", median_ns_per_call(raw_ctypes, n_py, repeats)),
        ("Channel.step", median_ns_per_call(binding, n_py, repeats)),
    ]


def main() -> None:
    """Parse the arguments, run the benchmarks, print the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n-c", type=int, default=2_000_000, help="calls per run, C loops")
    ap.add_argument("--n-py", type=int, default=100_000, help="calls per run, from Python")
    ap.add_argument("--repeats", type=int, default=5, help="runs per figure (median)")
    args = ap.parse_args()

    library()  # build (or find) the library before timing anything
    table = Table(title="telewalk link model: cost per call (50 Hz, 140 ± 2 ms, 0.5 % loss)")
    table.add_column("face")
    table.add_column("how it is called")
    table.add_column("ns / call", justify="right")
    table.add_column("µs / call", justify="right")
    rows = [
        ("packet: offer + advance", label, ns)
        for label, ns in packet_rows(args.n_c, args.n_py, args.repeats)
    ]
    for width in WIDTHS:
        rows += [
            (f"channel N={width}: step", label, ns)
            for label, ns in channel_rows(width, args.n_c, args.n_py, args.repeats)
        ]
    for face, label, ns in rows:
        table.add_row(face, label, f"{ns:,.0f}", f"{ns / 1e3:.3f}")
    Console(width=CONSOLE_WIDTH).print(table)


if __name__ == "__main__":
    main()
