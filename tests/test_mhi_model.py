"""The mobile haptic interface model (sides/master/model/mhi.xml) and its kinematics.

Paper Sec. IV and Fig. 4: two 7-DOF ViSHaRD7-like arms on an omnidirectional base;
the base placement needs the handles' manipulability and the radius r_opt. The 1 kHz
loop's readers, IK step and servo (sides/master/inner_loop.py, the C kernels of
sides/master/native.py) against the per-arm functions and an SVD reference.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from sides.master.device import (
    ARMS,
    BASE_JOINTS,
    JOINTS_PER_ARM,
    MHI_XML,
    Arm,
    MhiModel,
    default_mhi,
)
from sides.master.ik import DlsStep, IkSettings, solve_ik
from sides.master.inner_loop import ArmJoints, HandleFrames, HandleWrenches, JointServo, TrackingIk
from sides.master.kinematics import (
    full_manipulability,
    handle_jacobian,
    handle_pose,
    handle_wrench,
    manipulability,
    orientation_error_rad,
    translational_manipulability,
    update_kinematics,
)
from sides.master.workspace import (
    r_opt,
    radial_manipulability,
    shoulder_pose_world,
    workspace_contains,
)

SEED = 20240607
FD_STEP = 1e-6
FD_TOL = 1e-6
IK_TOL_M = 1e-3
IK_TOL_RAD = 1e-3
SETTLE_S = 10.0
FT_REL_TOL = 0.02
R_OPT_PROBE_M = 0.05
#: Ticks of the one-step-per-tick IK to reach a static target, and how close.
TRACKING_TICKS = 30
TRACKING_TOL_M = 1e-6
TRACKING_TOL_RAD = 1e-6


@pytest.fixture(scope="module")
def mhi() -> MhiModel:
    return default_mhi()


def random_arm_q(
    mhi: MhiModel, arm: Arm, rng: np.random.Generator, share: float = 0.8
) -> np.ndarray:
    """Random joint values in the central ``share`` of each range, elbow on home's side."""
    idx = mhi.arms[arm]
    mid = (idx.q_lower + idx.q_upper) / 2
    half = (idx.q_upper - idx.q_lower) / 2 * share
    q = rng.uniform(mid - half, mid + half)
    elbow_sign = np.sign(idx.q_home[1])
    q[1] = elbow_sign * rng.uniform(0.3, idx.q_upper[1] * share)
    return q


def pose_at(mhi: MhiModel, arm: Arm, q: np.ndarray, data: mujoco.MjData | None = None):
    d = mhi.make_data() if data is None else data
    d.qpos[mhi.arms[arm].qpos_adr] = q
    update_kinematics(mhi, d)
    return handle_pose(mhi, d, arm)


# ----------------------------------------------------------------------------- model


def test_xml_loads_with_1ms_step_and_gravity():
    model = mujoco.MjModel.from_xml_path(str(MHI_XML))
    assert model.opt.timestep == pytest.approx(1e-3)
    assert model.opt.gravity[2] == pytest.approx(-9.81)
    assert model.nq == model.nv == model.nu == 2 * JOINTS_PER_ARM + len(BASE_JOINTS)


def test_stable_for_10_s_with_zero_control(mhi):
    m = mhi.model
    d = mhi.make_data()
    d.ctrl[:] = 0.0
    for _ in range(round(SETTLE_S / m.opt.timestep)):
        mujoco.mj_step(m, d)
    assert np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel))
    assert np.max(np.abs(d.qvel)) < 1e-2  # come to rest (on limits, no gravity comp)
    limited = m.jnt_limited.astype(bool)
    slack = 0.02  # soft joint limits let a joint in by a little
    lo, hi = m.jnt_range[limited, 0], m.jnt_range[limited, 1]
    q = d.qpos[m.jnt_qposadr[limited]]
    assert np.all(q >= lo - slack) and np.all(q <= hi + slack)
    # The base does not wander off under the arms' motion with its velocity servos at 0.
    assert np.linalg.norm(d.qpos[mhi.base.qpos_adr]) < 1e-2


def test_every_named_element_exists(mhi):
    m = mhi.model
    obj = mujoco.mjtObj
    for arm in ARMS:
        for i in range(1, JOINTS_PER_ARM + 1):
            name = f"{arm}_j{i}"
            jid = mujoco.mj_name2id(m, obj.mjOBJ_JOINT, name)
            aid = mujoco.mj_name2id(m, obj.mjOBJ_ACTUATOR, name)
            assert jid >= 0 and aid >= 0, name
            assert m.actuator_trnid[aid, 0] == jid
            assert m.jnt_limited[jid]
            assert m.actuator_ctrllimited[aid] and m.actuator_forcelimited[aid]
            assert m.dof_armature[m.jnt_dofadr[jid]] > 0 and m.dof_damping[m.jnt_dofadr[jid]] > 0
        for site in (f"handle_{arm}", f"ft_{arm}", f"shoulder_{arm}"):
            assert mujoco.mj_name2id(m, obj.mjOBJ_SITE, site) >= 0, site
        force = mujoco.mj_name2id(m, obj.mjOBJ_SENSOR, f"handle_{arm}_force")
        torque = mujoco.mj_name2id(m, obj.mjOBJ_SENSOR, f"handle_{arm}_torque")
        assert m.sensor_type[force] == mujoco.mjtSensor.mjSENS_FORCE
        assert m.sensor_type[torque] == mujoco.mjtSensor.mjSENS_TORQUE
        ft = mujoco.mj_name2id(m, obj.mjOBJ_SITE, f"ft_{arm}")
        assert m.sensor_objid[force] == ft and m.sensor_objid[torque] == ft
        # Torque limits of a high-force device: shoulder ~100 N·m, wrist ~10 N·m.
        idx = mhi.arms[arm]
        assert idx.effort_limit[0] == pytest.approx(100.0)
        assert np.all(idx.effort_limit[3:] <= 10.0)
    expected_types = (mujoco.mjtJoint.mjJNT_SLIDE, mujoco.mjtJoint.mjJNT_SLIDE)
    for name, jtype in zip(
        BASE_JOINTS, (*expected_types, mujoco.mjtJoint.mjJNT_HINGE), strict=True
    ):
        jid = mujoco.mj_name2id(m, obj.mjOBJ_JOINT, name)
        aid = mujoco.mj_name2id(m, obj.mjOBJ_ACTUATOR, name)
        assert jid >= 0 and aid >= 0 and m.jnt_type[jid] == jtype
        assert m.actuator_trnid[aid, 0] == jid and m.actuator_forcelimited[aid]
    assert mujoco.mj_name2id(m, obj.mjOBJ_BODY, "base") >= 0
    assert mujoco.mj_name2id(m, obj.mjOBJ_SITE, "base_center") >= 0
    # The base is slower than the arms: its speed limit is below 1 m/s.
    assert np.all(mhi.base.speed_limit[:2] < 1.0)


def test_geometry_matches_the_documented_parameters(mhi):
    """d_P, n_P, shoulder height and reach (model/README.md) as read from the model."""
    assert 0.5 <= mhi.shoulder_spacing_m <= 0.7
    assert mhi.shoulder_offset_m > 0.0
    for arm in ARMS:
        geo = mhi.geometry[arm]
        assert 1.0 <= geo.shoulder_pos_base_m[2] <= 1.2
        assert geo.r_min_m <= 0.3 and geo.r_max_m >= 0.8 - 1e-9
        assert geo.z_min_m < 0.0 < geo.z_max_m


def test_handle_position_depends_on_j1_j2_j3_only(mhi):
    """The SCARA pair and the slide place the grip centre; the wrist axes meet there."""
    rng = np.random.default_rng(SEED)
    d = mhi.make_data()
    for arm in ARMS:
        idx = mhi.arms[arm]
        for _ in range(5):
            d.qpos[idx.qpos_adr] = random_arm_q(mhi, arm, rng)
            update_kinematics(mhi, d)
            jac = handle_jacobian(mhi, d, arm)
            np.testing.assert_allclose(jac[:3, 3:], 0.0, atol=1e-12)
            assert np.allclose(d.xaxis[idx.joint_ids[:3]], [0.0, 0.0, 1.0])
            sh = d.site_xpos[idx.shoulder_site_id]
            np.testing.assert_allclose(d.xanchor[idx.joint_ids[0]][:2], sh[:2], atol=1e-12)


# ----------------------------------------------------------------------------- Jacobian


@pytest.mark.parametrize("arm", ARMS)
def test_jacobian_matches_finite_differences(mhi, arm):
    rng = np.random.default_rng(SEED)
    d = mhi.make_data()
    idx = mhi.arms[arm]
    for _ in range(4):
        d.qpos[mhi.base.qpos_adr] = rng.uniform([-1, -1, -math.pi], [1, 1, math.pi])
        q = random_arm_q(mhi, arm, rng)
        d.qpos[idx.qpos_adr] = q
        update_kinematics(mhi, d)
        jac = handle_jacobian(mhi, d, arm)
        assert jac.shape == (6, JOINTS_PER_ARM)
        numeric = np.zeros_like(jac)
        for i in range(JOINTS_PER_ARM):
            plus, minus = q.copy(), q.copy()
            plus[i] += FD_STEP
            minus[i] -= FD_STEP
            p_plus, r_plus = pose_at(mhi, arm, plus, d)
            p_minus, r_minus = pose_at(mhi, arm, minus, d)
            numeric[:3, i] = (p_plus - p_minus) / (2 * FD_STEP)
            # ω dt = log(q(+) ⊗ q(−)⁻¹), world frame.
            numeric[3:, i] = orientation_error_rad(r_plus, r_minus) / (2 * FD_STEP)
        np.testing.assert_allclose(jac, numeric, atol=FD_TOL)


# ----------------------------------------------------------------------------- IK


@pytest.mark.parametrize("arm", ARMS)
def test_ik_reaches_random_targets_within_limits(mhi, arm):
    rng = np.random.default_rng(SEED + 1)
    d = mhi.make_data()
    idx = mhi.arms[arm]
    for trial in range(12):
        q_true = random_arm_q(mhi, arm, rng, share=0.7)
        p_t, quat_t = pose_at(mhi, arm, q_true)
        with_orientation = trial % 2 == 0
        res = solve_ik(mhi, d, arm, p_t, quat_t if with_orientation else None, idx.q_home)
        assert np.all(res.q >= idx.q_lower) and np.all(res.q <= idx.q_upper)
        assert res.converged, (trial, res)
        p, quat = pose_at(mhi, arm, res.q)
        assert np.linalg.norm(p - p_t) < IK_TOL_M
        assert res.position_error_m == pytest.approx(np.linalg.norm(p - p_t), abs=1e-12)
        if with_orientation:
            assert np.linalg.norm(orientation_error_rad(quat_t, quat)) < IK_TOL_RAD


def test_ik_does_not_touch_the_callers_data(mhi):
    d = mhi.make_data()
    before = d.qpos.copy()
    p, _ = handle_pose(mhi, d, "right")
    solve_ik(mhi, d, "right", p + np.array([0.05, 0.05, 0.05]), None)
    np.testing.assert_array_equal(d.qpos, before)


@pytest.mark.parametrize("arm", ARMS)
def test_ik_unreachable_target_gives_closest_posture_flagged(mhi, arm):
    d = mhi.make_data()
    idx, geo = mhi.arms[arm], mhi.geometry[arm]
    sh = d.site_xpos[idx.shoulder_site_id].copy()
    far = sh + np.array([1.5, 0.0, 0.0])
    res = solve_ik(mhi, d, arm, far, None, idx.q_home)
    assert not res.converged
    assert np.all(res.q >= idx.q_lower) and np.all(res.q <= idx.q_upper)
    closest = 1.5 - geo.r_max_m
    assert closest - 1e-9 <= res.position_error_m <= closest + 5e-3
    # Too high, from a start with the stage and the wrist beyond their limits: the
    # start is clamped, the result stays within the limits, 0.2 m short, flagged.
    high = sh + np.array([0.5, 0.0, geo.z_max_m + 0.2])
    q_bad = idx.q_home.copy()
    q_bad[2:] = idx.q_upper[2:] + 1.0
    res = solve_ik(mhi, d, arm, high, [1.0, 0.0, 0.0, 0.0], q_bad)
    assert not res.converged
    assert np.all(res.q >= idx.q_lower) and np.all(res.q <= idx.q_upper)
    assert res.position_error_m == pytest.approx(0.2, abs=5e-3)


# ----------------------------------------------------------------------------- manipulability


def test_manipulability_zero_when_stretched_positive_elsewhere(mhi):
    d = mhi.make_data()
    rng = np.random.default_rng(SEED + 2)
    for arm in ARMS:
        idx, geo = mhi.arms[arm], mhi.geometry[arm]
        q = idx.q_home.copy()
        q[1] = 0.0  # fully stretched: j1 and j2 move the grip the same way
        d.qpos[idx.qpos_adr] = q
        update_kinematics(mhi, d)
        jac = handle_jacobian(mhi, d, arm)
        assert translational_manipulability(jac) < 1e-12
        assert full_manipulability(jac) < 1e-12
        d.qpos[idx.qpos_adr] = idx.q_home
        update_kinematics(mhi, d)
        jac = handle_jacobian(mhi, d, arm)
        # Home has the elbow at 90°: w_t = l1 l2 |sin q2| = l1 l2.
        assert translational_manipulability(jac) == pytest.approx(geo.l1_m * geo.l2_m, rel=1e-9)
        assert full_manipulability(jac) > 0.0
        for _ in range(5):
            d.qpos[idx.qpos_adr] = random_arm_q(mhi, arm, rng)
            update_kinematics(mhi, d)
            jac = handle_jacobian(mhi, d, arm)
            w = translational_manipulability(jac)
            assert w > 0.0
            assert w == pytest.approx(math.sqrt(np.linalg.det(jac[:3] @ jac[:3].T)), rel=1e-9)
            assert manipulability(jac) == pytest.approx(
                math.sqrt(np.linalg.det(jac @ jac.T)), rel=1e-6
            )


@pytest.mark.parametrize("arm", ARMS)
def test_r_opt_is_a_local_maximum_inside_the_reach(mhi, arm):
    geo = mhi.geometry[arm]
    r = r_opt(mhi, arm)
    assert geo.r_min_m < r < geo.r_max_m
    w = radial_manipulability(mhi, arm, r)
    assert radial_manipulability(mhi, arm, r - R_OPT_PROBE_M) < w
    assert radial_manipulability(mhi, arm, r + R_OPT_PROBE_M) < w
    # For the SCARA pair the optimum is the elbow at 90°: r_opt = √(l1² + l2²).
    assert r == pytest.approx(math.hypot(geo.l1_m, geo.l2_m), abs=1e-4)
    # The same circle at another height (the vertical slide does not change w_t).
    assert radial_manipulability(mhi, arm, r, height_m=0.15) == pytest.approx(w, rel=1e-6)
    assert r_opt(mhi, arm) == r  # cached


# ----------------------------------------------------------------------------- workspace


def test_workspace_contains_agrees_with_the_ik(mhi):
    rng = np.random.default_rng(SEED + 3)
    base_pose = np.array([0.4, -0.2, 0.6])
    d = mhi.make_data()
    d.qpos[mhi.base.qpos_adr] = base_pose
    update_kinematics(mhi, d)
    checked = {True: 0, False: 0}
    for arm in ARMS:
        idx, geo = mhi.arms[arm], mhi.geometry[arm]
        p_sh, yaw = shoulder_pose_world(mhi, arm, base_pose)
        np.testing.assert_allclose(p_sh, d.site_xpos[idx.shoulder_site_id], atol=1e-12)
        mirrored = idx.q_home.copy()
        mirrored[:2] = -mirrored[:2]
        for _ in range(30):
            rho = rng.uniform(0.0, geo.r_max_m + 0.2)
            phi = yaw + rng.uniform(-math.pi, math.pi)
            dz = rng.uniform(geo.z_min_m - 0.1, geo.z_max_m + 0.1)
            p = p_sh + np.array([rho * math.cos(phi), rho * math.sin(phi), dz])
            inside = workspace_contains(mhi, arm, p, base_pose)
            near_edge = workspace_contains(mhi, arm, p, base_pose, margin_m=-5e-3) and not (
                workspace_contains(mhi, arm, p, base_pose, margin_m=5e-3)
            )
            if near_edge:
                continue
            reached = any(
                solve_ik(mhi, d, arm, p, None, q0).converged for q0 in (idx.q_home, mirrored)
            )
            assert inside == reached, (arm, rho, phi - yaw, dz)
            checked[inside] += 1
        # The home handle positions are inside.
        assert workspace_contains(mhi, arm, handle_pose(mhi, d, arm)[0], base_pose)
    assert checked[True] > 5 and checked[False] > 5


# ----------------------------------------------------------------------------- F/T sensor


def hold_and_settle(mhi: MhiModel, d: mujoco.MjData, seconds: float) -> None:
    """Hold both arms at their current posture (PD + gravity comp.) and the base still."""
    m = mhi.model
    q_hold = d.qpos.copy()
    kp = np.zeros(m.nv)
    kd = np.zeros(m.nv)
    for arm in ARMS:
        dof = mhi.arms[arm].dof_adr
        kp[dof] = [800.0, 500.0, 4000.0, 30.0, 30.0, 30.0, 10.0]
        kd[dof] = [120.0, 80.0, 400.0, 2.0, 2.0, 2.0, 0.6]
    arm_dof = np.concatenate([mhi.arms[a].dof_adr for a in ARMS])
    arm_act = np.concatenate([mhi.arms[a].actuator_ids for a in ARMS])
    for _ in range(round(seconds / m.opt.timestep)):
        mujoco.mj_forward(m, d)
        tau = d.qfrc_bias - kp * (d.qpos - q_hold) - kd * d.qvel
        d.ctrl[arm_act] = tau[arm_dof]
        d.ctrl[mhi.base.actuator_ids] = -2.0 * (d.qpos[mhi.base.qpos_adr] - q_hold[:3])
        mujoco.mj_step(m, d)
    mujoco.mj_forward(m, d)


@pytest.mark.parametrize("arm", ARMS)
def test_ft_sensor_reads_the_wrench_applied_at_the_handle(mhi, arm):
    m, d = mhi.model, mhi.make_data()
    idx = mhi.arms[arm]
    hold_and_settle(mhi, d, 0.5)
    f0, t0 = handle_wrench(mhi, d, arm)
    np.testing.assert_allclose(f0, 0.0, atol=0.05)  # the handle's weight is tared
    np.testing.assert_allclose(t0, 0.0, atol=0.01)

    force = np.array([15.0, -10.0, 20.0])
    torque = np.array([0.5, -0.8, 0.3])
    body = idx.handle_body_id
    grip = d.site_xpos[idx.handle_site_id].copy()
    # xfrc_applied acts at the body's centre of mass; shift the force to the grip.
    d.xfrc_applied[body, :3] = force
    d.xfrc_applied[body, 3:] = torque + np.cross(grip - d.xipos[body], force)
    hold_and_settle(mhi, d, 1.5)
    assert np.max(np.abs(d.qacc)) < 0.05  # static after the settle
    f, tau = handle_wrench(mhi, d, arm)
    assert np.linalg.norm(f - force) <= FT_REL_TOL * np.linalg.norm(force)
    assert np.linalg.norm(tau - torque) <= FT_REL_TOL * np.linalg.norm(torque)
    # The raw sensors: the wrist's force on the handle, i.e. minus the applied force
    # and minus the weight, in the sensor frame; the torque about the mount.
    rot = d.site_xmat[idx.ft_site_id].reshape(3, 3)
    raw_f = rot @ d.sensordata[idx.force_adr : idx.force_adr + 3]
    weight = m.body_mass[body] * m.opt.gravity
    assert np.linalg.norm(-raw_f - weight - force) <= FT_REL_TOL * np.linalg.norm(force)
    raw_t = rot @ d.sensordata[idx.torque_adr : idx.torque_adr + 3]
    lever = d.site_xpos[idx.handle_site_id] - d.site_xpos[idx.ft_site_id]
    expected = -(torque + np.cross(lever, force)) - np.cross(
        d.xipos[body] - d.site_xpos[idx.ft_site_id], weight
    )
    np.testing.assert_allclose(raw_t, expected, atol=FT_REL_TOL * np.linalg.norm(expected))


# ----------------------------------------------------------------------------- the 1 kHz loop


def _random_state(mhi: MhiModel, rng: np.random.Generator) -> mujoco.MjData:
    """A posture and velocity of the device, base included, with mj_forward done."""
    d = mhi.make_data()
    d.qpos[mhi.base.qpos_adr] = rng.uniform([-1, -1, -math.pi], [1, 1, math.pi])
    for arm in ARMS:
        d.qpos[mhi.arms[arm].qpos_adr] = random_arm_q(mhi, arm, rng)
    d.qvel[:] = rng.normal(scale=0.3, size=mhi.model.nv)
    d.sensordata[:] = rng.normal(size=mhi.model.nsensordata)  # any reading: a formula check
    mujoco.mj_forward(mhi.model, d)
    return d


def test_handle_frames_and_wrenches_match_the_per_arm_functions(mhi):
    rng = np.random.default_rng(SEED + 10)
    joints = ArmJoints.of(mhi)
    for _ in range(5):
        d = _random_state(mhi, rng)
        frames, wrenches = HandleFrames(mhi, joints, d), HandleWrenches(mhi, d)
        frames.update()
        measured = wrenches.measure()
        for a, arm in enumerate(ARMS):
            p, quat = handle_pose(mhi, d, arm)
            np.testing.assert_allclose(frames.position[a], p, atol=1e-12)
            np.testing.assert_allclose(frames.quat[a], quat, atol=1e-12)
            jac = frames.jacobian[a][:, mhi.arms[arm].dof_adr]
            np.testing.assert_allclose(jac, handle_jacobian(mhi, d, arm), atol=1e-12)
            velocity = np.zeros(6)  # (ω, v) at the site, world axes
            site = mhi.arms[arm].handle_site_id
            mujoco.mj_objectVelocity(mhi.model, d, mujoco.mjtObj.mjOBJ_SITE, site, velocity, 0)
            np.testing.assert_allclose(frames.twist[a], [*velocity[3:], *velocity[:3]], atol=1e-9)
            f, tau = handle_wrench(mhi, d, arm)
            np.testing.assert_allclose(measured[a], [*f, *tau], atol=1e-12)


def _dls_reference(jac, e, q, rest, lower, upper, settings):
    """The step of DlsStep by SVDs (the formulation the C kernel replaced)."""
    n = q.size
    free = np.ones(n, dtype=bool)
    at_lower, at_upper = q <= lower + settings.stall_step, q >= upper - settings.stall_step
    for _ in range(n + 1):
        jf = jac * free
        u, s, vt = np.linalg.svd(jf, full_matrices=True)
        dq = vt[: s.size].T @ (s / (s**2 + settings.damping**2) * (u.T @ e)[: s.size])
        v_r = vt[: int(np.sum(s > 1e-9))].T
        pull = settings.null_gain * (rest - q) * free
        dq = (dq + pull - v_r @ (v_r.T @ pull)) * free
        blocked = free & ((at_lower & (dq < 0.0)) | (at_upper & (dq > 0.0)))
        if not blocked.any():
            break
        free &= ~blocked
    largest = float(np.max(np.abs(dq)))
    return dq * min(1.0, settings.max_step / largest) if largest > 0 else dq


@pytest.mark.parametrize("rows", [3, 6])
def test_dls_step_is_the_damped_least_squares_with_the_null_space_pull(mhi, rows):
    rng = np.random.default_rng(SEED + 11)
    idx = mhi.arms["right"]
    settings = IkSettings(max_step=0.05)
    step = DlsStep(rows, idx.q_lower, idx.q_upper, idx.q_home, settings)
    d = mhi.make_data()
    for trial in range(20):
        q = random_arm_q(mhi, "right", rng)
        if trial % 4 == 0:  # a joint at its limit, the task pushing it outward (or not)
            j = int(rng.integers(JOINTS_PER_ARM))
            q[j] = idx.q_lower[j] if trial % 8 == 0 else idx.q_upper[j]
        d.qpos[idx.qpos_adr] = q
        update_kinematics(mhi, d)
        jac = np.ascontiguousarray(handle_jacobian(mhi, d, "right")[:rows])
        e = rng.normal(scale=0.02 if trial % 3 else 0.5, size=rows)  # some steps get scaled
        expected = _dls_reference(jac, e, q, idx.q_home, idx.q_lower, idx.q_upper, settings)
        np.testing.assert_allclose(step(jac, e, q), expected, atol=1e-9, rtol=1e-7)


def _kinematic_tracking(mhi, targets, ticks, lag=0.0):
    """TrackingIk driving an ideal servo: q follows q_d (``lag`` of the way behind)."""
    d = mhi.make_data()
    joints = ArmJoints.of(mhi)
    frames = HandleFrames(mhi, joints, d)
    q = d.qpos[joints.qpos]
    ik = TrackingIk(joints, frames, q, IkSettings(), track_orientation=True)
    history = []
    for _ in range(ticks):
        update_kinematics(mhi, d)
        frames.update()
        q_d = ik.step([t[0] for t in targets], [t[1] for t in targets]).copy()
        q[:] = q_d - lag * (q_d - q)
        history.append(q_d)
    update_kinematics(mhi, d)
    return d, np.array(history)


def test_tracking_ik_reaches_a_static_target_in_a_few_ticks_within_the_limits(mhi):
    rng = np.random.default_rng(SEED + 12)
    joints = ArmJoints.of(mhi)
    targets = [pose_at(mhi, arm, random_arm_q(mhi, arm, rng, share=0.5)) for arm in ARMS]
    for lag in (0.0, 0.5):  # an ideal servo, and one that closes only half the gap per tick
        d, history = _kinematic_tracking(mhi, targets, ticks=TRACKING_TICKS, lag=lag)
        assert np.all(history >= joints.lower) and np.all(history <= joints.upper)
        for arm, (p_t, quat_t) in zip(ARMS, targets, strict=True):
            p, quat = handle_pose(mhi, d, arm)
            assert np.linalg.norm(p - p_t) < TRACKING_TOL_M, (arm, lag)
            assert np.linalg.norm(orientation_error_rad(quat_t, quat)) < TRACKING_TOL_RAD


def test_tracking_ik_toward_an_unreachable_target_stops_at_the_limits(mhi):
    joints = ArmJoints.of(mhi)
    d = mhi.make_data()
    targets = []
    for arm in ARMS:
        p, quat = handle_pose(mhi, d, arm)
        targets.append((p + np.array([0.0, 0.0, 1.0]), quat))  # 1 m up: beyond the stage
    _, history = _kinematic_tracking(mhi, targets, ticks=TRACKING_TICKS)
    assert np.all(history >= joints.lower) and np.all(history <= joints.upper)
    stage = [JOINTS_PER_ARM * a + 2 for a in range(len(ARMS))]  # j3, the vertical slide
    np.testing.assert_allclose(history[-1, stage], joints.upper[stage])


def test_tracking_error_linearised_at_the_lagging_posture_is_second_order(mhi):
    """e = (x_t ⊖ x(q)) − J(q)(q_d − q) is x_t ⊖ x(q_d) up to O(|q_d − q|²) near the target.

    (With the target far away the orientation rows gain a term of order |e|·|q_d − q|: J_ω
    is the derivative of log(q_t ⊗ q*) only at e = 0, as in any Gauss–Newton IK step.)
    """
    rng = np.random.default_rng(SEED + 13)
    idx = mhi.arms["right"]
    q = random_arm_q(mhi, "right", rng)
    p_t, quat_t = pose_at(mhi, "right", q)
    direction = rng.normal(size=JOINTS_PER_ARM)
    d = mhi.make_data()

    def task_error(q_at):
        p, quat = pose_at(mhi, "right", q_at, d)
        return np.concatenate([p_t - p, orientation_error_rad(quat_t, quat)])

    d.qpos[idx.qpos_adr] = q
    update_kinematics(mhi, d)
    jac = handle_jacobian(mhi, d, "right")
    e_q = task_error(q)
    residuals = []
    for lag in (1e-2, 5e-3):
        q_d = q + lag * direction
        residuals.append(np.linalg.norm(e_q - jac @ (q_d - q) - task_error(q_d)))
    assert residuals[0] / residuals[1] == pytest.approx(4.0, rel=0.1)


def test_joint_servo_is_the_computed_gravity_pd_within_the_motors(mhi):
    rng = np.random.default_rng(SEED + 14)
    joints = ArmJoints.of(mhi)
    d = _random_state(mhi, rng)
    kp, kd = rng.uniform(10, 3000, JOINTS_PER_ARM), rng.uniform(1, 100, JOINTS_PER_ARM)
    servo = JointServo(joints, kp, kd, d)
    q_d = np.clip(d.qpos[joints.qpos] + rng.normal(scale=0.05, size=joints.size), -3, 3)
    servo.apply(q_d)
    tau = (
        np.tile(kp, 2) * (q_d - d.qpos[joints.qpos])
        - np.tile(kd, 2) * d.qvel[joints.dof]
        + d.qfrc_bias[joints.dof]
    )
    expected = np.clip(tau, -joints.effort_limit, joints.effort_limit)
    assert np.any(np.abs(tau) > joints.effort_limit)  # the clipping is exercised
    np.testing.assert_allclose(d.ctrl[joints.ctrl], expected, rtol=1e-12, atol=1e-9)
