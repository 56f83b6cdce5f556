"""The HRP-2-class humanoid (sides/slave/model/hrp2.xml) and its helpers (sides/slave/robot.py,
sensors.py, soles.py).

Checks the names, the 30 actuated DOF, the mass, the half-sitting keyframe (waist and CoM
heights, soles on the floor, feet spacing), standing for 10 s on the position servos (no fall,
ZMP inside the support polygon, feet flat), the ZMP from the ankle sensors against the CoM at
rest, the wrist sensors against a known force at the hand, and a head camera rendering.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import textwrap

import mujoco
import numpy as np
import pytest

from sides.slave.robot import ACTUATED_DOF, FEET, HANDS, HRP2_XML, LIMB_JOINTS, HumanoidModel, com
from sides.slave.sensors import foot_cop, hand_wrench, zmp_from_ankle_sensors
from sides.slave.soles import (
    foot_tilt_rad,
    sole_corners,
    sole_in_contact,
    support_margin_m,
    support_polygon,
)

SITES = ("rwrist_ft", "lwrist_ft", "rankle_ft", "lankle_ft", "rhand", "lhand", "rsole", "lsole")
SITES += ("waist", "head")
SENSORS = {
    "rwrist_force": mujoco.mjtSensor.mjSENS_FORCE,
    "rwrist_torque": mujoco.mjtSensor.mjSENS_TORQUE,
    "lwrist_force": mujoco.mjtSensor.mjSENS_FORCE,
    "lwrist_torque": mujoco.mjtSensor.mjSENS_TORQUE,
    "rankle_force": mujoco.mjtSensor.mjSENS_FORCE,
    "rankle_torque": mujoco.mjtSensor.mjSENS_TORQUE,
    "lankle_force": mujoco.mjtSensor.mjSENS_FORCE,
    "lankle_torque": mujoco.mjtSensor.mjSENS_TORQUE,
    "waist_accel": mujoco.mjtSensor.mjSENS_ACCELEROMETER,
    "waist_gyro": mujoco.mjtSensor.mjSENS_GYRO,
    "waist_quat": mujoco.mjtSensor.mjSENS_FRAMEQUAT,
}
SENSOR_SITE = {
    "rwrist": "rwrist_ft",
    "lwrist": "lwrist_ft",
    "rankle": "rankle_ft",
    "lankle": "lankle_ft",
    "waist": "waist",
}
CAMERA_FOVY_DEG = 30.0
CAMERA_BASELINE_M = 0.06

MASS_RANGE_KG = (55.0, 61.0)
WAIST_HEIGHT_RANGE_M = (0.60, 0.70)
COM_HEIGHT_RANGE_M = (0.78, 0.84)
MAX_PENETRATION_M = 2e-3
FEET_SPACING_M = 0.19
FEET_SPACING_TOL_M = 5e-3
STAND_S = 10.0
MAX_WAIST_DROP_M = 0.02
MIN_ZMP_MARGIN_M = 0.01
MAX_FOOT_TILT_RAD = math.radians(1.0)
ZMP_COM_TOL_M = 0.01
SETTLE_S = 1.0
HAND_SETTLE_S = 2.0
WRENCH_REL_TOL = 0.02
STATIC_QACC = 0.05  # rad/s² (and m/s²): "at rest"


@pytest.fixture(scope="module")
def robot() -> HumanoidModel:
    return HumanoidModel()


def steps(robot: HumanoidModel, seconds: float) -> int:
    return round(seconds / robot.model.opt.timestep)


def settle(robot: HumanoidModel, data: mujoco.MjData, seconds: float) -> None:
    """Step with the servos holding their current targets (the keyframe's ``ctrl``)."""
    for _ in range(steps(robot, seconds)):
        mujoco.mj_step(robot.model, data)
    mujoco.mj_forward(robot.model, data)


def min_contact_dist_m(data: mujoco.MjData) -> float:
    return float(min((data.contact.dist[: data.ncon]), default=0.0))


# ----------------------------------------------------------------------------- structure


def test_loads_from_the_tree():
    assert HRP2_XML.is_file()
    m = mujoco.MjModel.from_xml_path(str(HRP2_XML))
    assert m.opt.timestep == pytest.approx(1e-3)
    assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST


def test_every_named_element_exists(robot):
    m, obj = robot.model, mujoco.mjtObj
    for limb, joints in LIMB_JOINTS.items():
        for name in joints:
            jid = mujoco.mj_name2id(m, obj.mjOBJ_JOINT, name)
            aid = mujoco.mj_name2id(m, obj.mjOBJ_ACTUATOR, name)
            assert jid >= 0 and aid >= 0, name
            assert m.actuator_trnid[aid, 0] == jid
            body = name.replace("JOINT", "LINK")
            assert m.jnt_bodyid[jid] == mujoco.mj_name2id(m, obj.mjOBJ_BODY, body), (limb, body)
    for site in SITES:
        assert mujoco.mj_name2id(m, obj.mjOBJ_SITE, site) >= 0, site
    for name, kind in SENSORS.items():
        sid = mujoco.mj_name2id(m, obj.mjOBJ_SENSOR, name)
        assert sid >= 0 and m.sensor_type[sid] == kind, name
        site = SENSOR_SITE[name.rsplit("_", 1)[0]]
        assert m.sensor_objid[sid] == mujoco.mj_name2id(m, obj.mjOBJ_SITE, site), name
    for name in ("rsole", "lsole", "floor"):
        assert mujoco.mj_name2id(m, obj.mjOBJ_GEOM, name) >= 0, name
    assert mujoco.mj_name2id(m, obj.mjOBJ_BODY, "WAIST") >= 0
    # The F/T sites sit between the limb and its end: on the palm and on the foot body.
    for side in HANDS:
        idx = robot.hands[side]
        assert m.site_bodyid[idx.ft_site_id] == idx.body_id
        assert m.site_bodyid[idx.grasp_site_id] == idx.body_id
        wrist_pitch = robot.limbs[f"{side[0].upper()}ARM"].joint_ids[-1]
        assert m.jnt_bodyid[wrist_pitch] == idx.body_id
        assert m.body_parentid[m.jnt_bodyid[idx.gripper.joint_ids[0]]] == idx.body_id
    for side in FEET:
        idx = robot.feet[side]
        assert m.site_bodyid[idx.ft_site_id] == idx.body_id
        assert m.geom_bodyid[idx.sole_geom_id] == idx.body_id


def test_thirty_position_servos_on_a_free_floating_waist(robot):
    m = robot.model
    assert m.nu == ACTUATED_DOF == 30
    assert m.nv == ACTUATED_DOF + 6 and m.nq == ACTUATED_DOF + 7
    assert m.jnt_type[0] == mujoco.mjtJoint.mjJNT_FREE
    assert m.jnt_bodyid[0] == robot.waist_body_id
    assert sorted(robot.actuator_ids.tolist()) == list(range(m.nu))
    for aid in range(m.nu):
        jid = m.actuator_trnid[aid, 0]
        dof = m.jnt_dofadr[jid]
        assert m.jnt_type[jid] == mujoco.mjtJoint.mjJNT_HINGE
        # A position servo: force = kp (ctrl − q) − kv q̇, clamped.
        kp = m.actuator_gainprm[aid, 0]
        assert kp > 0 and m.actuator_biasprm[aid, 1] == -kp and m.actuator_biasprm[aid, 2] < 0
        assert m.jnt_limited[jid] and m.actuator_ctrllimited[aid] and m.actuator_forcelimited[aid]
        np.testing.assert_allclose(m.actuator_ctrlrange[aid], m.jnt_range[jid])
        assert m.dof_armature[dof] > 0


def test_contacts_only_between_soles_and_floor(robot):
    """No robot geom has a contype bit, so the robot never collides with itself."""
    m = robot.model
    robot_geoms = [g for g in range(m.ngeom) if m.geom_bodyid[g] != 0]
    assert all(m.geom_contype[g] == 0 for g in robot_geoms)
    colliding = {
        g for g in robot_geoms if m.geom_conaffinity[g] & m.geom_contype[robot.floor_geom_id]
    }
    assert colliding == {robot.feet[s].sole_geom_id for s in FEET}
    for side in FEET:
        size = 2 * robot.feet[side].sole_half_size_m[:2]
        np.testing.assert_allclose(size, [0.2172, 0.138])


def test_total_mass(robot):
    assert MASS_RANGE_KG[0] <= robot.total_mass_kg <= MASS_RANGE_KG[1]
    assert robot.total_mass_kg == pytest.approx(float(np.sum(robot.model.body_mass)))


def test_cameras_narrow_forward_and_apart(robot):
    m = robot.model
    d = robot.make_data()
    left, right = (robot.camera_ids[n] for n in ("cam_left", "cam_right"))
    for cam in (left, right):
        assert m.cam_fovy[cam] == pytest.approx(CAMERA_FOVY_DEG)
        view = -d.cam_xmat[cam].reshape(3, 3)[:, 2]  # a camera looks along its −z
        np.testing.assert_allclose(view, [1.0, 0.0, 0.0], atol=1e-9)
    baseline = d.cam_xpos[left] - d.cam_xpos[right]
    np.testing.assert_allclose(baseline, [0.0, CAMERA_BASELINE_M, 0.0], atol=1e-9)


# ----------------------------------------------------------------------------- half sitting


def test_half_sitting_keyframe(robot):
    d = robot.make_data()
    waist_z = d.xpos[robot.waist_body_id][2]
    assert WAIST_HEIGHT_RANGE_M[0] <= waist_z <= WAIST_HEIGHT_RANGE_M[1]
    c = com(robot, d)
    assert COM_HEIGHT_RANGE_M[0] <= c[2] <= COM_HEIGHT_RANGE_M[1]
    for foot in FEET:
        assert abs(d.site_xpos[robot.feet[foot].sole_site_id][2]) < MAX_PENETRATION_M
        assert np.all(np.abs(sole_corners(robot, d, foot)[:, 2]) < MAX_PENETRATION_M)
        assert foot_tilt_rad(robot, d, foot) < 1e-5
    spacing = (
        d.site_xpos[robot.feet["left"].sole_site_id] - d.site_xpos[robot.feet["right"].sole_site_id]
    )
    assert abs(spacing[1] - FEET_SPACING_M) <= FEET_SPACING_TOL_M
    assert abs(spacing[0]) < 1e-9
    # The servo targets are the keyframe's joint angles.
    for limb in robot.limbs.values():
        np.testing.assert_allclose(robot.ctrl_half_sitting[limb.actuator_ids], limb.q_half_sitting)
    # After settling on the floor, the soles sink less than 2 mm.
    settle(robot, d, SETTLE_S)
    assert all(sole_in_contact(robot, d, foot) for foot in FEET)
    assert -MAX_PENETRATION_M < min_contact_dist_m(d) <= 0.0
    assert COM_HEIGHT_RANGE_M[0] <= com(robot, d)[2] <= COM_HEIGHT_RANGE_M[1]


def test_stands_ten_seconds_on_the_servos(robot):
    m, d = robot.model, robot.make_data()
    z0 = d.xpos[robot.waist_body_id][2]
    worst_margin, worst_tilt, worst_drop = math.inf, 0.0, 0.0
    for _ in range(steps(robot, STAND_S)):
        mujoco.mj_step(m, d)
        worst_drop = max(worst_drop, abs(d.xpos[robot.waist_body_id][2] - z0))
        worst_tilt = max(worst_tilt, *(foot_tilt_rad(robot, d, f) for f in FEET))
        poly = support_polygon(robot, d)
        worst_margin = min(worst_margin, support_margin_m(poly, zmp_from_ankle_sensors(robot, d)))
    assert worst_drop < MAX_WAIST_DROP_M
    assert worst_tilt < MAX_FOOT_TILT_RAD
    assert worst_margin >= MIN_ZMP_MARGIN_M
    assert np.max(np.abs(d.qvel)) < 1e-3


def test_support_polygon_is_the_hull_of_both_soles(robot):
    d = robot.make_data()
    settle(robot, d, SETTLE_S)
    poly = support_polygon(robot, d)
    a, b, _ = robot.feet["right"].sole_half_size_m
    y_out = FEET_SPACING_M / 2 + b
    assert len(poly) == 4
    np.testing.assert_allclose(np.sort(np.abs(poly), axis=0), [[a, y_out]] * 4, atol=1e-4)
    # The vertices are soles' corners themselves, from the lexicographically smallest one.
    corners = {tuple(c) for foot in FEET for c in sole_corners(robot, d, foot)[:, :2]}
    assert all(tuple(v) in corners for v in poly)
    assert tuple(poly[0]) == min(tuple(v) for v in poly)
    # Counter-clockwise: positive area.
    area = 0.5 * np.sum(poly[:, 0] * np.roll(poly[:, 1], -1) - np.roll(poly[:, 0], -1) * poly[:, 1])
    assert area == pytest.approx(2 * a * 2 * y_out, rel=1e-3)
    assert support_margin_m(poly, [0.0, 0.0]) == pytest.approx(a, abs=1e-4)
    assert support_margin_m(poly, [a + 0.05, 0.0]) < 0.0
    # Lifted off the floor: no support at all.
    d.qpos[2] += 0.05
    mujoco.mj_forward(robot.model, d)
    assert len(support_polygon(robot, d)) == 0


def test_zmp_equals_com_projection_at_rest(robot):
    d = robot.make_data()
    settle(robot, d, SETTLE_S)
    assert np.max(np.abs(d.qacc)) < STATIC_QACC
    zmp = np.array(zmp_from_ankle_sensors(robot, d))
    assert np.linalg.norm(zmp - com(robot, d)[:2]) < ZMP_COM_TOL_M
    # Each foot carries about half the weight and its CoP lies under its sole.
    weight = robot.total_mass_kg * -robot.model.opt.gravity[2]
    loads = []
    for foot in FEET:
        p, fz = foot_cop(robot, d, foot)
        loads.append(fz)
        sole = d.site_xpos[robot.feet[foot].sole_site_id][:2]
        assert np.all(np.abs(p - sole) < robot.feet[foot].sole_half_size_m[:2])
    assert sum(loads) == pytest.approx(weight, rel=1e-3)


@pytest.mark.parametrize("hand", HANDS)
def test_hand_wrench_reads_the_force_applied_at_the_hand(robot, hand):
    m, d = robot.model, robot.make_data()
    idx = robot.hands[hand]
    settle(robot, d, SETTLE_S)
    f0, t0 = hand_wrench(robot, d, hand)
    np.testing.assert_allclose(f0, 0.0, atol=0.05)  # the hand's own weight is tared
    np.testing.assert_allclose(t0, 0.0, atol=0.01)

    force = np.array([12.0, -8.0 if hand == "right" else 8.0, 15.0])
    torque = np.array([0.4, -0.6, 0.3])
    body = idx.body_id
    for _ in range(steps(robot, HAND_SETTLE_S)):
        # xfrc_applied acts at the body's centre of mass: shift the force to the grasp point.
        lever = d.site_xpos[idx.grasp_site_id] - d.xipos[body]
        d.xfrc_applied[body, :3] = force
        d.xfrc_applied[body, 3:] = torque + np.cross(lever, force)
        mujoco.mj_step(m, d)
    mujoco.mj_forward(m, d)
    assert np.max(np.abs(d.qacc)) < STATIC_QACC
    f, tau = hand_wrench(robot, d, hand)
    assert np.linalg.norm(f - force) <= WRENCH_REL_TOL * np.linalg.norm(force)
    assert np.linalg.norm(tau - torque) <= WRENCH_REL_TOL * np.linalg.norm(torque)
    # The robot still stands, the ZMP moved but stays inside.
    assert support_margin_m(support_polygon(robot, d), zmp_from_ankle_sensors(robot, d)) > 0.0


# ----------------------------------------------------------------------------- camera

RENDER_SCRIPT = textwrap.dedent(
    """
    import json, time, mujoco, numpy as np
    from sides.slave.robot import HumanoidModel
    robot = HumanoidModel()
    data = robot.make_data()
    renderer = mujoco.Renderer(robot.model, 240, 320)
    costs = []
    for name in ("cam_left", "cam_right", "cam_left", "cam_right", "cam_left"):
        t0 = time.perf_counter()
        renderer.update_scene(data, camera=name)
        image = renderer.render()
        costs.append(time.perf_counter() - t0)
    print(json.dumps({"shape": list(image.shape), "std": float(image.std()),
                      "ms": 1e3 * float(np.median(costs[1:]))}))
    """
)


def test_head_camera_renders_an_image():
    """Renders in a child process: MuJoCo picks its GL backend when it is first imported."""
    backends = [os.environ["MUJOCO_GL"]] if os.environ.get("MUJOCO_GL") else ["egl", "osmesa"]
    errors = []
    for backend in backends:
        env = {**os.environ, "MUJOCO_GL": backend}
        proc = subprocess.run(
            [sys.executable, "-c", RENDER_SCRIPT],
            env=env,
            capture_output=True,
            text=True,
            timeout=120,
            check=False,
        )
        if proc.returncode == 0:
            result = json.loads(proc.stdout.strip().splitlines()[-1])
            assert result["shape"] == [240, 320, 3]
            assert result["std"] > 5.0, "the camera image is blank"
            return
        errors.append(f"{backend}: {proc.stderr.strip().splitlines()[-1:]}")
    pytest.skip(f"no OpenGL backend for offscreen rendering ({'; '.join(errors)})")


# ----------------------------------------------------------------------------- holding hands

#: The hold_hands keyframe's grasp height and the fore-and-aft reach it must have there, m:
#: the planner mode's body lags the hands by about 0.23 m at the operator's pace in
#: walk-together (docs/walk-together.md), and the hand heights are held while walking.
HOLD_HANDS_HEIGHT_M = 0.68
HOLD_HANDS_REACH_M = 0.28
#: half_sitting's hanging arms reach less than this at their own height, m (why hold_hands).
HANGING_REACH_MAX_M = 0.23
REACH_TOL_M = 1e-3
POSE_TOL_M = 5e-3


def _reach_error_m(robot: HumanoidModel, keyframe: str, dx_m: float) -> float:
    """How far the right grasp point misses the keyframe's, moved ``dx_m`` forward at the same
    height and side with the same orientation, by the best right-arm joints within their
    ranges (the elbow kept the stack's margin from straight: SlaveSiteConfig), m."""
    from scipy.optimize import least_squares

    from sides.slave.config import CONFIG

    m = robot.model
    d = robot.make_data(keyframe)
    site = robot.hands["right"].grasp_site_id
    goal = d.site_xpos[site] + np.array([dx_m, 0.0, 0.0])
    goal_rot = d.site_xmat[site].reshape(3, 3).copy()
    joints = [m.joint(name).id for name in LIMB_JOINTS["RARM"]]
    adr = m.jnt_qposadr[joints]
    margins = CONFIG.joint_range_margins_rad
    lo = np.array([m.jnt_range[j][0] + margins.get(m.joint(j).name, 0.0) for j in joints])
    hi = np.array([m.jnt_range[j][1] - margins.get(m.joint(j).name, 0.0) for j in joints])

    def residual(q: np.ndarray) -> np.ndarray:
        d.qpos[adr] = q
        mujoco.mj_kinematics(m, d)
        turn = goal_rot.T @ d.site_xmat[site].reshape(3, 3)  # the skew part: ≈ the angle
        rot = 0.5 * np.array(
            [turn[2, 1] - turn[1, 2], turn[0, 2] - turn[2, 0], turn[1, 0] - turn[0, 1]]
        )
        return np.concatenate([d.site_xpos[site] - goal, 0.1 * rot])

    q0 = np.clip(d.qpos[adr].copy(), lo, hi)
    best = least_squares(residual, q0, bounds=(lo, hi))
    residual(best.x)
    return float(np.linalg.norm(d.site_xpos[site] - goal))


def test_hold_hands_keyframe_holds_the_hands_at_shoulder_width_upright(robot):
    """Legs, chest and head as in half_sitting; the grasp points at the operator's hand
    spacing (sides.human.operator: the two worlds are aligned at the hands' midpoints, so a
    different spacing is a constant squeeze), HOLD_HANDS_HEIGHT_M high, upright."""
    from sides.human.operator import OperatorConfig
    from sides.slave.robot import HOLD_HANDS

    m = robot.model
    hold = m.key_qpos[m.key(HOLD_HANDS).id]
    for limb in ("RLEG", "LLEG", "CHEST", "HEAD"):
        adr = [m.jnt_qposadr[m.joint(n).id] for n in LIMB_JOINTS[limb]]
        np.testing.assert_array_equal(hold[adr], robot.qpos_half_sitting[adr])
    np.testing.assert_array_equal(hold[:7], robot.qpos_half_sitting[:7])
    np.testing.assert_array_equal(m.key_ctrl[m.key(HOLD_HANDS).id], hold[7:])
    d = robot.make_data(HOLD_HANDS)
    right, left = (d.site_xpos[robot.hands[h].grasp_site_id] for h in HANDS)
    operator = OperatorConfig()
    spacing = operator.left_hand_offset_m[1] - operator.right_hand_offset_m[1]
    assert abs((left[1] - right[1]) - spacing) < POSE_TOL_M
    assert abs(right[2] - HOLD_HANDS_HEIGHT_M) < POSE_TOL_M
    assert abs(right[2] - left[2]) < 1e-9 and abs(right[0] - left[0]) < 1e-9
    for h in HANDS:
        upright = d.site_xmat[robot.hands[h].grasp_site_id].reshape(3, 3)
        np.testing.assert_allclose(upright, np.eye(3), atol=1e-3)


@pytest.mark.parametrize("dx_m", [-HOLD_HANDS_REACH_M, HOLD_HANDS_REACH_M])
def test_hold_hands_reaches_fore_and_aft_at_its_height(robot, dx_m: float):
    """From hold_hands the hand moves HOLD_HANDS_REACH_M forward or back at its height with
    its orientation; from half_sitting's hanging arms it cannot go HANGING_REACH_MAX_M."""
    from sides.slave.robot import HALF_SITTING, HOLD_HANDS

    assert _reach_error_m(robot, HOLD_HANDS, dx_m) < REACH_TOL_M
    assert _reach_error_m(robot, HALF_SITTING, np.sign(dx_m) * HANGING_REACH_MAX_M) > 10 * (
        REACH_TOL_M
    )
