"""The robot's controller on its own: built and stepped with no bus, no site context and no
participant, its sensors an ``MjData`` of the robot (sides.slave.controller)."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from sides.slave.config import CONFIG
from sides.slave.controller import AdmittanceDamping, RobotController
from sides.slave.robot import HumanoidModel
from sides.slave.soles import foot_tilt_rad
from sides.slave.tasks.gripper import GRIPPER_JOINTS

DAMPING = AdmittanceDamping(translation_N_s_per_m=100.0, rotation_N_m_s_per_rad=10.0)


def _controller(walking: bool = False, **kwargs: object) -> tuple[RobotController, mujoco.MjData]:
    robot = HumanoidModel()
    sensed = robot.make_data(CONFIG.start_keyframe)
    return RobotController(robot, sensed, CONFIG, DAMPING, walking=walking, **kwargs), sensed


def _simulate(controller: RobotController, sim: mujoco.MjData, periods: int) -> None:
    """The physics under the controller: each period's servo references ramped over the
    period's physics steps, as the robot's servo layer does (no collaborator)."""
    robot = controller.robot
    every = round(controller.control_dt_s / robot.model.opt.timestep)
    for _ in range(periods):
        controller.step(sim)
        start = sim.ctrl[robot.actuator_ids].copy()
        goal = controller.servo_references()
        for i in range(every):
            sim.ctrl[robot.actuator_ids] = start + (i + 1) / every * (goal - start)
            mujoco.mj_step(robot.model, sim)


def test_the_controller_holds_the_robot_standing_in_the_physics() -> None:
    """Two seconds of physics under the controller alone: the robot stays up, the feet task
    exact in the controller's model, the feet flat and the waist where it was."""
    controller, sim = _controller()
    robot = controller.robot
    waist0 = sim.site_xpos[robot.waist_site_id].copy()
    _simulate(controller, sim, 400)
    errors = controller.task_errors()
    assert errors["feet"] < 1e-4 and errors["com"] < 1e-3
    assert max(foot_tilt_rad(robot, sim, f) for f in ("right", "left")) < np.radians(1.0)
    assert np.linalg.norm(sim.site_xpos[robot.waist_site_id] - waist0) < 0.02
    assert controller.stack.solve_ms > 0.0


def test_the_first_period_asks_for_no_motion_but_the_grippers_opening() -> None:
    """Every target is where the robot stands except the grippers' (open, aperture 1): the
    first period's references are the start's, the grippers' moving toward open."""
    controller, sensed = _controller()
    robot = controller.robot
    names = [
        mujoco.mj_id2name(robot.model, mujoco.mjtObj.mjOBJ_ACTUATOR, int(i))
        for i in robot.actuator_ids
    ]
    body = np.array([name not in GRIPPER_JOINTS for name in names])
    before = controller.servo_references()
    controller.step(sensed)
    after = controller.servo_references()
    np.testing.assert_allclose(after[body], before[body], atol=2e-4)
    assert np.all(np.abs(after[~body] - before[~body]) > 1e-3)


def test_commands_are_saturated_and_counted_and_reach_the_head_and_grippers() -> None:
    """A wrench beyond ``max_reference_force_N`` is capped in norm and counted per hand; the
    head and gripper targets are taken as sent."""
    controller, _ = _controller()
    cap = CONFIG.max_reference_force_N
    big = np.array([3.0 * cap, 4.0 * cap, 0.0, 0.0, 0.0, 0.0])
    head = np.array([np.sqrt(0.5), 0.0, np.sqrt(0.5), 0.0])
    controller.command({"right": big, "left": np.zeros(6)}, head, (0.2, 0.9))
    f_ref = controller.hands.f_ref["right"]
    assert np.linalg.norm(f_ref[:3]) == pytest.approx(cap)
    np.testing.assert_allclose(f_ref[:3] / cap, [0.6, 0.8, 0.0])
    assert controller.hands.saturated == {"right": 1, "left": 0}
    assert controller.stack.gripper.aperture.tolist() == pytest.approx([0.2, 0.9])
    np.testing.assert_allclose(controller.stack.head.target_quat, head)


def test_a_scripted_step_rule_walks_the_pattern_generator_forward() -> None:
    """The step rule is the controller's seam for a known walk: a wish of 0.1 m forward
    reaches the pattern generator, which decides footprints ahead of the feet and walks."""
    wishes: list[tuple[float, float, float]] = []

    def forward(*_args: object) -> tuple[float, float, float]:
        wishes.append((0.1, 0.0, 0.0))
        return wishes[-1]

    controller, sim = _controller(walking=True, step_rule=forward)
    walking = controller.walking
    assert walking is not None
    x0 = {
        s: float(sim.site_xpos[controller.robot.feet[s].sole_site_id][0]) for s in ("right", "left")
    }
    _simulate(controller, sim, 300)  # 1.5 s
    assert wishes and walking.step_wish == (0.1, 0.0, 0.0)
    assert walking.walk_ref is not None and walking.walk_ref.walking
    assert any(foot.x_m > x0[foot.side] + 0.05 for _, foot in walking.walker.decisions)


def test_the_hand_inertia_by_the_factorization_is_the_dense_formula() -> None:
    """Λ = (J A⁻¹ Jᵀ)⁻¹ of eq. (7) from ``mj_solveM`` on A's factorization equals the dense
    formula with A⁻¹ = inv(A) (to round-off), at random configurations of the arms and legs."""
    controller, _ = _controller()
    state, inertia = controller.state, controller.inertia
    rng = np.random.default_rng(3)
    q0 = state.q.copy()
    for _ in range(5):
        q = q0.copy()
        q[7:] += rng.uniform(-0.3, 0.3, size=q.size - 7)
        state.update(q)
        a = inertia.update().copy()
        for hand in ("right", "left"):
            lam = inertia.hand(hand)
            j = inertia.jacobian
            dense = np.linalg.inv(j @ np.linalg.inv(a) @ j.T)
            np.testing.assert_allclose(lam, (dense + dense.T) / 2.0, rtol=1e-9, atol=1e-12)
            np.testing.assert_array_equal(lam, lam.T)
