"""Cost of the robot site's 5 ms control cycle and of its Stack-of-Tasks solve; prints a table.

    .venv/bin/python tests/benchmarks/bench_slave.py [--cycles 10000]

The robot site runs alone, in-process, standing and holding hands with the
collaborator. A "control cycle" is one call of the site's control step (the
hand admittances with Λ from MuJoCo, the stack's features and its solve, the
integration into the servo references, the collaborator); the solve alone is the
generated solver's evaluation. Target for the solver: p99 ≤ 0.2 ms.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import mujoco
import numpy as np
from rich.console import Console
from rich.table import Table

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from sides.slave.site import SlaveHrp2  # noqa: E402
from tests.conftest import site_context  # noqa: E402
from tests.test_slave_site import _scenario  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cycles", type=int, default=10_000, help="control cycles timed")
    args = parser.parse_args()
    site = SlaveHrp2(site_context("slave", _scenario()))
    cycle_ms, physics_ms = [], []
    for _ in range(args.cycles):
        began = time.perf_counter()
        site._control()
        cycle_ms.append((time.perf_counter() - began) * 1e3)
        began = time.perf_counter()
        for _ in range(site.control_every):
            mujoco.mj_step(site.model, site.sim)
            site._ticks += 1
        physics_ms.append((time.perf_counter() - began) * 1e3)
    solve = np.asarray(site.solve_ms)
    cycles = np.asarray(cycle_ms)
    table = Table(title=f"robot site, {args.cycles} control cycles of 5 ms (times in ms)")
    for col in ("measure", "p50", "p99"):
        table.add_column(col, justify="left" if col == "measure" else "right")
    table.add_row(
        "Stack-of-Tasks solve", f"{np.median(solve):.3f}", f"{np.percentile(solve, 99):.3f}"
    )
    table.add_row(
        "whole control cycle", f"{np.median(cycles):.3f}", f"{np.percentile(cycles, 99):.3f}"
    )
    table.add_row(
        "physics (5 × 1 ms steps)",
        f"{np.median(physics_ms):.3f}",
        f"{np.percentile(physics_ms, 99):.3f}",
    )
    rtf = 5.0 / (np.median(cycles) + np.median(physics_ms))
    table.add_row("realtime factor (site alone, median)", f"{rtf:.2f}", "")
    Console().print(table)
    if site.fell:
        Console().print("[red]the robot fell during the benchmark[/red]")


if __name__ == "__main__":
    main()
