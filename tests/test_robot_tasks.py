"""The humanoid's task features (sides/slave/tasks): Jacobians against central finite
differences along every velocity DOF (free joint included, perturbed with mj_integratePos),
errors zero at the target, and closed-loop stacks (feet > CoM > posture; feet > CoM > hand >
posture) integrated kinematically from a perturbed half-sitting."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from sides.slave.robot import HumanoidModel
from sides.slave.sot import Stack, Task
from sides.slave.tasks import (
    ComFeature,
    FeetFeature,
    FrameFeature,
    GripperFeature,
    HandHeightFeature,
    HeadOrientationFeature,
    Pose,
    PostureFeature,
    RobotState,
    left_jacobian_inverse,
    quat_log,
    site_pose,
)

NV = 36
FD_STEP = 1e-6  # rad or m along one velocity DOF
FD_REL_TOL = 1e-6  # |J − J_fd|_max / max(1, |J|_max)
JOINT_NOISE_RAD = 0.1
WAIST_NOISE_M = 0.05
WAIST_NOISE_RAD = 0.2
TARGET_ROT_RAD = 0.7  # a large orientation error, where J_l⁻¹ matters
DT_S = 0.01
FEET_TOL = 1e-9  # m and rad, at the end
FEET_VELOCITY_TOL = 1e-9  # |J_feet q̇ + λ e_feet| at every step: the priority, exact
# Along the way the feet drift by the second-order term of q ⊕ q̇ dt, O((|q̇| dt)²), that the
# feet task's feedback removes (measured ≤ 1.5e-4 with these gains and dt)
FEET_TRANSIENT_TOL = 1e-3  # m and rad
COM_TOL_M = 1e-6
HAND_TOL = 1e-6
COM_SHIFT_M = np.array([0.02, -0.03, -0.04])
HAND_SHIFT_M = np.array([0.08, -0.05, 0.10])
STEPS = 400
GAIN_HIGH_PER_S = 50.0  # λ dt = 0.5 on the feet
GAIN_PER_S = 5.0
GAIN_POSTURE_PER_S = 1.0


@pytest.fixture(scope="module")
def humanoid() -> HumanoidModel:
    return HumanoidModel()


def random_rotation_quat(rng, angle):
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    quat = np.zeros(4)
    mujoco.mju_axisAngle2Quat(quat, axis, angle)
    return quat


def perturbed_q(humanoid, rng, scale=1.0):
    """Half-sitting with every joint, the waist position and its orientation perturbed."""
    q = humanoid.qpos_half_sitting.copy()
    q[7:] += scale * rng.uniform(-JOINT_NOISE_RAD, JOINT_NOISE_RAD, size=q.size - 7)
    q[:3] += scale * rng.uniform(-WAIST_NOISE_M, WAIST_NOISE_M, size=3)
    quat = np.zeros(4)
    mujoco.mju_mulQuat(quat, q[3:7], random_rotation_quat(rng, scale * WAIST_NOISE_RAD))
    q[3:7] = quat
    return q


def finite_difference_jacobian(feature, state, q0):
    m = state.model
    jac = np.zeros((feature.dim, m.nv))
    for i in range(m.nv):
        cols = []
        for sign in (1.0, -1.0):
            q = q0.copy()
            dq = np.zeros(m.nv)
            dq[i] = sign * FD_STEP
            mujoco.mj_integratePos(m, q, dq, 1.0)
            state.update(q)
            cols.append(feature.compute_error(state).copy())
        jac[:, i] = (cols[0] - cols[1]) / (2.0 * FD_STEP)
    state.update(q0)
    return jac


def all_features(humanoid, state, rng):
    m = humanoid.model
    pose = site_pose(state, "rhand")
    off = Pose(pose.position + rng.normal(scale=0.1, size=3), random_rotation_quat(rng, 2.5))
    return {
        "feet": FeetFeature(
            m,
            Pose(rng.normal(size=3), random_rotation_quat(rng, TARGET_ROT_RAD)),
            Pose(rng.normal(size=3), random_rotation_quat(rng, TARGET_ROT_RAD)),
        ),
        "rhand": FrameFeature(m, "rhand", off),
        "lhand": FrameFeature(
            m, "lhand", Pose(np.zeros(3), random_rotation_quat(rng, TARGET_ROT_RAD))
        ),
        "com": ComFeature(m, rng.normal(size=3)),
        "head": HeadOrientationFeature(m, random_rotation_quat(rng, TARGET_ROT_RAD)),
        "grip": GripperFeature(m, (0.3, 0.8)),
        "posture": PostureFeature(m),
        "zr": HandHeightFeature(m, "rhand", 0.9),
        "zl": HandHeightFeature(m, "lhand", 0.5),
    }


@pytest.mark.parametrize("seed", [0, 1])
def test_jacobians_match_finite_differences(humanoid, seed):
    rng = np.random.default_rng(seed)
    q0 = perturbed_q(humanoid, rng)
    state = RobotState(humanoid.model, q=q0)
    for name, feature in all_features(humanoid, state, rng).items():
        assert feature.n_dof == NV
        jac = feature.compute_jacobian(state).copy()
        assert jac.shape == (feature.dim, NV), name
        fd = finite_difference_jacobian(feature, state, q0)
        scale = max(1.0, float(np.abs(jac).max()))
        assert np.abs(jac - fd).max() / scale < FD_REL_TOL, name
        # the free joint's columns are genuinely exercised (except the joint-space features)
        if name not in ("grip", "posture"):
            assert np.abs(jac[:, :6]).max() > 0.1, name
        else:
            assert np.all(jac[:, :6] == 0.0), name


def test_errors_zero_at_target(humanoid):
    rng = np.random.default_rng(3)
    m = humanoid.model
    state = RobotState(m, q=perturbed_q(humanoid, rng))
    head = site_pose(state, "head")
    features = [
        FeetFeature.holding(state),
        FrameFeature(m, "lhand", site_pose(state, "lhand")),
        ComFeature(m, state.data.subtree_com[humanoid.waist_body_id]),
        HeadOrientationFeature(m, -head.quat),  # q and −q: the same rotation
        HandHeightFeature(m, "rhand", float(site_pose(state, "rhand").position[2])),
        PostureFeature(m, state.q),
    ]
    for feature in features:
        assert np.abs(feature.compute_error(state)).max() < 1e-12, type(feature).__name__
    grip = GripperFeature(m)
    grip.set_target(grip.current_aperture(state))
    assert np.abs(grip.compute_error(state)).max() < 1e-12
    at_half_sitting = RobotState(m, q=humanoid.qpos_half_sitting)
    assert np.abs(PostureFeature(m).compute_error(at_half_sitting)).max() == 0.0


def test_gripper_aperture_maps_to_the_joint_range(humanoid):
    """Linearly, open (1) and closed (0) LIMIT_MARGIN_RAD inside the joint's stops."""
    from sides.slave.tasks.gripper import LIMIT_MARGIN_RAD

    m = humanoid.model
    grip = GripperFeature(m, 1.0)
    lo, hi = humanoid.limbs["RHAND"].q_lower[0], humanoid.limbs["RHAND"].q_upper[0]
    lo, hi = lo + LIMIT_MARGIN_RAD, hi - LIMIT_MARGIN_RAD
    np.testing.assert_allclose(grip.target, [lo, lo])
    grip.set_target((0.0, 0.5))
    np.testing.assert_allclose(grip.target, [hi, 0.5 * (lo + hi)])
    grip.set_target(7.0)  # clipped
    np.testing.assert_allclose(grip.aperture, [1.0, 1.0])
    with pytest.raises(ValueError):
        grip.set_target(float("nan"))


def test_rotation_helpers():
    rng = np.random.default_rng(4)
    for angle in (0.0, 1e-9, 1e-5, 0.3, 2.0, 3.1):
        quat = random_rotation_quat(rng, angle)
        phi = quat_log(quat, np.zeros(3))
        assert abs(np.linalg.norm(phi) - angle) < 1e-12
        back = np.zeros(4)
        mujoco.mju_axisAngle2Quat(back, phi / max(angle, 1e-300), angle)
        assert min(np.abs(back - quat).max(), np.abs(back + quat).max()) < 1e-12
        np.testing.assert_allclose(quat_log(-quat, np.zeros(3)), phi, atol=1e-12)
        # J_l⁻¹ J_l = I, with the closed-form left Jacobian
        theta, k = angle, skew(phi)
        if theta > 1e-3:
            jl = (
                np.eye(3)
                + (1 - np.cos(theta)) / theta**2 * k
                + (theta - np.sin(theta)) / theta**3 * k @ k
            )
        else:
            jl = np.eye(3) + 0.5 * k + k @ k / 6.0
        np.testing.assert_allclose(
            left_jacobian_inverse(phi, np.zeros((3, 3))) @ jl, np.eye(3), atol=1e-9
        )


def skew(v):
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def run_stack(state, stack, steps, feet):
    """Integrate q ← q ⊕ q̇ dt; return the feet's largest error and largest velocity residual
    |J q̇ − ė*| along the way."""
    worst, residual = 0.0, 0.0
    gain = stack["feet"].gain_per_s
    for _ in range(steps):
        qdot = stack.solve(state)
        edot = feet.compute_jacobian(state) @ qdot + gain * feet.compute_error(state)
        residual = max(residual, float(np.abs(edot).max()))
        state.integrate(qdot, DT_S)
        worst = max(worst, float(np.abs(feet.compute_error(state)).max()))
    return worst, residual


def test_feet_com_posture_converge(humanoid):
    rng = np.random.default_rng(5)
    m = humanoid.model
    state = RobotState(m, q=perturbed_q(humanoid, rng, scale=0.5))
    feet = FeetFeature.holding(state)
    com_target = state.data.subtree_com[humanoid.waist_body_id] + COM_SHIFT_M
    com = ComFeature(m, com_target)
    stack = Stack(NV)
    stack.push(Task(feet, GAIN_HIGH_PER_S, name="feet"))
    stack.push(Task(com, GAIN_PER_S, name="com"))
    stack.push(Task(PostureFeature(m), GAIN_POSTURE_PER_S, name="posture"))
    worst, residual = run_stack(state, stack, STEPS, feet)
    assert residual < FEET_VELOCITY_TOL
    assert worst < FEET_TRANSIENT_TOL
    assert np.abs(feet.compute_error(state)).max() < FEET_TOL
    assert np.abs(com.compute_error(state)).max() < COM_TOL_M


def test_hand_task_below_feet_and_com(humanoid):
    rng = np.random.default_rng(6)
    m = humanoid.model
    state = RobotState(m, q=perturbed_q(humanoid, rng, scale=0.5))
    feet = FeetFeature.holding(state)
    com = ComFeature(m, state.data.subtree_com[humanoid.waist_body_id].copy())
    start = site_pose(state, "rhand")
    hand = FrameFeature(m, "rhand", Pose(start.position + HAND_SHIFT_M, start.quat))
    stack = Stack(NV)
    stack.push(Task(feet, GAIN_HIGH_PER_S, name="feet"))
    stack.push(Task(com, GAIN_PER_S, name="com"))
    stack.push(Task(hand, GAIN_PER_S, name="rhand"))
    stack.push(Task(PostureFeature(m), GAIN_POSTURE_PER_S, name="posture"))
    assert np.linalg.norm(hand.compute_error(state)) > 0.1
    worst, residual = run_stack(state, stack, STEPS, feet)
    assert residual < FEET_VELOCITY_TOL
    assert worst < FEET_TRANSIENT_TOL
    assert np.abs(feet.compute_error(state)).max() < FEET_TOL
    assert np.abs(com.compute_error(state)).max() < COM_TOL_M
    assert np.abs(hand.compute_error(state)).max() < HAND_TOL
