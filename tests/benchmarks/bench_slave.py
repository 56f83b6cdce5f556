"""Cost of the robot site's 5 ms control cycle and of its parts; prints a table.

    .venv/bin/python tests/benchmarks/bench_slave.py [--cycles 4000] [--walking] [--cpu]

The robot site runs alone, in-process, standing and holding hands with the collaborator
(``--walking``: walking forward, the step decision replaced by a 0.1 m forward wish), stepped
one control period (5 ms) at a time through :meth:`SlaveHrp2.step`, as realtime mode does. The
rows are the site's own per-tick samples (``control_ms``: the controller, :meth:`_control`,
without the physics; ``cycle_ms``: the whole period with the collaborator and the five 1 ms
physics steps; ``mj_step_ms``: one physics step) and the controller's parts, timed by wrapping
the site's methods: the measurements (kinematics once, the ankle sensors, the loaded foot,
A and its factorization), the hand admittances (wrist wrenches, Λ, the FMUs, the hands'
targets), the stabilizer with the walking pattern generator's period, the stack (features, the
generated solver and its joint-limits loop, the integration) and the servo references.
Targets for the controller cycle: p50 ≤ 0.5 ms, p99 ≤ 1 ms (inside a full run on 2 cores,
which costs more than alone).

``--cpu`` times everything (the site's samples too) by the thread's CPU time
(``time.thread_time``) instead of the wall clock: on a shared, loaded machine the wall time
mostly measures the waits for a core, the CPU time what the code costs.

Run it with ``OPENBLAS_NUM_THREADS=1`` (as the launcher sets for every site) to measure what a
run sees.
"""

from __future__ import annotations

import argparse
import functools
import sys
import time
from collections import defaultdict
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from rich.console import Console
from rich.table import Table

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

import sides.slave.site as site_module  # noqa: E402
from sides.scenario import Scenario  # noqa: E402
from sides.slave.site import SlaveHrp2  # noqa: E402
from tests.conftest import site_context  # noqa: E402
from tests.test_slave_site import _scenario  # noqa: E402

TARGET_P50_MS = 0.5
TARGET_P99_MS = 1.0
WARMUP_CYCLES = 200
WALK_WISH = (0.1, 0.0, 0.0)  # forward (m), left (m), turn (rad) per step
#: (row label, method) of the controller's parts, in the cycle's order: a method of the site,
#: or ``attribute.method`` of one of its members.
PARTS: tuple[tuple[str, str], ...] = (
    ("  measurements (kinematics, sensors, A)", "_sense"),
    ("  hand admittances (wrenches, Λ, FMUs)", "_admittances"),
    ("  stabilizer + pattern generator", "_stabilize"),
    ("    of which the pattern generator", "_walk"),
    ("      of which the planner (ZMP reference, preview, feet)", "walker.step"),
    ("  stack: features, solve, limits loop", "_solve"),
    ("    of which the solver's factorizations", "factorize"),
    ("    of which the solver's re-applications", "apply"),
    ("  servo references", "_servo_references"),
    ("collaborator (not the controller)", "_person"),
)


def _timed(
    fn: Callable[..., Any], into: list[float], clock: Callable[[], float]
) -> Callable[..., Any]:
    """``fn``, appending each call's time by ``clock`` (ms) to ``into``."""

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        began = clock()
        out = fn(*args, **kwargs)
        into.append((clock() - began) * 1e3)
        return out

    return wrapper


class _CpuTime:
    """The ``time`` module as the site sees it with ``--cpu``: ``perf_counter`` is the
    thread's CPU time."""

    perf_counter = staticmethod(time.thread_time)


def _site(walking: bool) -> SlaveHrp2:
    """The robot site standing, or walking forward on a scripted wish."""
    doc = _scenario().to_data()
    if walking:
        doc["slave"]["walking"] = True
        site_module.decide_step = lambda *_args: WALK_WISH  # type: ignore[assignment]
    return SlaveHrp2(site_context("slave", Scenario.model_validate(doc)))


def _per_cycle(calls: list[float], counts: list[int]) -> np.ndarray:
    """The calls' times (ms) summed per control cycle (``counts``: calls per cycle)."""
    out, i = [], 0
    for n in counts:
        out.append(sum(calls[i : i + n]))
        i += n
    return np.asarray(out)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cycles", type=int, default=4000, help="control cycles timed")
    parser.add_argument("--walking", action="store_true", help="walk instead of standing")
    parser.add_argument("--cpu", action="store_true", help="CPU time instead of wall time")
    args = parser.parse_args()
    clock = time.thread_time if args.cpu else time.perf_counter
    if args.cpu:
        site_module.time = _CpuTime  # type: ignore[assignment]
    site = _site(args.walking)
    period_ns = SlaveHrp2.realtime_step_ns
    assert period_ns is not None
    for k in range(WARMUP_CYCLES):
        site.step(k * period_ns, period_ns, [])
        site.ctx.outbox.take()
    calls: dict[str, list[float]] = defaultdict(list)
    counts: dict[str, list[int]] = defaultdict(list)
    targets: dict[str, tuple[Any, str]] = {}  # row name: (owner, its method's name)
    for _, name in PARTS:
        member, _, method = name.rpartition(".")
        owner = getattr(site, member, None) if member else site
        if owner is not None and hasattr(owner, method):
            targets[name] = (owner, method)
    solver = site.stack.generated_solver()
    targets["factorize"] = (solver, "factorize")
    targets["apply"] = (solver, "apply")
    for name, (owner, method) in targets.items():
        setattr(owner, method, _timed(getattr(owner, method), calls[name], clock))
    site.ctx.samples.clear()
    for k in range(WARMUP_CYCLES, WARMUP_CYCLES + args.cycles):
        before = {name: len(calls[name]) for name in targets}
        site.step(k * period_ns, period_ns, [])
        site.ctx.outbox.take()
        for name in targets:
            counts[name].append(len(calls[name]) - before[name])
    samples = {name: np.asarray(v) for name, v in site.ctx.samples.items()}
    mode = "walking" if args.walking else "standing"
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
        if name in targets:
            row(label, _per_cycle(calls[name], counts[name]))
    row("physics step (mj_step_ms, 1 ms)", samples["mj_step_ms"])
    row("whole period (cycle_ms: + collaborator, 5 physics)", samples["cycle_ms"])
    for label, name in (("factorizations", "factorize"), ("applications", "apply")):
        calls_per_cycle = np.asarray(counts[name])
        table.add_row(
            f"solver {label} per cycle",
            "",
            f"{calls_per_cycle.max()}",
            f"{calls_per_cycle.mean():.2f}",
            "",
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
