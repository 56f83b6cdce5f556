"""Cost of the master site (mobile haptic interface) per 1 ms control tick; prints a table.

    .venv/bin/python tests/benchmarks/bench_master.py [--seconds 5] [--warm-up-s 1]

The site runs alone, in-process (no bus): the operator walks forward at 0.3 m/s, the
base follows. A tick is everything of one 1 ms step: receiving, the F/T sensors, the
operator, the two admittance FMUs (eq. 8), eq. (9), the IK step, the servo, the base
and MuJoCo's step; its wall cost is what the site samples as ``tick_ms`` (p50, p99 over
single ticks, the target beside it). The parts are timed in place, during the same
ticks, by wrapping each one's call with a clock (about 0.1 µs each): "Python glue" is
what the tick costs beyond its parts (the loop, the dictionaries, the grip wrench put
into ``xfrc_applied``, the timers). Telemetry, published once per 20 ms communication
step, is outside the ticks and shown per tick apart.
"""

from __future__ import annotations

import argparse
import functools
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

from sides.master.site import MasterMhi  # noqa: E402
from tests.conftest import site_context  # noqa: E402
from tests.test_master_site import STEP_NS, _scenario  # noqa: E402

#: The issue's target for one whole 1 ms tick, p50 (inside a run), ms.
TICK_TARGET_MS = 0.1
WALK_SPEED_M_S = 0.3
WALK_S = 100.0
P99 = 99
US_PER_S = 1e6


class _Clock:
    """Sums of the wall time of wrapped calls, per part, reset every tick."""

    def __init__(self) -> None:
        self.spent_s: dict[str, float] = {}
        self.per_tick_us: dict[str, list[float]] = {}

    def wrap(self, name: str, fn: Callable[..., Any]) -> Callable[..., Any]:
        self.spent_s[name] = 0.0
        self.per_tick_us[name] = []
        clock = time.perf_counter

        @functools.wraps(fn)
        def timed(*args: Any, **kwargs: Any) -> Any:
            began = clock()
            try:
                return fn(*args, **kwargs)
            finally:
                self.spent_s[name] += clock() - began

        return timed

    def end_tick(self) -> None:
        for name, spent in self.spent_s.items():
            self.per_tick_us[name].append(spent * US_PER_S)
            self.spent_s[name] = 0.0


def _instrument(site: MasterMhi, clock: _Clock) -> None:
    """Wrap the tick's parts (their objects' methods, so the site's own code runs)."""
    site.sensors.measure = clock.wrap("F/T sensors (both)", site.sensors.measure)  # type: ignore[method-assign]
    site.frames.update = clock.wrap("handle frames + Jacobians", site.frames.update)  # type: ignore[method-assign]
    site.operator.grip = clock.wrap("operator", site.operator.grip)  # type: ignore[method-assign]
    for stepper in site.admittance.values():
        stepper.step_vector = clock.wrap("admittance FMUs, eq. (8) (both)", stepper.step_vector)  # type: ignore[method-assign]
    for guard in site.guards.values():
        guard.reference = clock.wrap("link guards (both)", guard.reference)  # type: ignore[method-assign]
    import sides.master.site as site_module

    site_module.desired_handle_world = clock.wrap(  # type: ignore[attr-defined]
        "eq. (9) (both)", site_module.desired_handle_world
    )
    site.ik.step = clock.wrap("IK step (both)", site.ik.step)  # type: ignore[method-assign]
    site.servo.apply = clock.wrap("joint servo (both)", site.servo.apply)  # type: ignore[method-assign]
    site._drive_base = clock.wrap("base placement + PD", site._drive_base)  # type: ignore[method-assign]
    site._telemetry = clock.wrap("telemetry", site._telemetry)  # type: ignore[method-assign]


def main() -> None:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--seconds", type=float, default=5.0, help="simulated time measured")
    parser.add_argument("--warm-up-s", type=float, default=1.0, help="simulated time before")
    args = parser.parse_args()
    path = [{"t": 0.0, "x": 0.0}, {"t": WALK_S, "x": WALK_SPEED_M_S * WALK_S}]
    adm = {"mass_kg": 2.0, "damping_Ns_per_m": 150.0, "stiffness_N_per_m": 300.0}
    site = MasterMhi(site_context("master", _scenario(adm, path)))
    ticks_per_step = STEP_NS // site.dt_ns
    clock = _Clock()
    _instrument(site, clock)
    warm_steps = round(args.warm_up_s * 1e9 / STEP_NS)
    steps = round(args.seconds * 1e9 / STEP_NS)
    tick_ms: list[float] = []
    mj_ms: list[float] = []
    wall_s = 0.0
    sample = site.ctx.sample

    def sample_and_end_tick(name: str, value_ms: float) -> None:
        sample(name, value_ms)
        if name == "mj_step_ms":  # the tick's last sample
            clock.end_tick()

    site.ctx.sample = sample_and_end_tick  # type: ignore[method-assign]
    for k in range(warm_steps + steps):
        if k == warm_steps:
            site.ctx.samples.clear()
            for series in clock.per_tick_us.values():
                series.clear()
        began = time.perf_counter()
        site.step(k * STEP_NS, STEP_NS, [])
        if k >= warm_steps:
            wall_s += time.perf_counter() - began
        site.ctx.outbox.take()
        tick_ms += site.ctx.samples.pop("tick_ms", [])
        mj_ms += site.ctx.samples.pop("mj_step_ms", [])
    telemetry_us = np.asarray(clock.per_tick_us.pop("telemetry"))
    ticks_us = np.asarray(tick_ms) * 1e3
    parts = {"MuJoCo mj_step1 + mj_step2": np.asarray(mj_ms) * 1e3}
    parts |= {name: np.asarray(v) for name, v in clock.per_tick_us.items()}
    n = min(len(v) for v in parts.values())
    glue = ticks_us[:n] - np.sum([v[:n] for v in parts.values()], axis=0)

    table = Table(title=f"master site, per 1 ms tick ({len(ticks_us)} ticks, site alone)")
    for col in ("measure", "p50", "p99", "target p50"):
        table.add_column(col, justify="left" if col == "measure" else "right")
    table.add_row(
        "whole tick",
        f"{np.median(ticks_us):.1f} µs",
        f"{np.percentile(ticks_us, P99):.1f} µs",
        f"{TICK_TARGET_MS * 1e3:.0f} µs",
    )
    for name, values in [*parts.items(), ("Python glue (tick − parts)", glue)]:
        table.add_row(
            f"  part: {name}", f"{np.median(values):.1f} µs", f"{np.percentile(values, P99):.1f} µs"
        )
    per_tick_telemetry = float(np.sum(telemetry_us)) / max(len(ticks_us), 1)
    table.add_row("telemetry, per tick (once per 20 ms)", f"{per_tick_telemetry:.1f} µs", "")
    table.add_row("realtime factor (site alone)", f"{args.seconds / wall_s:.2f}", "")
    table.add_row("ticks per communication step", f"{ticks_per_step}", "")
    Console().print(table)


if __name__ == "__main__":
    main()
