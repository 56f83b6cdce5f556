"""Tests of the CoM estimator (sides/slave/walking/estimator.py): encoders, IMU, leg odometry."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from sides.geometry import Pose
from sides.slave.robot import HumanoidModel
from sides.slave.walking.estimator import ComEstimator, loaded_foot, sensed_to_controller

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


def test_the_sensed_world_maps_onto_the_controllers_by_the_loaded_sole() -> None:
    """The robot slipped 4 cm back and turned 3° in the simulator; the controller still has it
    where it was. A puts the loaded sole on the controller's and keeps a point's place
    relative to that sole (a ZMP 5 cm ahead of the sole stays 5 cm ahead of it)."""
    robot = HumanoidModel()
    controller = robot.make_data()
    sensed = robot.make_data()
    sensed.qpos[0] -= 0.04
    yaw = np.radians(3.0)
    sensed.qpos[3:7] = [np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)]
    mujoco.mj_forward(robot.model, sensed)
    foot = loaded_foot(robot, sensed)
    assert foot in ("right", "left")
    anchor = sensed_to_controller(robot, sensed, controller, foot)
    site = robot.feet[foot].sole_site_id
    np.testing.assert_allclose(
        anchor.transform_point(sensed.site_xpos[site])[:2],
        controller.site_xpos[site][:2],
        atol=1e-9,
    )
    ahead = sensed.site_xpos[site] + 0.05 * sensed.site_xmat[site].reshape(3, 3)[:, 0]
    expected = controller.site_xpos[site] + 0.05 * controller.site_xmat[site].reshape(3, 3)[:, 0]
    np.testing.assert_allclose(anchor.transform_point(ahead)[:2], expected[:2], atol=1e-6)
    assert anchor.yaw_rad == pytest.approx(-yaw, abs=1e-6)


def _planar_pose(data: mujoco.MjData, site: int) -> Pose:
    """The site on the floor: (x, y) and the heading of its x axis, as a pose."""
    r = data.site_xmat[site].reshape(3, 3)
    x, y = data.site_xpos[site][:2]
    return Pose.from_planar(float(x), float(y), float(np.arctan2(r[1, 0], r[0, 0])))


def test_the_closed_form_map_is_the_composition_of_the_soles_poses() -> None:
    """A = X_c · X_s⁻¹ in closed form (Δψ, p_c − R(Δψ) p_s) is the composition of the two
    planar poses, to round-off, for slips and turns of either sign."""
    robot = HumanoidModel()
    rng = np.random.default_rng(5)
    for _ in range(20):
        controller, sensed = robot.make_data(), robot.make_data()
        for data in (controller, sensed):
            yaw = rng.uniform(-3.0, 3.0)
            data.qpos[:2] += rng.uniform(-1.0, 1.0, 2)
            data.qpos[3:7] = [np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)]
            mujoco.mj_forward(robot.model, data)
        foot = loaded_foot(robot, sensed)
        site = robot.feet[foot].sole_site_id

        composed = _planar_pose(controller, site) @ _planar_pose(sensed, site).inverse()
        anchor = sensed_to_controller(robot, sensed, controller, foot)
        assert anchor.isclose(composed, atol_m=1e-12, atol_rad=1e-12)
        np.testing.assert_allclose(anchor.rotation, composed.rotation, rtol=0.0, atol=1e-14)
