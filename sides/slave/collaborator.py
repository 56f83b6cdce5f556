"""The simulated collaborator at the robot site (paper Sec. V, Fig. 6 and 7).

A person stands in front of the robot and holds both of its hands (or the shared
object the hands hold). The model is the same person as the operator
(:class:`sides.human.operator.Operator`): the body walks the scenario path
(``slave.collaborator.path``, world frame of the robot site), each hand is a
spring–damper toward where the person wants it,

    f = K (p_want − p_hand) + D (v_want − v_hand),   capped at a human force,

and the role decides who leads (Fig. 6, 7):

- ``follower`` (the default; Fig. 6): the person holds loosely and is guided, the
  body yields to the felt force (v += f_felt / B_body);
- ``leader`` (Fig. 7): the body walks its path and guides the robot, giving way to what
  holds it back and coming back to its path (v += f_felt / B_lead − d / T_return;
  :mod:`sides.human.operator`): the person on site who "notices oscillations caused by the
  walking pattern generator more quickly and reacts immediately" (Sec. V-B).

What differs from the operator is only where the hands want to be: the person
faces the robot, so the robot's *right* hand is in the person's *left* hand, in
front of the person at the height of the robot's hands. The forces are applied
in the physics at the robot's grasp sites, so the wrist sensors measure them.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import numpy.typing as npt
from pydantic import BaseModel, ConfigDict, Field

from sides.bus.messages import IDENTITY, Quaternion
from sides.geometry import Pose
from sides.human.operator import Arm, Operator, OperatorConfig, OperatorOutput
from sides.scenario import Collaborator as ScenarioCollaborator
from sides.scenario import Gripper, Head

Vec3 = tuple[float, float, float]


class CollaboratorConfig(BaseModel):
    """The collaborator's body and grip (what the scenario does not set).

    Distances in the person's body frame: x forward (toward the robot), y to the
    person's left, z up from the floor. "right"/"left" name the *robot's* hands.
    """

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    robot_right_hand_m: Vec3 = Field(
        (0.30, 0.20, 0.85),
        description="Where the person holds the robot's right hand (in the person's left "
        "hand), body frame, m.",
    )
    robot_left_hand_m: Vec3 = Field(
        (0.30, -0.20, 0.85),
        description="Where the person holds the robot's left hand, body frame, m.",
    )
    robot_right_hand_quat: Quaternion = Field(
        IDENTITY,
        description="The orientation the person holds the robot's right hand in, "
        "body frame (w, x, y, z).",
    )
    robot_left_hand_quat: Quaternion = Field(
        IDENTITY, description="The orientation the person holds the robot's left hand in."
    )
    max_force_N: float = Field(60.0, gt=0, description="Largest force one hand applies, N.")
    body_damping_Ns_per_m: float = Field(
        150.0, gt=0, description="Follower body damping B_body: v += f_felt / B_body, N·s/m."
    )
    leader_body_damping_Ns_per_m: float = Field(
        OperatorConfig.model_fields["leader_body_damping_Ns_per_m"].default,
        gt=0,
        description="Leader body damping B_lead (v += f_felt / B_lead − d / T_return), N·s/m: "
        "the operator's; a test that wants a person who pushes through sets it high.",
    )
    rotational_stiffness_Nm_per_rad: float = Field(
        5.0,
        ge=0,
        description="Twist stiffness of the person's grip and wrist, N·m/rad (an estimate: "
        "half the operator's, a loose grip; it keeps the hands' orientations, which the "
        "robot's pure-damper admittance (eq. 4) would let drift under any torque).",
    )
    rotational_damping_Nms_per_rad: float = Field(
        0.3, ge=0, description="Rotational grip damping, N·m·s/rad."
    )

    def as_person(self) -> OperatorConfig:
        """The same person model as the operator's, with this body and grip."""
        return OperatorConfig(
            right_hand_offset_m=self.robot_right_hand_m,
            left_hand_offset_m=self.robot_left_hand_m,
            right_hand_quat_in_body=self.robot_right_hand_quat,
            left_hand_quat_in_body=self.robot_left_hand_quat,
            max_force_N=self.max_force_N,
            body_damping_Ns_per_m=self.body_damping_Ns_per_m,
            leader_body_damping_Ns_per_m=self.leader_body_damping_Ns_per_m,
            rotational_stiffness_Nm_per_rad=self.rotational_stiffness_Nm_per_rad,
            rotational_damping_Nms_per_rad=self.rotational_damping_Nms_per_rad,
        )


class _AsOperator:
    """The scenario's collaborator seen through the operator's parameters (no grippers, no head)."""

    def __init__(self, c: ScenarioCollaborator) -> None:
        self.role = c.role
        self.stiffness_N_per_m = c.stiffness_N_per_m
        self.damping_Ns_per_m = c.damping_Ns_per_m
        self.path = c.path
        self.gripper = Gripper()
        self.head = Head()


class Collaborator:
    """The person holding the robot's hands; see the module docstring."""

    def __init__(self, config: CollaboratorConfig, scenario: ScenarioCollaborator) -> None:
        self.config = config
        self._person = Operator(config.as_person(), _AsOperator(scenario))

    def configure(self, scenario: ScenarioCollaborator) -> None:
        """New scenario parameters (an event changed ``slave.collaborator``)."""
        self._person.configure(_AsOperator(scenario))

    @property
    def role(self) -> str:
        """``leader`` or ``follower``."""
        return self._person.role

    def step(
        self, t_s: float, h_s: float, hands: Mapping[Arm, tuple[Pose, npt.ArrayLike]]
    ) -> OperatorOutput:
        """The person's wrenches on the robot's hands at ``t_s`` (world axes), body to t + h.

        ``hands``: per robot hand, its grasp pose and twist (linear, angular; world).
        """
        return self._person.step(t_s, h_s, hands)

    def forces(self, output: OperatorOutput) -> dict[Arm, np.ndarray]:
        """The forces (N, world) of an output, per robot hand."""
        return {arm: np.asarray(output.wrenches[arm][:3]) for arm in ("right", "left")}
