"""Cost of the master site (mobile haptic interface) per 1 ms control step; prints a table.

    .venv/bin/python tests/benchmarks/bench_master.py [--seconds 5]

The site runs alone, in-process (no bus): the operator walks forward at
0.3 m/s, the base follows. "control step" is one 1 ms tick: the operator, the
two admittance FMUs, eq. (9), two IK solves, the servo, the base and one MuJoCo
step; the realtime factor is simulated time over wall time. The parts are timed
on their own next to it.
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

from sides.master.kinematics import solve_ik  # noqa: E402
from sides.master.site import MasterMhi  # noqa: E402
from tests.conftest import site_context  # noqa: E402
from tests.test_master_site import STEP_NS, _scenario  # noqa: E402

REPEATS = 2000


def _per_call_us(fn: object, repeats: int = REPEATS) -> float:
    began = time.perf_counter()
    for _ in range(repeats):
        fn()  # type: ignore[operator]
    return (time.perf_counter() - began) / repeats * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=5.0, help="simulated time")
    args = parser.parse_args()
    path = [{"t": 0.0, "x": 0.0}, {"t": 100.0, "x": 30.0}]
    adm = {"mass_kg": 2.0, "damping_Ns_per_m": 150.0, "stiffness_N_per_m": 300.0}
    site = MasterMhi(site_context("master", _scenario(adm, path)))
    ticks_per_step = STEP_NS // site.dt_ns
    per_step = []
    for k in range(round(args.seconds * 1e9 / STEP_NS)):
        began = time.perf_counter()
        site.step(k * STEP_NS, STEP_NS, [])
        per_step.append(time.perf_counter() - began)
        site.ctx.outbox.take()
    per_tick_ms = np.asarray(per_step) * 1e3 / ticks_per_step
    rtf = args.seconds / float(np.sum(per_step))

    data = site.data
    handles = site._handles()
    target = site.x_d_world["right"]
    parts = {
        "MuJoCo step": lambda: mujoco.mj_step(site.model, data),
        "operator": lambda: site.operator.step(0.0, 0.0, handles),
        "admittance FMU (one arm)": lambda: site.admittance["right"].step_vector([0.0] * 9),
        "IK, one arm": lambda: solve_ik(
            site.mhi, data, "right", target.position, target.quat, settings=site.ik_settings
        ),
    }
    table = Table(title="master site (times per 1 ms control step)")
    for col in ("measure", "median", "p99"):
        table.add_column(col, justify="left" if col == "measure" else "right")
    table.add_row(
        "whole control step",
        f"{np.median(per_tick_ms) * 1e3:.0f} µs",
        f"{np.percentile(per_tick_ms, 99) * 1e3:.0f} µs",
    )
    for name, fn in parts.items():
        table.add_row(f"  part: {name}", f"{_per_call_us(fn):.0f} µs", "")
    table.add_row("realtime factor (site alone)", f"{rtf:.2f}", "")
    Console().print(table)


if __name__ == "__main__":
    main()
