"""Tests of the swing-foot trajectory (sides/slave/walking/swing.py)."""

from __future__ import annotations

import numpy as np
import pytest

from sides.slave.walking.footsteps import Footprint
from sides.slave.walking.swing import height_profile, min_jerk, swing_pose

START = Footprint(0.0, 0.095, 0.0, "left", 0.0)
END = Footprint(0.2, 0.1, 0.3, "left", 0.8)
T_LIFT, T_SINGLE, HEIGHT, SOLE = 0.16, 0.64, 0.05, 0.0


def _pose(t: float):
    return swing_pose(START, END, t, T_LIFT, T_SINGLE, HEIGHT, SOLE)


def test_it_lifts_off_and_lands_on_the_footprints_flat_and_at_rest() -> None:
    for t, foot in ((T_LIFT, START), (T_LIFT + T_SINGLE, END)):
        p, yaw, v, yaw_rate = _pose(t)
        assert p == pytest.approx([foot.x_m, foot.y_m, SOLE], abs=1e-12)
        assert yaw == pytest.approx(foot.yaw_rad)
        assert np.abs(v).max() < 1e-12 and abs(yaw_rate) < 1e-12
    p, *_ = _pose(T_LIFT + T_SINGLE / 2)
    assert p[2] == pytest.approx(HEIGHT)  # the peak, half-way
    before, *_ = _pose(0.0)
    after, *_ = _pose(2.0)
    assert before == pytest.approx(_pose(T_LIFT)[0]) and after == pytest.approx(_pose(1.0)[0])


def test_the_velocity_is_the_derivative_of_the_position() -> None:
    h = 1e-6
    for t in np.linspace(T_LIFT + 0.01, T_LIFT + T_SINGLE - 0.01, 9):
        p0, y0, _, _ = _pose(t - h)
        p1, y1, _, _ = _pose(t + h)
        _, _, v, yaw_rate = _pose(t)
        np.testing.assert_allclose(v, (p1 - p0) / (2 * h), atol=1e-6)
        assert yaw_rate == pytest.approx((y1 - y0) / (2 * h), abs=1e-6)


def test_the_profiles_have_zero_slope_at_both_ends() -> None:
    for s in (0.0, 1.0):
        assert min_jerk(s)[1] == 0.0 and height_profile(s)[1] == 0.0
    assert min_jerk(0.5)[0] == pytest.approx(0.5) and height_profile(0.5)[0] == pytest.approx(1.0)


def test_a_non_positive_single_support_is_refused() -> None:
    with pytest.raises(ValueError, match="single_support_s"):
        swing_pose(START, END, 0.0, 0.0, 0.0, HEIGHT)
