"""The swing leg's servo feed-forward (sides/slave/walking/servo_feedforward.py)."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from sides.slave.robot import HumanoidModel
from sides.slave.walking.servo_feedforward import (
    leg_joint_velocity,
    servo_lag_s,
    sole_jacobian,
)

LEG_SERVO_LAG_S = 1000.0 / 20000.0
"""k_v / k_p of the legs' servos in the model file."""
FD_STEP_RAD = 1e-6
"""The finite-difference step on the joints, rad."""
MOTOR_MODEL = """
<mujoco>
  <worldbody><body><joint name="j" type="hinge"/><geom size="0.1"/></body></worldbody>
  <actuator><motor joint="j"/></actuator>
</mujoco>
"""


@pytest.fixture(scope="module")
def robot() -> HumanoidModel:
    return HumanoidModel()


def test_the_legs_servo_lag_is_kv_over_kp_of_the_model(robot: HumanoidModel) -> None:
    legs = np.concatenate([robot.limbs[leg].actuator_ids for leg in ("RLEG", "LLEG")])
    np.testing.assert_allclose(servo_lag_s(robot.model, legs), LEG_SERVO_LAG_S)


def test_a_servo_lag_is_refused_for_an_actuator_that_is_no_position_servo() -> None:
    model = mujoco.MjModel.from_xml_string(MOTOR_MODEL)
    with pytest.raises(ValueError, match=r"actuators \[0\] are not position servos"):
        servo_lag_s(model, [0])


def test_the_leg_joint_velocity_gives_the_sole_the_twist() -> None:
    rng = np.random.default_rng(0)
    jacobian = rng.normal(size=(6, 6)) + 3.0 * np.eye(6)
    twist = rng.normal(size=6)
    qdot = leg_joint_velocity(jacobian, twist, damping=1e-6)
    np.testing.assert_allclose(jacobian @ qdot, twist, atol=1e-9)
    np.testing.assert_array_equal(leg_joint_velocity(jacobian, np.zeros(6), 1e-3), np.zeros(6))


def test_the_leg_joint_velocity_stays_bounded_at_a_singular_leg() -> None:
    jacobian = np.eye(6)
    jacobian[0, 0] = 0.0  # a stretched knee: no motion along the leg
    damping = 1e-3
    qdot = leg_joint_velocity(jacobian, np.array([1.0, 0, 0, 0, 0, 0]), damping)
    assert np.all(np.isfinite(qdot))
    np.testing.assert_allclose(qdot, 0.0, atol=1e-12)


def test_a_jacobian_that_does_not_match_the_twist_is_refused() -> None:
    with pytest.raises(ValueError, match=r"jacobian \(6, 6\) does not match twist \(3,\)"):
        leg_joint_velocity(np.eye(6), np.zeros(3), 1e-3)


@pytest.mark.parametrize("side", ["right", "left"])
def test_the_sole_jacobian_matches_finite_differences(robot: HumanoidModel, side: str) -> None:
    model = robot.model
    data = robot.make_data()
    leg = robot.limbs[f"{side[0].upper()}LEG"]
    site = robot.feet[side].sole_site_id  # type: ignore[index]
    jacobian = sole_jacobian(model, data, site, leg.dof_adr)
    for column, qpos_adr in enumerate(leg.qpos_adr):
        moved = mujoco.MjData(model)
        moved.qpos[:] = data.qpos
        moved.qpos[qpos_adr] += FD_STEP_RAD
        mujoco.mj_kinematics(model, moved)
        linear = (moved.site_xpos[site] - data.site_xpos[site]) / FD_STEP_RAD
        before = data.site_xmat[site].reshape(3, 3)
        after = moved.site_xmat[site].reshape(3, 3)
        skew = (after @ before.T - np.eye(3)) / FD_STEP_RAD  # [ω]× to first order
        angular = np.array([skew[2, 1], skew[0, 2], skew[1, 0]])
        np.testing.assert_allclose(jacobian[:3, column], linear, atol=1e-5)
        np.testing.assert_allclose(jacobian[3:, column], angular, atol=1e-5)


SWING_PERIOD_S = 0.5
"""The step period of the swing-tracking walk, s (0.2 m strides: the swing foot at 1.9 m/s)."""
SWING_STRIDE_M = 0.2
SWING_STEPS = 5
"""Steps walked (the first swings start slower), then the walk is measured."""
MAX_LAG_WITH_M = 0.02
"""With the feed-forward, the swing foot stays this close to its plan, m (measured 1 cm)."""
MIN_LAG_WITHOUT_M = 0.06
"""Without, it trails it by more than this, m (measured 9 cm: 50 ms × 1.9 m/s)."""


def swing_lag_m(feedforward: bool) -> float:
    """The largest horizontal distance of a swinging sole from its plan, m, over
    ``SWING_STEPS`` MPC steps of ``SWING_STRIDE_M`` every ``SWING_PERIOD_S``."""
    from tests.benchmarks.bench_push import (
        STEP_S,
        WISH_FROM_S,
        Variant,
        make_site,
        scripted_wish,
        step_site,
    )

    site = make_site("mpc", SWING_PERIOD_S, Variant(swing_feedforward=feedforward))
    assert site.walker is not None
    walker = site.walker
    clock = {"t": 0.0}

    def wish(t: float, _site: object) -> tuple[float, float, float]:
        return (SWING_STRIDE_M, 0.0, 0.0) if t >= WISH_FROM_S else (0.0, 0.0, 0.0)

    lag = 0.0
    k = 0
    with scripted_wish(site, wish, clock):
        while walker.steps_taken < SWING_STEPS:
            clock["t"] = k * STEP_S
            step_site(site, k)
            k += 1
            assert not site.fell
            ref = site.walk_ref
            if ref is None:
                continue
            for side in ("right", "left"):
                if not ref.feet[side].in_contact:
                    sole = site.sim.site_xpos[site.robot.feet[side].sole_site_id]
                    lag = max(lag, float(np.hypot(*(sole[:2] - ref.feet[side].position[:2]))))
    return lag


@pytest.mark.slow
def test_the_feedforward_makes_the_swing_foot_follow_its_plan_at_half_second_steps() -> None:
    """The swing foot's lag behind its plan, 0.2 m strides every 0.5 s (MPC): without the
    feed-forward the servos' 50 ms; with it, within 2 cm."""
    without = swing_lag_m(feedforward=False)
    with_ = swing_lag_m(feedforward=True)
    assert without > MIN_LAG_WITHOUT_M, without
    assert with_ < MAX_LAG_WITH_M, with_
