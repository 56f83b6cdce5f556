"""Per 5 ms control cycle: the walking pattern generators' cost.

    .venv/bin/python tests/benchmarks/bench_walking.py [--cycles 4000]

Rows: the planner mode (footprint queue, ZMP reference over the 1.6 s preview, one step of
the preview controller, the feet's targets: :meth:`PreviewGenerator.step`) while it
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

from sides.slave.walking import Footprint, PreviewGenerator, WalkingConfig  # noqa: E402
from sides.slave.walking.mpc import CartTableMpc  # noqa: E402
from sides.slave.walking.support import support_schedule  # noqa: E402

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
    """Wall time of each :meth:`PreviewGenerator.step` (with its request)."""
    pg = PreviewGenerator(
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


def mpc_solves(cycles: int) -> tuple[list[float], int]:
    """The QP solve times of the online generator over a walk of 0.2 m steps (standing 1.6 s
    first), re-solved every cycle; and how many QPs were infeasible."""
    config = WalkingConfig()
    double = config.double_support_ratio * config.step_period_s
    width = 0.19
    prints = [
        Footprint(0.0, -width / 2, 0.0, "right", 0.0),
        Footprint(0.0, width / 2, 0.0, "left", config.preview.preview_s - double),
    ]
    side = "right"
    n_steps = max(2, round(cycles * DT_S / config.step_period_s))
    for i in range(n_steps):
        t = prints[-1].t_s + config.step_period_s
        prints.append(
            Footprint((i + 1) * STRIDE_M, width / 2 * (1 if side == "left" else -1), 0.0, side, t)
        )
        side = "left" if side == "right" else "right"
    gen = CartTableMpc(np.array(COM_M[:2]), COM_M[2], GRAVITY_M_S2)
    end_s = cycles * DT_S
    gen.set_supports(
        support_schedule(
            prints, 0.0, config.step_period_s, config.double_support_ratio, end_s + 2.0
        )
    )
    for k in range(cycles):
        gen.step(k * DT_S)
    return list(gen.solve_times_s), gen.infeasible_count


def main() -> int:
    """Run the benchmark; exit status 0 (the numbers are the result)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cycles", type=int, default=4000)
    args = parser.parse_args()
    qp, infeasible = mpc_solves(args.cycles)
    rows = [
        ("planner mode (preview), one cycle", planner_cycles(args.cycles)),
        ("online MPC, one QP solve (DAQP)", qp),
    ]
    print(f"walking pattern generators, {args.cycles} control cycles of {DT_S * 1e3:.0f} ms")
    for label, samples in rows:
        p50, p99 = percentiles_ms(samples)
        print(f"  {label:40s} p50 {p50:.3f} ms   p99 {p99:.3f} ms")
    p99_qp = percentiles_ms(qp)[1]
    verdict = "meets" if p99_qp <= TARGET_QP_P99_MS else "misses"
    print(f"  QP target p99 ≤ {TARGET_QP_P99_MS} ms: {verdict}; infeasible QPs: {infeasible}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
