"""Tests of the simulated operator at the master site (sides/human/operator.py; paper
Sec. V, Fig. 6 leader / Fig. 7 follower)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sides.bus.messages import Decoder, MasterOut
from sides.geometry import (
    Pose,
    quat_angle_between,
    quat_from_yaw,
    quat_from_yaw_pitch,
    quat_rotate,
    so3_exp,
)
from sides.human.operator import ARMS, Operator, OperatorConfig, PlanarPath, cap_norm
from sides.scenario import Gripper, Head, PathPoint
from sides.scenario import Operator as ScenarioOperator

CONFIG = OperatorConfig()
K, D = 300.0, 30.0
H = 1e-3
ZERO_TWIST = np.zeros(6)


def scenario_operator(**changes: object) -> ScenarioOperator:
    base = {
        "role": "leader",
        "stiffness_N_per_m": K,
        "damping_Ns_per_m": D,
        "path": [PathPoint(t=0.0)],
    }
    return ScenarioOperator(**{**base, **changes})


def wanted(op: Operator, t_s: float) -> dict[str, Pose]:
    """Where the hands of ``op`` want to be at ``t_s`` (computed here, independently)."""
    body = op.body_pose(t_s)
    return {
        arm: Pose(
            body.transform_point(CONFIG.hand_offset_m(arm)),
            quat_from_yaw(body.yaw_rad),
        )
        for arm in ARMS
    }


def handles_at(poses: dict[str, Pose], twist: np.ndarray = ZERO_TWIST) -> dict:
    return {arm: (poses[arm], twist) for arm in ARMS}


def shifted(pose: Pose, delta: np.ndarray) -> Pose:
    return Pose(pose.position + delta, pose.quat)


# -- the path ----------------------------------------------------------------------------------


def test_path_interpolates_and_holds():
    path = PlanarPath(
        [PathPoint(t=1.0, x=0.0, y=0.0, yaw=0.0), PathPoint(t=11.0, x=1.0, y=2.0, yaw=0.5)]
    )
    assert path.planar(0.0) == (0.0, 0.0, 0.0)  # held before the first waypoint
    assert path.velocity(0.0) == (0.0, 0.0, 0.0)
    np.testing.assert_allclose(path.planar(6.0), (0.5, 1.0, 0.25))
    np.testing.assert_allclose(path.velocity(6.0), (0.1, 0.2, 0.05))
    np.testing.assert_allclose(path.velocity(1.0), (0.1, 0.2, 0.05))  # the segment starting
    np.testing.assert_allclose(path.planar(11.0), (1.0, 2.0, 0.5))
    np.testing.assert_allclose(path.planar(50.0), (1.0, 2.0, 0.5))  # held after the last
    assert path.velocity(11.0) == (0.0, 0.0, 0.0)
    pose = path.pose(6.0)
    np.testing.assert_allclose(pose.position, [0.5, 1.0, 0.0])
    assert pose.yaw_rad == pytest.approx(0.25)


def test_path_state_is_planar_and_velocity_together():
    path = PlanarPath(
        [
            PathPoint(t=1.0, x=0.0, y=0.0, yaw=0.0),
            PathPoint(t=11.0, x=1.0, y=2.0, yaw=3.0),
            PathPoint(t=12.0, x=1.0, y=2.0, yaw=-3.0),
        ]
    )
    for t in (0.0, 1.0, 6.0, 11.0, 11.5, 12.0, 50.0):
        np.testing.assert_allclose(path.state(t), (*path.planar(t), *path.velocity(t)))


def test_path_piecewise_through_several_waypoints():
    path = PlanarPath([PathPoint(t=0.0), PathPoint(t=2.0, x=1.0), PathPoint(t=4.0, x=1.0, y=-1.0)])
    np.testing.assert_allclose(path.planar(1.0), (0.5, 0.0, 0.0))
    np.testing.assert_allclose(path.planar(3.0), (1.0, -0.5, 0.0))
    np.testing.assert_allclose(path.velocity(3.0), (0.0, -0.5, 0.0))


def test_path_yaw_goes_the_short_way_round_pi():
    path = PlanarPath([PathPoint(t=0.0, yaw=3.0), PathPoint(t=1.0, yaw=-3.0)])
    turn = 2.0 * math.pi - 6.0  # +0.283 rad through ±π, not −6 rad the long way
    assert path.velocity(0.5)[2] == pytest.approx(turn)
    for t in (0.0, 0.25, 0.5, 0.75, 1.0, 2.0):
        yaw = path.planar(t)[2]
        assert -math.pi < yaw <= math.pi  # sides.geometry.wrap_angle
        expected = 3.0 + turn * min(t, 1.0)
        assert quat_angle_between(quat_from_yaw(yaw), quat_from_yaw(expected)) < 1e-12
    assert path.planar(0.75)[2] == pytest.approx(3.0 + 0.75 * turn - 2.0 * math.pi)
    assert path.planar(1.0)[2] == pytest.approx(-3.0)
    # the other way: −3 → +3 turns −0.283 rad
    back = PlanarPath([PathPoint(t=0.0, yaw=-3.0), PathPoint(t=1.0, yaw=3.0)])
    assert back.velocity(0.5)[2] == pytest.approx(-turn)
    assert back.planar(0.75)[2] == pytest.approx(-3.0 - 0.75 * turn + 2.0 * math.pi)


def test_path_refuses_bad_waypoints():
    with pytest.raises(ValueError):
        PlanarPath([])
    with pytest.raises(ValueError):
        PlanarPath([PathPoint(t=1.0), PathPoint(t=1.0)])


# -- the grip --------------------------------------------------------------------------------


def test_spring_damper_force_and_torque():
    op = Operator(CONFIG, scenario_operator())
    want = wanted(op, 0.0)
    np.testing.assert_allclose(want["right"].position, [0.35, -0.25, 1.05])
    np.testing.assert_allclose(want["left"].position, [0.35, 0.25, 1.05])
    right = Pose(want["right"].position + np.array([0.1, 0.0, -0.02]), so3_exp([0.0, 0.0, 0.1]))
    twist = np.array([0.2, 0.0, 0.0, 0.0, 0.0, 0.5])
    out = op.step(0.0, H, {"right": (right, twist), "left": (want["left"], ZERO_TWIST)})
    f = out.wrenches["right"]
    np.testing.assert_allclose(f[:3], [K * -0.1 + D * -0.2, 0.0, K * 0.02], atol=1e-12)
    k_rot, d_rot = CONFIG.rotational_stiffness_Nm_per_rad, CONFIG.rotational_damping_Nms_per_rad
    np.testing.assert_allclose(f[3:], [0.0, 0.0, k_rot * -0.1 + d_rot * -0.5], atol=1e-12)
    np.testing.assert_allclose(out.wrenches["left"], np.zeros(6), atol=1e-12)
    assert not out.saturated["right"]
    np.testing.assert_allclose(out.felt_force_N, -f[:3], atol=1e-12)


def test_forces_and_torques_are_capped():
    op = Operator(CONFIG, scenario_operator())
    want = wanted(op, 0.0)
    right = Pose(want["right"].position + np.array([-1.0, 0.0, 0.0]), so3_exp([2.0, 0.0, 0.0]))
    out = op.step(0.0, H, handles_at({"right": right, "left": want["left"]}))
    f = out.wrenches["right"]
    assert np.linalg.norm(f[:3]) == pytest.approx(CONFIG.max_force_N)
    np.testing.assert_allclose(f[:3] / np.linalg.norm(f[:3]), [1.0, 0.0, 0.0], atol=1e-12)
    assert np.linalg.norm(f[3:]) == pytest.approx(CONFIG.max_torque_Nm)
    np.testing.assert_allclose(f[3:] / np.linalg.norm(f[3:]), [-1.0, 0.0, 0.0], atol=1e-12)
    assert out.saturated["right"] and not out.saturated["left"]
    # a custom cap
    small = OperatorConfig(max_force_N=5.0, max_torque_Nm=0.5)
    out = Operator(small, scenario_operator()).step(
        0.0, H, handles_at({"right": right, "left": want["left"]})
    )
    assert np.linalg.norm(out.wrenches["right"][:3]) == pytest.approx(5.0)
    assert np.linalg.norm(out.wrenches["right"][3:]) == pytest.approx(0.5)


def test_cap_norm():
    v = np.array([3.0, 4.0, 0.0])
    assert cap_norm(v, 10.0) is v
    np.testing.assert_allclose(cap_norm(v, 1.0), [0.6, 0.8, 0.0])


def test_hands_follow_a_turned_body():
    path = [PathPoint(t=0.0, x=1.0, y=2.0, yaw=math.pi / 2)]
    op = Operator(CONFIG, scenario_operator(path=path))
    out = op.step(0.0, H, handles_at(wanted(op, 0.0)))
    # facing +y: forward 0.35 m is world +y, the right hand (body −y) is world +x
    np.testing.assert_allclose(out.hand_targets["right"].position, [1.25, 2.35, 1.05], atol=1e-12)
    np.testing.assert_allclose(out.hand_targets["left"].position, [0.75, 2.35, 1.05], atol=1e-12)
    for arm in ARMS:
        np.testing.assert_allclose(out.wrenches[arm], np.zeros(6), atol=1e-9)


# -- leader and follower -----------------------------------------------------------------------

WALK = [PathPoint(t=0.0), PathPoint(t=10.0, x=1.0)]  # 0.1 m/s along x


def run_pulled(op: Operator, delta: np.ndarray, steps: int) -> list:
    """Hold both handles ``delta`` off the hand targets, moving with the body: a constant
    felt force ``2 K delta`` on the body."""
    outputs = []
    velocity = np.zeros(3)
    for k in range(steps):
        t = k * H
        body_v = op.path_velocity(t)
        velocity[:2] = body_v[:2] + (outputs[-1].compliance_velocity[:2] if outputs else 0.0)
        twist = np.concatenate([velocity, np.zeros(3)])
        poses = {arm: shifted(p, delta) for arm, p in wanted(op, t).items()}
        outputs.append(op.step(t, H, handles_at(poses, twist)))
    return outputs


def test_leader_gives_way_and_settles_at_felt_force_times_return_time_over_damping():
    """ḋ = F / B_lead − d / T_return under a constant felt force F, integrated explicitly:
    d_k = F T / B (1 − (1 − h/T)^k), toward F T / B."""
    op = Operator(CONFIG, scenario_operator(role="leader", path=WALK))
    delta = np.array([0.02, 0.0, 0.01])  # no yaw moment
    steps = 3000
    outputs = run_pulled(op, delta, steps)
    felt = 2.0 * K * delta
    b_lead, t_return = CONFIG.leader_body_damping_Ns_per_m, CONFIG.leader_return_time_s
    for out in outputs:
        np.testing.assert_allclose(out.felt_force_N, felt, atol=1e-9)
    settled = felt[:2] * t_return / b_lead
    expected = settled * (1.0 - (1.0 - H / t_return) ** steps)
    np.testing.assert_allclose(op.drift[:2], expected, rtol=1e-9)
    np.testing.assert_allclose(op.drift[2], 0.0, atol=1e-12)
    assert 0.4 * settled[0] < op.drift[0] < settled[0]  # 3 s of a 5 s return: under way


def test_leader_holds_its_path_more_firmly_than_a_follower():
    delta = np.array([0.02, 0.0, 0.01])
    leader = Operator(CONFIG, scenario_operator(role="leader", path=WALK))
    follower = Operator(CONFIG, scenario_operator(role="follower", path=WALK))
    run_pulled(leader, delta, 500)
    run_pulled(follower, delta, 500)
    assert 0.0 < leader.drift[0] < 0.5 * follower.drift[0]


def test_leader_comes_back_to_its_path_once_let_go():
    op = Operator(CONFIG, scenario_operator(role="leader", path=WALK))
    run_pulled(op, np.array([0.02, 0.0, 0.01]), 1000)
    pulled = op.drift
    steps = 2000
    run_pulled(op, np.zeros(3), steps)  # the handles where the hands want them: nothing felt
    # (rtol: the first step's handles move at the path's speed without the body's yield, and
    # their damping is felt for that one step)
    np.testing.assert_allclose(
        op.drift, pulled * (1.0 - H / CONFIG.leader_return_time_s) ** steps, rtol=1e-3
    )


def test_follower_drifts_by_felt_force_over_body_damping():
    op = Operator(CONFIG, scenario_operator(role="follower", path=WALK))
    delta = np.array([0.02, 0.0, 0.01])  # ahead of (and above) the targets: no yaw moment
    steps = 1000
    outputs = run_pulled(op, delta, steps)
    felt = 2.0 * K * delta  # the reaction of the two grips on the body
    for out in outputs:
        np.testing.assert_allclose(out.felt_force_N, felt, atol=1e-9)
        np.testing.assert_allclose(
            out.compliance_velocity, [*(felt[:2] / CONFIG.body_damping_Ns_per_m), 0.0], atol=1e-9
        )
    drift = felt[:2] / CONFIG.body_damping_Ns_per_m * steps * H
    np.testing.assert_allclose(op.drift[:2], drift, atol=1e-9)
    np.testing.assert_allclose(op.drift[2], 0.0, atol=1e-12)
    # body = path + drift: the path velocity plus the compliance term
    np.testing.assert_allclose(
        op.body_pose(steps * H).position, [0.1 + drift[0], drift[1], 0.0], atol=1e-9
    )


def test_follower_turns_with_a_felt_yaw_torque():
    op = Operator(CONFIG, scenario_operator(role="follower"))
    want = wanted(op, 0.0)
    # the right handle 2 cm behind its target, the left 2 cm ahead
    push = {"right": np.array([-0.02, 0.0, 0.0]), "left": np.array([0.02, 0.0, 0.0])}
    poses = {arm: shifted(want[arm], push[arm]) for arm in ARMS}
    out = op.step(0.0, H, handles_at(poses))
    # grips f = −K push; the felt moment −Σ (r × f)_z = Σ K (r × push)_z = 2 × (−0.25·0.02·K)
    expected = -2.0 * 0.25 * 0.02 * K
    assert out.felt_yaw_torque_Nm == pytest.approx(expected)
    assert out.compliance_velocity[2] == pytest.approx(
        expected / CONFIG.body_yaw_damping_Nms_per_rad
    )
    np.testing.assert_allclose(out.compliance_velocity[:2], [0.0, 0.0], atol=1e-12)
    op.step(H, H, handles_at(poses))
    assert op.drift[2] < 0.0  # the body turns clockwise, toward the handles


def test_follower_speed_is_capped():
    op = Operator(CONFIG, scenario_operator(role="follower"))
    outputs = run_pulled(op, np.array([0.3, 0.0, 0.0]), 5)  # 2 × 80 N capped = 160 N felt
    for out in outputs:
        assert np.linalg.norm(out.compliance_velocity[:2]) <= CONFIG.max_body_speed_m_per_s + 1e-12


def test_role_change_is_continuous():
    op = Operator(CONFIG, scenario_operator(role="follower", path=WALK))
    run_pulled(op, np.array([0.02, 0.0, 0.0]), 200)
    before = op.body_pose(0.2)
    op.configure(scenario_operator(role="leader", path=WALK))
    assert op.body_pose(0.2).isclose(before, 1e-12, 1e-12)
    drift = op.drift
    run_pulled(op, np.array([0.3, 0.0, 0.0]), 10)
    # the drift goes on from where it was, at most at the capped speed
    moved = np.linalg.norm(op.drift[:2] - drift[:2])
    assert 0.0 < moved <= CONFIG.max_body_speed_m_per_s * 10 * H + 1e-12


def test_unstable_follower_is_refused():
    with pytest.raises(ValueError, match="too large for the follower's body damping 200"):
        Operator(CONFIG, scenario_operator(role="follower", damping_Ns_per_m=150.0))
    # a leader's body is damped more (B_lead): the same grip is refused only when stiffer
    Operator(CONFIG, scenario_operator(role="leader", damping_Ns_per_m=100.0))
    with pytest.raises(ValueError, match="too large for the leader's body damping 400"):
        Operator(CONFIG, scenario_operator(role="leader", damping_Ns_per_m=150.0))
    assert Operator(CONFIG, scenario_operator(role="follower")).loop_spectral_radius() < 0.5


# -- head, grippers, messages ------------------------------------------------------------------


def test_head_quaternion_from_body_yaw_and_scenario_head():
    path = [PathPoint(t=0.0, yaw=0.5)]
    op = Operator(CONFIG, scenario_operator(path=path, head=Head(yaw_rad=0.2, pitch_rad=0.1)))
    out = op.step(0.0, H, handles_at(wanted(op, 0.0)))
    assert quat_angle_between(out.head_quat, quat_from_yaw_pitch(0.7, 0.1)) < 1e-12
    gaze = quat_rotate(out.head_quat, [1.0, 0.0, 0.0])
    np.testing.assert_allclose(
        gaze, [math.cos(0.1) * math.cos(0.7), math.cos(0.1) * math.sin(0.7), -math.sin(0.1)]
    )
    op.set_head(0.0, 0.0)
    out = op.step(H, H, handles_at(wanted(op, H)))
    assert quat_angle_between(out.head_quat, quat_from_yaw(0.5)) < 1e-12


def test_gripper_set_and_read_every_step():
    op = Operator(CONFIG, scenario_operator(gripper=Gripper(right=0.3, left=1.0)))
    hands = handles_at(wanted(op, 0.0))
    assert op.step(0.0, H, hands).gripper == {"right": 0.3, "left": 1.0}
    op.set_gripper(0.0, 0.5)
    assert op.step(H, H, hands).gripper == {"right": 0.0, "left": 0.5}
    with pytest.raises(ValueError):
        op.set_gripper(1.5, 0.0)
    # an event's new scenario block
    op.configure(scenario_operator(gripper=Gripper(right=1.0, left=0.0)))
    assert op.step(2 * H, H, hands).gripper == {"right": 1.0, "left": 0.0}


def test_master_out_message_round_trip():
    op = Operator(CONFIG, scenario_operator(gripper=Gripper(right=0.2, left=0.8)))
    want = wanted(op, 0.0)
    out = op.step(
        0.0, H, handles_at({"right": shifted(want["right"], [0.1, 0, 0]), "left": want["left"]})
    )
    msg = out.master_out(t_ns=20_000_000, seq=3)
    decoded = Decoder().decode("master/out", msg.encode())
    assert isinstance(decoded, MasterOut)
    np.testing.assert_allclose(decoded.right.wrench, out.wrenches["right"])
    assert decoded.right.gripper == 0.2 and decoded.left.gripper == 0.8


def test_missing_arm_and_bad_inputs():
    op = Operator(CONFIG, scenario_operator())
    want = wanted(op, 0.0)
    with pytest.raises(KeyError):
        op.step(0.0, H, {"right": (want["right"], ZERO_TWIST)})
    with pytest.raises(ValueError):
        op.step(0.0, -H, handles_at(want))
    with pytest.raises(ValueError):
        op.step(0.0, H, handles_at(want, np.zeros(3)))


def test_deterministic():
    def run() -> list[np.ndarray]:
        op = Operator(CONFIG, scenario_operator(role="follower", path=WALK))
        return [out.wrenches["right"] for out in run_pulled(op, np.array([0.01, 0.02, 0.0]), 50)]

    for a, b in zip(run(), run(), strict=True):
        assert np.array_equal(a, b)
