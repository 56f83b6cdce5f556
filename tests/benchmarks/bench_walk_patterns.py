"""Walking patterns in MuJoCo with both pattern generators; prints one table row per run.

    .venv/bin/python tests/benchmarks/bench_walk_patterns.py
        [--patterns forward-back sideways turn arc] [--generators preview mpc]
        [--second-stage]

The patterns, the method and the measures are ``tests/support/walk_patterns.py`` (its module
docstring); each row is one run's measures, in cm and degrees, and whether it met the bounds
(the ``bounds`` column: no fall, ZMP margin ≥ 1 cm, feet < 1°, CoM within 2 cm RMS of the
plan; ``tests/test_walk_patterns.py`` asserts them).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from sides.slave.walking import PreviewConfig, WalkingConfig  # noqa: E402
from tests.support.robot_site import FOOT_TILT_MAX_RAD, GENERATORS, ZMP_MARGIN_MIN_M  # noqa: E402
from tests.support.walk_patterns import (  # noqa: E402
    COM_RMS_MAX_M,
    MAX_SIM_S,
    PATTERNS,
    PatternResult,
    run_pattern,
)

HEADER = (
    f"{'pattern':13s} {'generator':9s} {'fell':5s} {'zmp_min_cm':>10s} {'tilt_deg':>8s} "
    f"{'com_plan_cm':>11s} {'com_target_cm':>13s} {'drift_cm':>8s} {'qp_inf':>6s} {'bounds':6s} "
    f"{'achieved':36s} {'sim_s':>6s} {'wall_s':>6s}"
)


def row(result: PatternResult) -> str:
    """One table row of ``result`` (cm and degrees, as the header)."""
    return (
        f"{result.pattern:13s} {result.generator:9s} {'YES' if result.fell else 'no':5s} "
        f"{result.zmp_margin_min_m * 100:10.2f} {math.degrees(result.foot_tilt_max_rad):8.3f} "
        f"{result.com_rms_plan_m * 100:11.2f} {result.com_rms_target_m * 100:13.2f} "
        f"{result.feet_drift_m * 100:8.2f} "
        f"{result.infeasible_qps:6d} {'met' if result.bounds_met else 'MISSED':6s} "
        f"{result.achieved():36s} {result.sim_s:6.1f} {result.wall_s:6.1f}"
    )


def main() -> int:
    """Run the chosen patterns with the chosen generators; exit 0 (the table is the result)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--patterns", nargs="+", choices=PATTERNS, default=list(PATTERNS))
    parser.add_argument("--generators", nargs="+", choices=GENERATORS, default=list(GENERATORS))
    parser.add_argument("--max-sim-s", type=float, default=MAX_SIM_S, help="per run, s")
    parser.add_argument(
        "--second-stage",
        action="store_true",
        help="the preview control with the paper's second stage (walking.preview.second_stage)",
    )
    args = parser.parse_args()
    walking = WalkingConfig(preview=PreviewConfig(second_stage=True)) if args.second_stage else None
    print(
        f"bounds: no fall, ZMP margin >= {ZMP_MARGIN_MIN_M * 100:.0f} cm, feet < "
        f"{math.degrees(FOOT_TILT_MAX_RAD):.0f}°, CoM <= {COM_RMS_MAX_M * 100:.0f} cm RMS "
        "of the plan"
    )
    print(HEADER, flush=True)
    for pattern in args.patterns:
        for generator in args.generators:
            result = run_pattern(pattern, generator, args.max_sim_s, walking)
            print(row(result), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
