"""Push recovery and top walking speed of the two pattern generators; prints two tables.

    .venv/bin/python tests/benchmarks/bench_push.py [--generators preview mpc]
        [--directions x y] [--conditions walking standing] [--iterations 6]
        [--upper-N 600] [--skip-push] [--skip-speed] [--lengths 0.1 0.15 0.2 0.25]
        [--mpc-periods 0.8 0.6 0.5 0.4]

The method, its settings and the harness are ``tests/support/push.py`` (its module
docstring). The push table gives, per generator, direction and condition, the largest push
survived (bisection on the force between 0 and ``--upper-N``, ``--iterations`` steps), its
impulse (force × duration) and the smallest push that fell the robot; the speed table every
walk tried, with its nominal and measured speeds, and then each generator's best measured
speed of a walk that counts.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from tests.support.push import (  # noqa: E402
    CONDITIONS,
    DEFAULT_ITERATIONS,
    DEFAULT_UPPER_N,
    DIRECTIONS,
    MPC_STEP_PERIODS_S,
    PRODUCT,
    PUSH_BODY,
    PUSH_DURATION_S,
    PUSH_SWING,
    PUSH_WISH_M,
    SPEED_STEPS,
    STANDING_PUSH_S,
    STEP_LENGTHS_M,
    SURVIVE_AFTER_S,
    VARIANTS,
    Condition,
    Direction,
    Variant,
    WalkOutcome,
    best_speed,
    largest_push,
)
from tests.support.robot_site import (  # noqa: E402
    FOOT_TILT_MAX_RAD,
    GENERATORS,
    ZMP_MARGIN_MIN_M,
    Generator,
)


def push_table(
    generators: Sequence[Generator],
    directions: Sequence[Direction],
    conditions: Sequence[Condition],
    upper_n: float,
    iterations: int,
    variant: Variant = PRODUCT,
) -> Table:
    """The largest pushes survived."""
    table = Table(
        title=f"largest push survived: {PUSH_BODY} body, {PUSH_DURATION_S:.2f} s, no fall "
        f"{SURVIVE_AFTER_S:.0f} s after (walking: {PUSH_WISH_M} m steps, mid single support of "
        f"step {PUSH_SWING}; standing: at {STANDING_PUSH_S} s); mpc: {variant.label()}"
    )
    for col in ("generator", "direction", "condition", "force N", "impulse N·s", "fell at N"):
        table.add_column(col, justify="right" if "N" in col else "left")
    table.add_column("infeasible QPs", justify="right")
    for condition in conditions:
        for direction in directions:
            for generator in generators:
                began = time.perf_counter()
                result = largest_push(generator, direction, condition, upper_n, iterations, variant)
                table.add_row(
                    generator,
                    f"+{direction}",
                    condition,
                    f"{result.survived_n:.0f}",
                    f"{result.impulse_n_s:.1f}",
                    f"{result.failed_n:.0f}",
                    str(result.infeasible),
                )
                print(
                    f"  {generator} +{direction} {condition}: {result.survived_n:.0f} N "
                    f"(fell at {result.failed_n:.0f} N), {time.perf_counter() - began:.0f} s",
                    flush=True,
                )
    return table


def speed_table(
    generators: Sequence[Generator],
    lengths: Sequence[float],
    mpc_periods: Sequence[float],
    variant: Variant = PRODUCT,
) -> tuple[Table, dict[Generator, float]]:
    """Every walk tried, and each generator's best measured speed."""
    table = Table(
        title=f"forward walks of {SPEED_STEPS} steps (counts: no fall, ZMP margin ≥ "
        f"{ZMP_MARGIN_MIN_M * 100:.0f} cm, feet < {np.degrees(FOOT_TILT_MAX_RAD):.0f}°)"
    )
    columns = ("generator", "period s", "wish m", "nominal m/s", "waist m/s", "stride m", "fell")
    for col in (*columns, "margin cm", "tilt °", "infeasible QPs", "counts"):
        table.add_column(col, justify="left" if col == "generator" else "right")
    best: dict[Generator, float] = {}
    for generator in generators:

        def row(period: float, length: float, o: WalkOutcome, g: Generator = generator) -> None:
            cells = (
                g,
                f"{period:.2f}",
                f"{length:.2f}",
                f"{length / period:.3f}",
                f"{o.waist_speed_m_s:.3f}",
                f"{o.waist_speed_m_s * period:.3f}",
                "yes" if o.fell else "no",
                f"{o.margin_m * 100:.2f}",
                f"{np.degrees(o.tilt_rad):.2f}",
                str(o.infeasible),
                "yes" if o.counts else "no",
            )
            table.add_row(*cells)
            print("  " + "  ".join(cells), flush=True)

        best[generator] = best_speed(generator, lengths, mpc_periods, row, variant)
    return table, best


def main() -> int:
    """Run the benchmark; exit status 0 (the numbers are the result)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--generators", nargs="+", choices=GENERATORS, default=list(GENERATORS))
    parser.add_argument("--directions", nargs="+", choices=DIRECTIONS, default=list(DIRECTIONS))
    parser.add_argument("--conditions", nargs="+", choices=CONDITIONS, default=list(CONDITIONS))
    parser.add_argument("--upper-N", type=float, default=DEFAULT_UPPER_N, dest="upper_n")
    parser.add_argument(
        "--variant",
        choices=sorted(VARIANTS),
        default="product",
        help="the online generator's settings (diagnosis; the preview ignores them)",
    )
    parser.add_argument("--iterations", type=int, default=DEFAULT_ITERATIONS)
    parser.add_argument("--lengths", nargs="+", type=float, default=list(STEP_LENGTHS_M))
    parser.add_argument("--mpc-periods", nargs="+", type=float, default=list(MPC_STEP_PERIODS_S))
    parser.add_argument("--skip-push", action="store_true", help="no push bisection")
    parser.add_argument("--skip-speed", action="store_true", help="no speed runs")
    args = parser.parse_args()
    console = Console()
    if not args.skip_push:
        table = push_table(
            args.generators,
            args.directions,
            args.conditions,
            args.upper_n,
            args.iterations,
            VARIANTS[args.variant],
        )
        console.print(table)
    if not args.skip_speed:
        table, best = speed_table(
            args.generators, args.lengths, args.mpc_periods, VARIANTS[args.variant]
        )
        console.print(table)
        for generator, speed in best.items():
            console.print(f"best speed within the bounds, {generator}: {speed:.3f} m/s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
