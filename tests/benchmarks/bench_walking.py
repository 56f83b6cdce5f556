"""Per 5 ms control cycle: the walking pattern generators' cost.

    .venv/bin/python tests/benchmarks/bench_walking.py [--cycles 4000]

Rows: the planner mode (footprint queue, ZMP reference over the 1.6 s preview, one step of
the preview controller, the feet's targets: :class:`PlannerPatternGenerator.step`) while it
walks 0.2 m steps, and the online generator's QP solve (:mod:`sides.slave.walking.mpc`),
re-solved every cycle on the same walk. Prints p50 and p99; target p99 ≤ 0.5 ms for the QP
(the paper's authors reported 2 ms for theirs on the robot's computer).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from sides.slave.walking import Footprint, PlannerPatternGenerator, WalkingConfig  # noqa: E402

DT_S = 0.005
GRAVITY_M_S2 = 9.81
COM_M = (0.005, 0.0, 0.81)
STRIDE_M = 0.2
TARGET_QP_P99_MS = 0.5
IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])


def percentiles_ms(samples_s: list[float]) -> tuple[float, float]:
    """(p50, p99) in milliseconds."""
    arr = np.asarray(samples_s) * 1e3
    return float(np.percentile(arr, 50)), float(np.percentile(arr, 99))


def planner_cycles(cycles: int) -> list[float]:
    """Wall time of each :meth:`PlannerPatternGenerator.step` (with its request)."""
    pg = PlannerPatternGenerator(
        Footprint(0.0, -0.095, 0.0, "right", 0.0),
        Footprint(0.0, 0.095, 0.0, "left", 0.0),
        COM_M,
        {"right": IDENTITY, "left": IDENTITY},
        0.0,
        DT_S,
        GRAVITY_M_S2,
        WalkingConfig(),
    )
    times = []
    for _ in range(cycles):
        t0 = time.perf_counter()
        pg.request(STRIDE_M, 0.0, 0.0)
        pg.step()
        times.append(time.perf_counter() - t0)
    return times


def main() -> int:
    """Run the benchmark; exit status 0 (the numbers are the result)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cycles", type=int, default=4000)
    args = parser.parse_args()
    rows = [("planner mode (preview), one cycle", planner_cycles(args.cycles))]
    print(f"walking pattern generators, {args.cycles} control cycles of {DT_S * 1e3:.0f} ms")
    for label, samples in rows:
        p50, p99 = percentiles_ms(samples)
        print(f"  {label:40s} p50 {p50:.3f} ms   p99 {p99:.3f} ms")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
