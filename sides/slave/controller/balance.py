"""Balance: the CoM task's target from the stabilizer, and the CoM the robot's sensors give.

The CoM reference is the standing CoM (or the pattern generator's, when walking) plus the
stabilizer's offset (x, y) (:mod:`sides.slave.walking.stabilizer`), which keeps the ZMP
measured at the ankles on its reference against the hand wrenches measured; its feed-forward
is the offset's rate, the generator's CoM velocity, less the CoM velocity the arms, grippers
and head give it (the CoM task may not use them).
"""

from __future__ import annotations

import mujoco
import numpy as np

from sides.geometry import Pose as RigidPose
from sides.slave.config import SlaveSiteConfig
from sides.slave.robot import FEET, HumanoidModel
from sides.slave.sensors import Wrench, zmp_from_ankle_sensors
from sides.slave.tasks import RobotState
from sides.slave.walking import BalanceStabilizer, HandWrench
from sides.slave.walking.estimator import ComEstimator
from sides.slave.walking.footsteps import Side


class Balance:
    """The stabilizer and the CoM estimator of the robot (module docstring)."""

    def __init__(
        self,
        robot: HumanoidModel,
        state: RobotState,
        com_start_m: np.ndarray,
        zmp_start_m: np.ndarray,
        config: SlaveSiteConfig,
        control_dt_s: float,
        plan_feedforward: bool,
    ) -> None:
        """Standing with the CoM at ``com_start_m`` (3,) and the ZMP reference at
        ``zmp_start_m`` (2,); ``plan_feedforward``: the pattern generator plans the lean
        against the hands (walking), not the stabilizer."""
        self.robot = robot
        self.state = state
        model = robot.model
        self.stabilizer = BalanceStabilizer(
            float(model.body_subtreemass[robot.waist_body_id]),
            float(com_start_m[2]),
            control_dt_s,
            config.stabilizer,
            gravity_m_s2=float(-model.opt.gravity[2]),
            plan_feedforward=plan_feedforward,
        )
        self.com_start_m = np.array(com_start_m, dtype=float)
        """The standing CoM reference (3,), m."""
        self.zmp_ref_m = np.array(zmp_start_m, dtype=float)
        """The ZMP reference (2,) m: the feet's centre standing, the generator's walking."""
        self.com_estimator = ComEstimator(robot, control_dt_s, config.com_estimator)

    def measured_com(self, sensed: mujoco.MjData, stance: Side) -> tuple[np.ndarray, np.ndarray]:
        """The CoM and its velocity (x, y) as the robot's sensors give them (encoders, IMU,
        the loaded foot ``stance`` on its footprint: sides.slave.walking.estimator), less the
        stabilizer's offset (its deliberate shift, not the pattern generator's to undo)."""
        planted = {
            side: self.state.data.site_xpos[self.robot.feet[side].sole_site_id] for side in FEET
        }
        com, velocity = self.com_estimator.update(sensed, planted, stance)
        return com[:2] - self.stabilizer.offset_m, velocity[:2]

    def com_reference(
        self,
        base_m: np.ndarray,
        velocity_m_s: np.ndarray,
        sensed: mujoco.MjData,
        ankles: dict[Side, Wrench],
        sensed_to_controller: RigidPose,
        hand_wrenches: list[HandWrench],
        upper_velocity_m_s: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray]:
        """The CoM target (3,) and feed-forward (3,): ``base_m`` + the stabilizer's offset,
        and ``velocity_m_s`` + its rate − ``upper_velocity_m_s``. The ZMP from the ankle
        sensors (``ankles``) is mapped into the controller's world, as its reference is."""
        zmp = np.asarray(zmp_from_ankle_sensors(self.robot, sensed, ankles))
        if np.isfinite(zmp).all():  # in the controller's world, as the reference
            zmp = sensed_to_controller.transform_point([zmp[0], zmp[1], 0.0])[:2]
        offset, rate = self.stabilizer.update(self.zmp_ref_m, zmp, hand_wrenches)
        target = np.array(base_m, dtype=float)
        target[:2] += offset
        feedforward = velocity_m_s + np.array([rate[0], rate[1], 0.0]) - upper_velocity_m_s
        return target, feedforward
