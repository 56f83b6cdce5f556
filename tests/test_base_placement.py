"""The geometric base placement of Fig. 4 and the base's PD controller (pure geometry).

The check against manipulabilities from the MJCF model's Jacobians lives in
``tests/test_mhi_base_placement.py``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from sides.geometry import wrap_angle
from sides.master.base_placement import (
    BaseController,
    BaseGains,
    BaseLimits,
    PlacementGeometry,
    optimal_base_pose,
)

GEOMETRY = PlacementGeometry(d_p_m=0.6, n_p_m=0.1, r_opt_m=0.45)


def _shoulders(place: np.ndarray, g: PlacementGeometry) -> tuple[np.ndarray, np.ndarray]:
    """World (x, y) of the right and left shoulders of a base at (x, y, yaw)."""
    c, yaw = place[:2], place[2]
    forward = np.array([math.cos(yaw), math.sin(yaw)])
    right = np.array([math.sin(yaw), -math.cos(yaw)])
    line = c + g.n_p_m * forward
    return line + g.d_p_m / 2 * right, line - g.d_p_m / 2 * right


def _in_base(v: np.ndarray, yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([c * v[0] + s * v[1], -s * v[0] + c * v[1]])


def test_operator_facing_x_gives_a_base_facing_x() -> None:
    p = optimal_base_pose(np.array([0.8, 0.3, 1.0]), np.array([0.8, -0.3, 1.0]), GEOMETRY, 0.0)
    assert p.case == "nominal"
    assert p.yaw_rad == pytest.approx(0.0)
    assert p.y_m == pytest.approx(0.0)
    h = math.sqrt(GEOMETRY.r_opt_m**2 - ((0.6 - GEOMETRY.d_p_m) / 2) ** 2)
    assert p.x_m == pytest.approx(0.8 - GEOMETRY.n_p_m - h)


@pytest.mark.parametrize("seed", range(20))
def test_both_handles_on_their_circles_with_mirrored_first_joints(seed: int) -> None:
    rng = np.random.default_rng(seed)
    mid = rng.uniform(-3, 3, size=2)
    heading = rng.uniform(-math.pi, math.pi)
    gap = rng.uniform(0.2, 1.3)
    right_dir = np.array([math.sin(heading), -math.cos(heading)])
    xr, xl = mid + gap / 2 * right_dir, mid - gap / 2 * right_dir
    p = optimal_base_pose(xl, xr, GEOMETRY, current_yaw_rad=rng.uniform(-math.pi, math.pi))
    assert p.case == "nominal"
    assert wrap_angle(p.yaw_rad - heading) == pytest.approx(0.0, abs=1e-9)
    sr, sl = _shoulders(p.as_array(), GEOMETRY)
    assert np.linalg.norm(xr - sr) == pytest.approx(GEOMETRY.r_opt_m)
    assert np.linalg.norm(xl - sl) == pytest.approx(GEOMETRY.r_opt_m)
    # Mirror symmetry in the base frame: equal first-joint angles (their distance to the
    # limits is the same on both sides).
    vr, vl = _in_base(xr - sr, p.yaw_rad), _in_base(xl - sl, p.yaw_rad)
    assert vr[0] == pytest.approx(vl[0]) and vr[1] == pytest.approx(-vl[1])
    assert vr[0] > 0  # handles in front of the shoulders


def test_handles_too_far_apart_put_the_shoulders_on_their_line() -> None:
    p = optimal_base_pose(np.array([0.0, 1.0]), np.array([0.0, -1.0]), GEOMETRY, 0.0)
    assert p.case == "too_far"
    sr, _ = _shoulders(p.as_array(), GEOMETRY)
    assert sr[0] == pytest.approx(0.0)  # on the handles' line: as near as they get


def test_handles_crossed_too_close_are_flagged() -> None:
    g = PlacementGeometry(d_p_m=1.2, n_p_m=0.1, r_opt_m=0.3)
    p = optimal_base_pose(np.array([0.0, 0.02]), np.array([0.0, -0.02]), g, 0.0)
    assert p.case == "too_close"
    assert math.isfinite(p.x_m) and math.isfinite(p.yaw_rad)


def test_coincident_handles_keep_the_current_heading() -> None:
    p = optimal_base_pose(np.array([1.0, 1.0]), np.array([1.0, 1.0]), GEOMETRY, 0.7)
    assert p.case == "coincident"
    assert p.yaw_rad == pytest.approx(0.7)


def test_closer_than_d_p_but_within_reach_is_nominal() -> None:
    p = optimal_base_pose(np.array([0.5, 0.1]), np.array([0.5, -0.1]), GEOMETRY, 0.0)
    assert p.case == "nominal"
    sr, _ = _shoulders(p.as_array(), GEOMETRY)
    assert np.linalg.norm(np.array([0.5, -0.1]) - sr) == pytest.approx(GEOMETRY.r_opt_m)


LIMITS = BaseLimits(
    max_speed_m_s=0.5, max_accel_m_s2=1.0, max_yaw_rate_rad_s=1.0, max_yaw_accel_rad_s2=2.0
)
GAINS = BaseGains(kp_per_s=2.0, kd=0.5, kp_yaw_per_s=2.0, kd_yaw=0.5)


def _drive(target: np.ndarray, start: np.ndarray, steps: int, h: float) -> list[np.ndarray]:
    ctl = BaseController(GAINS, LIMITS)
    pose, vel = start.astype(float), np.zeros(3)
    out = []
    for _ in range(steps):
        cmd = ctl.command(pose, vel, target, h)
        out.append(cmd)
        vel = cmd
        pose = pose + h * cmd
    out.append(pose)
    return out


def test_base_controller_respects_limits_and_arrives() -> None:
    h = 0.001
    run = _drive(np.array([2.0, -1.0, 1.5]), np.zeros(3), 10_000, h)
    cmds, final = np.array(run[:-1]), run[-1]
    assert np.all(np.hypot(cmds[:, 0], cmds[:, 1]) <= LIMITS.max_speed_m_s + 1e-12)
    assert np.all(np.abs(cmds[:, 2]) <= LIMITS.max_yaw_rate_rad_s + 1e-12)
    acc = np.diff(cmds, axis=0) / h
    assert np.all(np.hypot(acc[:, 0], acc[:, 1]) <= LIMITS.max_accel_m_s2 * (1 + 1e-9))
    assert np.all(np.abs(acc[:, 2]) <= LIMITS.max_yaw_accel_rad_s2 * (1 + 1e-9))
    assert np.allclose(final, [2.0, -1.0, 1.5], atol=1e-3)


def test_base_controller_turns_the_short_way_round() -> None:
    run = _drive(
        np.array([0.0, 0.0, math.radians(179)]), np.array([0, 0, math.radians(-179)]), 50, 0.01
    )
    assert run[0][2] < 0  # from −179° to 179°: 2° clockwise, not 358° the other way
