"""What a simulated person is made of: its two arms, the scenario parameters it reads
(:class:`OperatorParameters`) and the body settings the scenario does not carry
(:class:`OperatorConfig`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Literal, Protocol

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from sides.bus.messages import IDENTITY, Quaternion
from sides.geometry import FloatArray, Vec3

if TYPE_CHECKING:
    from sides.scenario import Gripper, Head, PathPoint

__all__ = ["ARMS", "Arm", "OperatorConfig", "OperatorParameters"]

Arm = Literal["right", "left"]
"""One of the two arms (haptic handles)."""

ARMS: tuple[Arm, ...] = ("right", "left")
"""The arms, in the order ``master/out`` lists them."""


class OperatorParameters(Protocol):
    """What :class:`sides.human.operator.Operator` reads of its scenario block:
    ``master.operator`` (:class:`sides.scenario.Operator`), or the collaborator's seen as one."""

    role: Literal["leader", "follower"]
    stiffness_N_per_m: float
    damping_Ns_per_m: float
    path: list[PathPoint]
    gripper: Gripper
    head: Head


class OperatorConfig(BaseModel):
    """Settings of the operator model that the scenario does not carry (the human's body).

    Distances are in the body frame: x forward, y to the left, z up from the floor.
    """

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    right_hand_offset_m: Vec3 = Field(
        (0.35, -0.25, 1.05),
        description="Where the right hand wants to be, body frame, m: forearms forward, "
        "shoulder-width apart, at handle height.",
    )
    left_hand_offset_m: Vec3 = Field(
        (0.35, 0.25, 1.05), description="Where the left hand wants to be, body frame, m."
    )
    right_hand_quat_in_body: Quaternion = Field(
        IDENTITY, description="Wanted orientation of the right hand in the body frame (w,x,y,z)."
    )
    left_hand_quat_in_body: Quaternion = Field(
        IDENTITY, description="Wanted orientation of the left hand in the body frame (w,x,y,z)."
    )
    rotational_stiffness_Nm_per_rad: float = Field(
        10.0, ge=0, description="Rotational grip stiffness K_rot per hand (wrist), N·m/rad."
    )
    rotational_damping_Nms_per_rad: float = Field(
        0.5, ge=0, description="Rotational grip damping D_rot per hand, N·m·s/rad."
    )
    max_force_N: float = Field(
        80.0, gt=0, description="Largest force a hand applies (norm cap of f), N."
    )
    max_torque_Nm: float = Field(
        8.0, gt=0, description="Largest torque a hand applies (norm cap of τ), N·m."
    )
    body_damping_Ns_per_m: float = Field(
        200.0,
        gt=0,
        description="Follower body damping B_body: v += f_felt / B_body, N·s/m "
        "(200: a 20 N pull walks the follower at 0.1 m/s).",
    )
    body_yaw_damping_Nms_per_rad: float = Field(
        50.0, gt=0, description="Follower yaw damping B_yaw: ψ̇ += τ_felt,z / B_yaw, N·m·s/rad."
    )
    leader_body_damping_Ns_per_m: float = Field(
        400.0,
        gt=0,
        description="Leader body damping B_lead: a leader walks its path but gives way to what "
        "holds it back, v += f_felt / B_lead − d / T_return, N·s/m (400: a 20 N drag slows "
        "the leader by 0.05 m/s).",
    )
    leader_body_yaw_damping_Nms_per_rad: float = Field(
        100.0, gt=0, description="Leader yaw damping: ψ̇ += τ_felt,z / B_lead,yaw, N·m·s/rad."
    )
    leader_return_time_s: float = Field(
        5.0,
        gt=0,
        description="How fast a leader who gave way comes back to its path: the drift d from "
        "it decays with this time constant, s.",
    )
    max_body_speed_m_per_s: float = Field(
        1.0, gt=0, description="Cap of the body's compliance speed (a walking pace), m/s."
    )
    max_body_yaw_rate_rad_per_s: float = Field(
        1.0, gt=0, description="Cap of the body's compliance yaw rate, rad/s."
    )

    def body_damping(self, role: Literal["leader", "follower"]) -> tuple[float, float]:
        """How a body in ``role`` yields: (B N·s/m, B_yaw N·m·s/rad)."""
        if role == "leader":
            return self.leader_body_damping_Ns_per_m, self.leader_body_yaw_damping_Nms_per_rad
        return self.body_damping_Ns_per_m, self.body_yaw_damping_Nms_per_rad

    def hand_offset_m(self, arm: Arm) -> FloatArray:
        """The wanted hand position of ``arm`` in the body frame, m."""
        return np.array(self.right_hand_offset_m if arm == "right" else self.left_hand_offset_m)

    def hand_quat_in_body(self, arm: Arm) -> FloatArray:
        """The wanted hand orientation of ``arm`` in the body frame."""
        q = self.right_hand_quat_in_body if arm == "right" else self.left_hand_quat_in_body
        return np.array(q)
