"""The robot's controller: one 5 ms control period from the robot's sensors to its servos.

Every period (the robot's loop; physics at 1 ms, DESIGN.md §2):

1. the controller's own kinematic state (the joint references integrated so far, with the
   free-floating waist the feet tasks imply) is updated (:class:`RobotState`), the ankle
   sensors read, the loaded foot found, and the map from the sensed world into the
   controller's (:func:`~sides.slave.walking.estimator.sensed_to_controller`); A, the
   joint-space inertia, is computed (:class:`.JointSpaceInertia`);
2. the hands' admittances move the hand tasks (:class:`.HandsControl`, eq. (4), (7));
3. walking on, the step decision and the pattern generator's period (:class:`.WalkingControl`)
   move the feet, the upright tasks and the CoM's base; the stabilizer adds its offset to the
   CoM task's target (:class:`.Balance`);
4. the stack is solved with W = A (:class:`.RobotStack`, eq. (5)–(7)) and q̇ integrated into
   the joint references of the position servos (:meth:`RobotController.servo_references`).

The controller knows no bus, no site and no scenario file: its inputs are the robot's sensors
(an ``MjData`` read for its sensors, encoders and the kinematics of the grasp points, as the
robot's own state estimate would give them) and the master's commands
(:meth:`RobotController.command`); its output the servo references. The site composes it with
the physics, the link, the cameras and the telemetry.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable

import mujoco
import numpy as np

from sides.geometry import Pose as RigidPose
from sides.slave.config import SlaveSiteConfig
from sides.slave.controller.balance import Balance
from sides.slave.controller.hands import AdmittanceDamping, HandsControl
from sides.slave.controller.inertia import JointSpaceInertia
from sides.slave.controller.stack import HANDS, RobotStack
from sides.slave.controller.walking import StepRule, WalkingControl
from sides.slave.robot import HumanoidModel
from sides.slave.sensors import Wrench, ankle_wrenches
from sides.slave.tasks import RobotState
from sides.slave.walking import decide_step
from sides.slave.walking.estimator import loaded_foot, sensed_to_controller
from sides.slave.walking.footsteps import Side

PHASES = ("sense", "hands", "walking", "balance", "stack")
"""The parts of a period, in order, timed in :attr:`RobotController.phase_ms`: the
measurements (kinematics, sensors, A), the hands' admittances, the step decision and the
pattern generator (0 standing), the stabilizer's CoM target, the solve and its integration."""


class RobotController:
    """The Stack of Tasks with the hands, balance and walking around it (module docstring)."""

    def __init__(
        self,
        robot: HumanoidModel,
        sensed: mujoco.MjData,
        config: SlaveSiteConfig,
        damping: AdmittanceDamping,
        *,
        walking: bool,
        pattern_generator: str = "preview",
        step_rule: StepRule = decide_step,
        log: logging.Logger | logging.LoggerAdapter[logging.Logger] | None = None,
        clock: Callable[[], float] = time.perf_counter,
    ) -> None:
        """The controller of ``robot`` standing as ``sensed`` has it (its configuration is
        the controller's model at the start); ``damping`` is the hands' admittance B;
        ``walking``: the step decision and the pattern generator (``pattern_generator``:
        ``preview`` or ``mpc``) run, with ``step_rule`` deciding the steps. ``clock`` (s)
        times the periods' parts (a benchmark may give the thread's CPU time)."""
        self.robot = robot
        self.config = config
        self.clock = clock
        self.phase_ms = dict.fromkeys(PHASES, 0.0)
        """The last period's parts (:data:`PHASES`), ms by :attr:`clock`."""
        model = robot.model
        self.control_every = round(config.control_period_s / float(model.opt.timestep))
        """The physics steps in one control period."""
        self.control_dt_s = self.control_every * float(model.opt.timestep)
        """The control period, s: a whole number of physics steps."""
        self.state = RobotState(model, q=sensed.qpos.copy())
        self.stack = RobotStack(robot, self.state, config, clock)
        self.inertia = JointSpaceInertia(robot, self.state)
        self.hands = HandsControl(
            robot, self.stack, self.inertia, config, damping, self.control_dt_s
        )
        soles = [self.stack.site_pose(s).position for s in ("rsole", "lsole")]
        self.balance = Balance(
            robot,
            self.state,
            self.stack.com.target.copy(),
            (soles[0][:2] + soles[1][:2]) / 2.0,  # the feet's centre
            config,
            self.control_dt_s,
            # With walking on, the pattern generator plans the lean against the hands.
            plan_feedforward=walking and config.walking.plan_hand_lean,
        )
        self.walking = (
            WalkingControl(
                robot,
                self.stack,
                self.balance.com_start_m,
                config,
                pattern_generator,
                self.control_dt_s,
                self._grasp_positions(sensed),
                step_rule,
                log,
                clock,
            )
            if walking
            else None
        )
        #: The sensed world → the controller's (its soles where it planted them), this period
        #: (sides.slave.walking.estimator.sensed_to_controller); the two agree at the start.
        self.sensed_to_controller = RigidPose.identity()
        self.stance_foot: Side = "right"
        """The foot the ankle sensors find loaded, this period."""
        self.ankles: dict[Side, Wrench] = {}
        """The ankle sensors' wrenches, this period."""
        self.joints_at_limit = 0
        """The joints the last solve held at a bound."""
        self.limit_loop_unconverged = 0
        """Clamping loops that ran out of solves, so far (a count)."""
        # The servo references' entries and the joints' qpos they take, limb by limb.
        order = [
            np.arange(robot.actuator_ids.size)[robot.reference_slices[name]] for name in robot.limbs
        ]
        self._reference_order = np.concatenate(order)
        self._reference_qpos = np.concatenate([limb.qpos_adr for limb in robot.limbs.values()])

    def command(
        self,
        wrenches: dict[Side, np.ndarray],
        head_quat: np.ndarray,
        grippers: tuple[float, float],
    ) -> None:
        """The master's commands: each hand's reference wrench (6,) (saturated:
        :meth:`HandsControl.command`), the head's orientation (w, x, y, z) and the grippers'
        apertures (right, left)."""
        for hand in HANDS:
            self.hands.command(hand, wrenches[hand])
        self.stack.head.set_target(head_quat)
        self.stack.gripper.set_target(list(grippers))

    def step(self, sensed: mujoco.MjData) -> None:
        """One control period from the sensors in ``sensed`` (module docstring, steps 1–4);
        :meth:`servo_references` has the servos' new references afterwards."""
        clock, phase = self.clock, self.phase_ms
        began = clock()
        inertia = self._sense(sensed)
        sensed_at = clock()
        hand_wrenches = self.hands.update(sensed, self.sensed_to_controller)
        hands_at = clock()
        if self.walking is None:
            base, velocity = self.balance.com_start_m, np.zeros(3)
        else:
            com, com_velocity = self.balance.measured_com(sensed, self.stance_foot)
            intent = (self.hands.intent["right"] + self.hands.intent["left"]) / 2
            ref, was_walking = self.walking.step(
                self._grasp_positions(sensed),
                intent,
                self.hands.blocked,
                com,
                com_velocity,
                self.balance.stabilizer.plan_lean_m,
            )
            self.stack.follow_walk(ref, was_walking, self.control_dt_s)
            self.balance.zmp_ref_m = ref.zmp_m.copy()
            base, velocity = ref.com_m, ref.com_velocity_m_s
        walked_at = clock()
        target, feedforward = self.balance.com_reference(
            base,
            velocity,
            sensed,
            self.ankles,
            self.sensed_to_controller,
            hand_wrenches,
            self.stack.upper_com_velocity(),
        )
        self.stack.set_com(target, feedforward)
        balanced_at = clock()
        qdot = self.stack.solve(inertia)
        clamp = self.stack.last_clamp
        if clamp is not None:
            self.joints_at_limit = int(clamp.clamped.sum())
            if not clamp.converged:
                self.limit_loop_unconverged += 1
        self.state.integrate(qdot, self.control_dt_s)
        ended = clock()
        phase["sense"] = (sensed_at - began) * 1e3
        phase["hands"] = (hands_at - sensed_at) * 1e3
        phase["walking"] = (walked_at - hands_at) * 1e3
        phase["balance"] = (balanced_at - walked_at) * 1e3
        phase["stack"] = (ended - balanced_at) * 1e3

    def _sense(self, sensed: mujoco.MjData) -> np.ndarray:
        """Step 1: the controller's kinematics (once), the ankle sensors (tared once), the
        loaded foot, the sensed → controller map, and A; returns A."""
        self.state.update()
        self.ankles = ankle_wrenches(self.robot, sensed)
        self.stance_foot = loaded_foot(self.robot, sensed, self.ankles)
        self.sensed_to_controller = sensed_to_controller(
            self.robot, sensed, self.state.data, self.stance_foot
        )
        return self.inertia.update()

    def _grasp_positions(self, sensed: mujoco.MjData) -> list[np.ndarray]:
        """The right and left grasp points as sensed (views, world).

        The step decision reads them here, not mapped into the controller's world as the
        stabilizer's ZMP is: it follows the hands where the operator and the person have
        moved them, so the next steps make up the feet's slip behind the plan. (Mapped, the
        slip stays, and walk-together's hand tracking went from 4.0 to 5.8 cm RMS.)"""
        return [sensed.site_xpos[self.robot.hands[h].grasp_site_id] for h in HANDS]

    def servo_references(self) -> np.ndarray:
        """The position servos' references (one per actuator, in the actuators' order): the
        controller's joint positions after the last period."""
        target = np.empty(self.robot.actuator_ids.size)
        target[self._reference_order] = self.state.q[self._reference_qpos]
        return target

    def task_errors(self) -> dict[str, float]:
        """|e| per level of the stack (:meth:`RobotStack.task_errors`)."""
        return self.stack.task_errors()

    def close(self) -> None:
        """Release the hands' FMUs."""
        self.hands.close()
