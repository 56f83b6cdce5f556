"""Tests of the CoM estimator (sides/slave/walking/estimator.py): encoders, IMU, leg odometry."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from sides.slave.robot import HumanoidModel
from sides.slave.walking.estimator import ComEstimator

DT_S = 0.005


def _soles(robot: HumanoidModel, data: mujoco.MjData) -> dict:
    return {f: data.site_xpos[robot.feet[f].sole_site_id].copy() for f in ("right", "left")}


def test_standing_the_estimate_is_the_true_com() -> None:
    """Soles on their planted positions: ĉ equals the physics' CoM to 1e-9 m."""
    robot = HumanoidModel()
    data = robot.make_data()
    estimate, velocity = ComEstimator(robot, DT_S).update(data, _soles(robot, data))
    np.testing.assert_allclose(estimate, data.subtree_com[robot.waist_body_id], atol=1e-9)
    assert np.all(velocity == 0.0)


def test_the_estimate_follows_the_planted_foot_not_the_simulators_base() -> None:
    """The robot's base moved 0.3 m in the simulator while the soles are said to be planted
    where they were: leg odometry puts the CoM over the planted soles (the estimator never
    reads the free joint's position)."""
    robot = HumanoidModel()
    data = robot.make_data()
    soles = _soles(robot, data)
    truth = data.subtree_com[robot.waist_body_id].copy()
    data.qpos[0] += 0.3
    mujoco.mj_forward(robot.model, data)
    estimate, _ = ComEstimator(robot, DT_S).update(data, soles)
    np.testing.assert_allclose(estimate, truth, atol=1e-9)


def test_the_velocity_converges_to_the_motion_of_the_planted_feet() -> None:
    """Planted soles moving at 0.2 m/s in x (the robot carried along): the filtered
    difference converges to 0.2 m/s."""
    robot = HumanoidModel()
    data = robot.make_data()
    soles = _soles(robot, data)
    estimator = ComEstimator(robot, DT_S)
    for k in range(100):  # 0.5 s, 25 filter time constants
        moved = {f: p + np.array([0.2 * k * DT_S, 0.0, 0.0]) for f, p in soles.items()}
        _, velocity = estimator.update(data, moved)
    assert velocity[0] == pytest.approx(0.2, rel=1e-6) and abs(velocity[1]) < 1e-9


def test_a_bad_period_is_refused() -> None:
    with pytest.raises(ValueError, match="dt_s"):
        ComEstimator(HumanoidModel(), 0.0)
