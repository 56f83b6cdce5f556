"""Cost of the master site (mobile haptic interface) per 1 ms control tick; prints a table.

    .venv/bin/python tests/benchmarks/bench_master.py [--seconds 5] [--warm-up-s 1]

The site runs alone, in-process (no bus): the operator walks forward at 0.3 m/s, the
base follows. A tick is everything of one 1 ms step: receiving, the F/T sensors, the
operator, the two admittance FMUs (eq. 8), eq. (9), the IK step, the servo, the base
and MuJoCo's step; its wall cost is what the site samples as ``tick_ms`` (p50, p99 over
single ticks, the target beside it), measured first, with nothing else running.

The parts are then measured over as many ticks again under ``cProfile`` (the site's own
code, untouched: the profiler attributes each call's time to its function): per tick, the
mean time in each part's function (its calls included), and "Python glue", what a profiled
tick costs beyond its parts (the loop, the dictionaries, the grip wrench put into
``xfrc_applied``, the timers). The profiler adds a fixed cost per call, so the parts' sum
exceeds the unprofiled tick; their shares are what it shows. Telemetry, published once per
20 ms communication step, is outside the ticks and shown per tick apart.
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from rich.console import Console
from rich.table import Table

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from sides.master import scalar  # noqa: E402
from sides.master.site import MasterMhi  # noqa: E402
from tests.conftest import site_context  # noqa: E402
from tests.support.master_site import STEP_NS, master_scenario  # noqa: E402

#: The target for one whole 1 ms tick, p50 (inside a run), ms.
TICK_TARGET_MS = 0.1
WALK_SPEED_M_S = 0.3
WALK_S = 100.0
P99 = 99
US_PER_S = 1e6
Key = tuple[str, int, str]
"""A function as ``pstats`` names it: (file, first line, name)."""


def _key(fn: Callable[..., Any]) -> Key:
    """The ``pstats`` key of a function or bound method."""
    code = getattr(fn, "__func__", fn).__code__
    return (code.co_filename, code.co_firstlineno, code.co_name)


def _parts(site: MasterMhi) -> dict[str, Key]:
    """The tick's parts, by row label: the functions the site calls for them."""
    stepper = next(iter(site.admittance.values()))
    guard = next(iter(site.guards.values()))
    return {
        "F/T sensors (both)": _key(site.sensors.measure),
        "handle frames + Jacobians": _key(site.frames.update),
        "operator": _key(site.operator.grip),
        "admittance FMUs, eq. (8) (both)": _key(stepper.step_vector),
        "link guards (both)": _key(guard.reference),
        "eq. (9) (both)": _key(scalar.desired_handle_world),
        "IK step (both)": _key(site.ik.step),
        "joint servo (both)": _key(site.servo.apply),
        "base placement + PD": _key(site._drive_base),
        "telemetry": _key(site._telemetry),
    }


def _run(site: MasterMhi, first_step: int, steps: int) -> float:
    """Steps ``steps`` communication steps from ``first_step``; returns their wall time, s."""
    wall_s = 0.0
    for k in range(first_step, first_step + steps):
        began = time.perf_counter()
        site.step(k * STEP_NS, STEP_NS, [])
        wall_s += time.perf_counter() - began
        site.ctx.outbox.take()
    return wall_s


def main() -> None:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--seconds", type=float, default=5.0, help="simulated time measured")
    parser.add_argument("--warm-up-s", type=float, default=1.0, help="simulated time before")
    args = parser.parse_args()
    path = [{"t": 0.0, "x": 0.0}, {"t": WALK_S, "x": WALK_SPEED_M_S * WALK_S}]
    adm = {"mass_kg": 2.0, "damping_Ns_per_m": 150.0, "stiffness_N_per_m": 300.0}
    site = MasterMhi(site_context("master", master_scenario(adm, path)))
    ticks_per_step = STEP_NS // site.dt_ns
    warm_steps = round(args.warm_up_s * 1e9 / STEP_NS)
    steps = round(args.seconds * 1e9 / STEP_NS)
    _run(site, 0, warm_steps)
    site.ctx.samples.clear()
    wall_s = _run(site, warm_steps, steps)
    ticks_us = np.asarray(site.ctx.samples.pop("tick_ms", [])) * 1e3
    mj_us = np.asarray(site.ctx.samples.pop("mj_step_ms", [])) * 1e3
    site.ctx.samples.clear()

    profiler = cProfile.Profile()
    profiler.enable()
    _run(site, warm_steps + steps, steps)
    profiler.disable()
    profiled_us = np.asarray(site.ctx.samples.pop("tick_ms", [])) * 1e3
    stats: dict[Key, tuple[Any, ...]] = pstats.Stats(profiler).stats  # type: ignore[attr-defined]
    n_ticks = max(len(profiled_us), 1)
    per_tick_us = {
        name: stats[key][3] * US_PER_S / n_ticks if key in stats else float("nan")
        for name, key in _parts(site).items()
    }
    telemetry_us = per_tick_us.pop("telemetry")
    glue_us = float(np.mean(profiled_us)) - float(np.mean(mj_us)) - sum(per_tick_us.values())

    table = Table(title=f"master site, per 1 ms tick ({len(ticks_us)} ticks, site alone)")
    for col in ("measure", "p50", "p99", "mean", "target p50"):
        table.add_column(col, justify="left" if col == "measure" else "right")
    table.add_row(
        "whole tick",
        f"{np.median(ticks_us):.1f} µs",
        f"{np.percentile(ticks_us, P99):.1f} µs",
        f"{np.mean(ticks_us):.1f} µs",
        f"{TICK_TARGET_MS * 1e3:.0f} µs",
    )
    table.add_row(
        "  MuJoCo mj_step1 + mj_step2",
        f"{np.median(mj_us):.1f} µs",
        f"{np.percentile(mj_us, P99):.1f} µs",
        f"{np.mean(mj_us):.1f} µs",
    )
    table.add_row("whole tick, profiled", "", "", f"{np.mean(profiled_us):.1f} µs")
    for name, value in [*per_tick_us.items(), ("Python glue (tick − parts)", glue_us)]:
        table.add_row(f"  part (profiled): {name}", "", "", f"{value:.1f} µs")
    table.add_row(
        "telemetry, per tick (once per 20 ms, profiled)", "", "", f"{telemetry_us:.1f} µs"
    )
    table.add_row("realtime factor (site alone)", f"{args.seconds / wall_s:.2f}", "", "")
    table.add_row("ticks per communication step", f"{ticks_per_step}", "", "")
    Console().print(table)


if __name__ == "__main__":
    main()
