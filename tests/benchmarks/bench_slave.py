"""Cost of the robot site's 5 ms control cycle and of its parts; prints a table.

    .venv/bin/python tests/benchmarks/bench_slave.py [--cycles 4000] [--walking]
        [--generator mpc] [--cpu]

The robot site runs alone, in-process, standing and holding hands with the collaborator
(``--walking``: walking forward, its step rule a scripted 0.1 m forward wish), stepped one
control period (5 ms) at a time through :meth:`SlaveHrp2.step`, as realtime mode does. The
rows are the site's own per-tick samples (``control_ms``: the controller's period with the
servo references, without the physics; ``cycle_ms``: the whole period with the collaborator
and the five 1 ms physics steps; ``mj_step_ms``: one physics step) and the controller's parts
as it times them itself (:data:`sides.slave.controller.controller.PHASES`): the measurements
(kinematics once, the ankle sensors, the loaded foot, A and its factorization), the hand
admittances (wrist wrenches, Λ, the FMUs, the hands' targets), the step decision with the
pattern generator's period, the stabilizer's CoM target, and the stack (features, the
generated solver and its joint-limits loop, the integration). Targets for the controller
cycle: p50 ≤ 0.5 ms, p99 ≤ 1 ms (inside a full run on 2 cores, which costs more than alone).

``--cpu`` times everything (the site's samples too) by the thread's CPU time
(``time.thread_time``, the site's and the controller's ``clock``) instead of the wall clock:
on a shared, loaded machine the wall time mostly measures the waits for a core, the CPU time
what the code costs.

Run it with ``OPENBLAS_NUM_THREADS=1`` (as the launcher sets for every site) to measure what a
run sees.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections import defaultdict
from collections.abc import Callable
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from sides.scenario import Scenario  # noqa: E402
from sides.slave.site import SlaveHrp2  # noqa: E402
from tests.conftest import site_context  # noqa: E402
from tests.support.robot_site import robot_scenario  # noqa: E402

TARGET_P50_MS = 0.5
TARGET_P99_MS = 1.0
WARMUP_CYCLES = 200
WALK_WISH = (0.1, 0.0, 0.0)  # forward (m), left (m), turn (rad) per step
#: (row label, the controller's part) in the cycle's order.
PARTS: tuple[tuple[str, str], ...] = (
    ("  measurements (kinematics, sensors, A)", "sense"),
    ("  hand admittances (wrenches, Λ, FMUs)", "hands"),
    ("  step decision + pattern generator", "walking"),
    ("    of which the pattern generator's period", "pattern generator"),
    ("  stabilizer (the CoM target)", "balance"),
    ("  stack: features, solve, limits loop, integration", "stack"),
    ("    of which the solve", "solve"),
)


def _walk_forward(*_args: object) -> tuple[float, float, float]:
    """The scripted step rule of ``--walking``."""
    return WALK_WISH


def _site(walking: bool, generator: str, clock: Callable[[], float]) -> SlaveHrp2:
    """The robot site standing, or walking forward on a scripted wish by ``generator``'s
    pattern, timed by ``clock``."""
    doc = robot_scenario().to_data()
    doc["slave"]["walking"] = walking
    doc["slave"]["pattern_generator"] = generator
    ctx = site_context("slave", Scenario.model_validate(doc))
    return SlaveHrp2(ctx, step_rule=_walk_forward, clock=clock)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cycles", type=int, default=4000, help="control cycles timed")
    parser.add_argument("--walking", action="store_true", help="walk instead of standing")
    parser.add_argument(
        "--generator", choices=("preview", "mpc"), default="preview", help="pattern generator"
    )
    parser.add_argument("--cpu", action="store_true", help="CPU time instead of wall time")
    args = parser.parse_args()
    site = _site(args.walking, args.generator, time.thread_time if args.cpu else time.perf_counter)
    controller = site.controller
    period_ns = SlaveHrp2.realtime_step_ns
    assert period_ns is not None
    for k in range(WARMUP_CYCLES):
        site.step(k * period_ns, period_ns, [])
        site.ctx.outbox.take()
    parts: dict[str, list[float]] = defaultdict(list)
    solves: list[int] = []
    site.ctx.samples.clear()
    for k in range(WARMUP_CYCLES, WARMUP_CYCLES + args.cycles):
        site.step(k * period_ns, period_ns, [])
        site.ctx.outbox.take()
        for name, ms in controller.phase_ms.items():
            parts[name].append(ms)
        parts["solve"].append(controller.stack.solve_ms)
        if controller.walking is not None:
            parts["pattern generator"].append(controller.walking.pg_ms)
        clamp = controller.stack.last_clamp
        solves.append(0 if clamp is None else clamp.solves)
    samples = {name: np.asarray(v) for name, v in site.ctx.samples.items()}
    mode = f"walking ({args.generator})" if args.walking else "standing"
    kind = "CPU" if args.cpu else "wall"
    table = Table(title=f"robot site {mode}, {args.cycles} control cycles of 5 ms (ms, {kind})")
    for col in ("measure", "p50", "p99", "mean", "target p50 / p99"):
        table.add_column(col, justify="left" if col == "measure" else "right")

    def row(label: str, values: np.ndarray, target: str = "") -> None:
        p50, p99 = np.percentile(values, 50), np.percentile(values, 99)
        table.add_row(label, f"{p50:.3f}", f"{p99:.3f}", f"{values.mean():.3f}", target)

    control = samples["control_ms"]
    row("controller cycle (control_ms)", control, f"{TARGET_P50_MS} / {TARGET_P99_MS}")
    for label, name in PARTS:
        if parts.get(name):
            row(label, np.asarray(parts[name]))
    row("physics step (mj_step_ms, 1 ms)", samples["mj_step_ms"])
    row("whole period (cycle_ms: + collaborator, 5 physics)", samples["cycle_ms"])
    per_cycle = np.asarray(solves)
    table.add_row(
        "limits-loop solves per cycle", "", f"{per_cycle.max()}", f"{per_cycle.mean():.2f}", ""
    )
    rtf = 5.0 / float(np.median(samples["cycle_ms"]))
    table.add_row("realtime factor (site alone, median)", f"{rtf:.2f}", "", "", "")
    console = Console()
    console.print(table)
    p50, p99 = np.percentile(control, 50), np.percentile(control, 99)
    verdict = "meets" if p50 <= TARGET_P50_MS and p99 <= TARGET_P99_MS else "misses"
    console.print(f"controller cycle alone {verdict} the targets (a full run costs more)")
    if site.fell:
        console.print("[red]the robot fell during the benchmark[/red]")


if __name__ == "__main__":
    main()
