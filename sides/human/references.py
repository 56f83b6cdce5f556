"""What a simulated operator sends the robot besides its grip, and a step's whole output.

- **Head.** ``q_head = q_z(ψ_body + head.yaw_rad) ⊗ q_y(head.pitch_rad)`` in the world frame
  (positive pitch looks down): the head reference sent to the robot.
- **Grippers.** The aperture references of ``master.operator.gripper``; scenario events set
  them (:meth:`HeadAndGrippers.set_gripper`, or
  :meth:`sides.human.operator.Operator.configure` with the new scenario block), and every
  step reads the current ones.

:class:`OperatorOutput` gathers one step's wrenches and these references into the
``master/out`` message (DESIGN.md §2).
"""

from __future__ import annotations

from dataclasses import dataclass

from sides.bus.messages import ArmReference, MasterOut
from sides.geometry import FloatArray, Pose, quat_canonical, quat_from_yaw_pitch
from sides.human.config import ARMS, Arm

__all__ = ["HeadAndGrippers", "OperatorOutput"]


class HeadAndGrippers:
    """The head and gripper references of a person (module docstring); all open, head
    straight, until set."""

    def __init__(self) -> None:
        self.gripper: dict[Arm, float] = {"right": 1.0, "left": 1.0}
        self.head_yaw_rad = 0.0
        self.head_pitch_rad = 0.0

    def set_gripper(self, right: float, left: float) -> None:
        """Set the gripper aperture references (0 closed .. 1 open), read by every step.

        Raises:
            ValueError: a value outside [0, 1].
        """
        for name, value in (("right", right), ("left", left)):
            if not 0.0 <= value <= 1.0:
                raise ValueError(f"gripper {name} reference must be in [0, 1], got {value!r}")
        self.gripper = {"right": float(right), "left": float(left)}

    def set_head(self, yaw_rad: float, pitch_rad: float) -> None:
        """Set the head references relative to the body (scenario ``head``), rad."""
        self.head_yaw_rad = float(yaw_rad)
        self.head_pitch_rad = float(pitch_rad)

    def head_quat(self, body_yaw_rad: float) -> FloatArray:
        """``q_z(ψ_body + head yaw) ⊗ q_y(head pitch)``, world frame."""
        return quat_from_yaw_pitch(body_yaw_rad + self.head_yaw_rad, self.head_pitch_rad)


def _wrench_tuple(w: FloatArray) -> tuple[float, float, float, float, float, float]:
    return (float(w[0]), float(w[1]), float(w[2]), float(w[3]), float(w[4]), float(w[5]))


@dataclass(frozen=True, eq=False)
class OperatorOutput:
    """What the operator does in one step (:meth:`sides.human.operator.Operator.step`), all
    at time ``t_s``.

    Attributes:
        t_s: the time the output was evaluated at, s.
        wrenches: per arm, force (N) and torque (N·m) applied at the handle, world axes (6).
        head_quat: the head orientation reference, world frame (w, x, y, z).
        gripper: per arm, the gripper aperture reference, 0 closed .. 1 open.
        body: the body pose on the floor, world frame.
        hand_targets: per arm, where the hand wants to be (world frame).
        felt_force_N: the reaction of the grips on the body, ``−Σ f``, world axes (3).
        felt_yaw_torque_Nm: its moment about the body's vertical axis, N·m.
        compliance_velocity: the follower's yield ``(ẋ, ẏ, ψ̇)`` from this step's felt wrench
            (zero for a leader), m/s and rad/s.
        saturated: per arm, whether the force or torque cap was hit.
    """

    t_s: float
    wrenches: dict[Arm, FloatArray]
    head_quat: FloatArray
    gripper: dict[Arm, float]
    body: Pose
    hand_targets: dict[Arm, Pose]
    felt_force_N: FloatArray
    felt_yaw_torque_Nm: float
    compliance_velocity: FloatArray
    saturated: dict[Arm, bool]

    def master_out(self, t_ns: int, seq: int) -> MasterOut:
        """The ``master/out`` message of DESIGN.md §2 carrying this output."""
        arms = {
            arm: ArmReference(wrench=_wrench_tuple(self.wrenches[arm]), gripper=self.gripper[arm])
            for arm in ARMS
        }
        head = quat_canonical(self.head_quat)
        return MasterOut(
            t_ns=t_ns,
            seq=seq,
            right=arms["right"],
            left=arms["left"],
            head=(float(head[0]), float(head[1]), float(head[2]), float(head[3])),
        )
