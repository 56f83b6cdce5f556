"""The walking patterns of tests/support/walk_patterns.py in MuJoCo, with both
pattern generators, held to the bounds: no fall, the measured ZMP at least 1 cm inside
the support polygon, the feet under 1°, the CoM within 2 cm RMS of the plan — and the pattern
covered (slow: run with ``--full``)."""

from __future__ import annotations

import math

import pytest

from tests.support.robot_site import FOOT_TILT_MAX_RAD, GENERATORS, ZMP_MARGIN_MIN_M
from tests.support.walk_patterns import (
    ARC_FORWARD_M,
    ARC_TURN_RAD,
    COM_RMS_MAX_M,
    FORWARD_DISTANCE_M,
    LATERAL_DISTANCE_M,
    PATTERNS,
    QUARTER_TURN_RAD,
    PatternResult,
    run_pattern,
)

DISTANCE_TOLERANCE = 0.1
"""The waist covers the pattern's distance to within this fraction of it."""
RETURN_TOLERANCE_M = 0.2
"""Forward and back, the waist ends this close to its start, m."""
TURN_TOLERANCE_RAD = math.radians(10.0)
"""The waist turns a quarter turn to within this, rad."""


def _assert_pattern_covered(result: PatternResult) -> None:
    x, y = result.end_offset_m
    if result.pattern == "forward-back":
        assert result.reach_m >= (1.0 - DISTANCE_TOLERANCE) * FORWARD_DISTANCE_M
        assert math.hypot(x, y) <= RETURN_TOLERANCE_M
    elif result.pattern == "sideways":
        assert y >= (1.0 - DISTANCE_TOLERANCE) * LATERAL_DISTANCE_M
    else:
        assert abs(result.turn_rad - QUARTER_TURN_RAD) <= TURN_TOLERANCE_RAD
        if result.pattern == "arc":  # the quarter circle's end, (R, R) from the start
            radius = ARC_FORWARD_M / ARC_TURN_RAD
            assert math.hypot(x - radius, y - radius) <= DISTANCE_TOLERANCE * 2 * radius


@pytest.mark.slow
@pytest.mark.parametrize("generator", GENERATORS)
@pytest.mark.parametrize("pattern", PATTERNS)
def test_walk_pattern_within_the_balance_bounds(pattern: str, generator: str) -> None:
    result = run_pattern(pattern, generator)  # type: ignore[arg-type]
    summary = (
        f"{pattern}/{generator}: fell {result.fell}, ZMP margin {result.zmp_margin_min_m:.4f} m, "
        f"tilt {math.degrees(result.foot_tilt_max_rad):.2f}°, CoM RMS "
        f"{result.com_rms_plan_m:.4f} m, {result.achieved()}"
    )
    assert not result.fell, summary
    assert result.zmp_margin_min_m >= ZMP_MARGIN_MIN_M, summary
    assert result.foot_tilt_max_rad < FOOT_TILT_MAX_RAD, summary
    assert result.com_rms_plan_m <= COM_RMS_MAX_M, summary
    _assert_pattern_covered(result)
