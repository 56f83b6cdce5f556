"""The hands: the master's reference wrenches, each hand's admittance, and the hand tasks.

Each hand's admittance, eq. (4) through the ``SlaveAdmittance`` FMU, is stepped every control
period with f = the wrench measured at the wrist (the hand's weight tared) + the master's
reference f_ref (saturated in norm), and M = Λ = (J A⁻¹ Jᵀ)⁻¹, the hand's apparent inertia of
eq. (7); its output r, ṙ moves the hand task's target (with ṙ as feed-forward), kept within
reach of the hand by the anti-windup of :mod:`sides.slave.hand_reference`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType

import mujoco
import numpy as np

from fmus.models.axes import AXES
from fmus.models.slave_admittance import SPEC as SLAVE_ADMITTANCE
from fmus.models.slave_admittance import lambda_inputs
from fmus.stepper import FmuStepper
from sides.geometry import Pose as RigidPose
from sides.human.operator import cap_norm
from sides.slave.config import SlaveSiteConfig
from sides.slave.controller.inertia import JointSpaceInertia
from sides.slave.controller.stack import HAND_SITES, HANDS, RobotStack
from sides.slave.hand_reference import HandReference
from sides.slave.robot import HumanoidModel
from sides.slave.sensors import hand_wrench
from sides.slave.walking import HandWrench
from sides.slave.walking.footsteps import Side

_UPPER = np.triu_indices(6)
"""The 21 upper-triangle entries of a symmetric 6×6, row-major (the FMU's Lambda_ij)."""


@dataclass(frozen=True)
class AdmittanceDamping:
    """The hands' admittance damping B of eq. (4): per translation axis N·s/m, per rotation
    axis N·m·s/rad (the scenario's ``slave.hand_admittance``)."""

    translation_N_s_per_m: float
    rotation_N_m_s_per_rad: float


@dataclass(frozen=True)
class AdmittanceIO:
    """Where the ``SlaveAdmittance`` FMU's vector inputs and outputs are (by name, once):
    the measured force and torque, the master's reference wrench, Λ's upper triangle
    (row-major, :data:`_UPPER`) in the inputs; the offset r and its rate ṙ in the outputs."""

    force: np.ndarray
    torque: np.ndarray
    reference: np.ndarray
    inertia: np.ndarray
    offset: np.ndarray
    rate: np.ndarray

    @classmethod
    def of(cls, stepper: FmuStepper) -> AdmittanceIO:
        """The indices in ``stepper``'s :attr:`~FmuStepper.inputs` and ``outputs``."""
        inputs = {name: i for i, name in enumerate(stepper.inputs)}
        outputs = {name: i for i, name in enumerate(stepper.outputs)}
        lambdas = [v.name for v in lambda_inputs()]
        if set(inputs) != {f"f_meas_{a}" for a in AXES} | {f"f_ref_{a}" for a in AXES} | set(
            lambdas
        ):
            raise ValueError(f"{stepper.spec.identifier}: unexpected inputs {stepper.inputs}")

        def at(table: dict[str, int], names: list[str]) -> np.ndarray:
            return np.array([table[n] for n in names], dtype=np.intp)

        return cls(
            force=at(inputs, [f"f_meas_{a}" for a in AXES[:3]]),
            torque=at(inputs, [f"f_meas_{a}" for a in AXES[3:]]),
            reference=at(inputs, [f"f_ref_{a}" for a in AXES]),
            inertia=at(inputs, lambdas),
            offset=at(outputs, [f"r_{a}" for a in AXES]),
            rate=at(outputs, [f"rdot_{a}" for a in AXES]),
        )


class HandsControl:
    """Both hands' admittances and the hand tasks' targets (module docstring)."""

    def __init__(
        self,
        robot: HumanoidModel,
        stack: RobotStack,
        inertia: JointSpaceInertia,
        config: SlaveSiteConfig,
        damping: AdmittanceDamping,
        control_dt_s: float,
    ) -> None:
        self.robot = robot
        self.stack = stack
        self.inertia = inertia
        self.config = config
        b_trans, b_rot = damping.translation_N_s_per_m, damping.rotation_N_m_s_per_rad
        parameters: dict[str, float | bool] = {f"B_{a}": b_trans for a in ("x", "y", "z")}
        parameters |= {f"B_{a}": b_rot for a in ("rx", "ry", "rz")}
        self.admittance = {
            hand: FmuStepper(
                SLAVE_ADMITTANCE,
                step_s=control_dt_s,
                parameters={"inertia_from_input": True, **parameters},
                name=f"hand_admittance_{hand}",
            )
            for hand in HANDS
        }
        self._io = AdmittanceIO.of(self.admittance[HANDS[0]])
        self._inputs = {h: np.zeros(len(self.admittance[h].inputs)) for h in HANDS}
        self.reference = {
            h: HandReference(
                stack.site_pose(HAND_SITES[h]),
                config.hand_max_position_error_m,
                config.hand_max_rotation_error_rad,
            )
            for h in HANDS
        }
        self.f_ref = {h: np.zeros(6) for h in HANDS}
        """The master's reference wrench per hand (6,), as saturated."""
        self.saturated = dict.fromkeys(HANDS, 0)
        """How many master wrenches were saturated, per hand."""
        #: Each hand's admittance velocity B⁻¹ f (m/s, world): where the forces move it.
        self.intent = {h: np.zeros(3) for h in HANDS}
        self._measured = {h: np.zeros(6) for h in HANDS}

    @property
    def measured(self) -> Mapping[Side, np.ndarray]:
        """The wrist wrench per hand (6,: force N, torque N·m about the grasp point) that the
        last :meth:`update` measured, in the sensed world: the environment's on the hand, the
        hand's weight tared (:func:`~sides.slave.sensors.hand_wrench`); zeros before it."""
        return MappingProxyType(self._measured)

    def command(self, hand: Side, wrench: np.ndarray) -> None:
        """The master's reference wrench for ``hand`` (6,): force and torque capped in norm at
        ``max_reference_force_N`` and ``max_reference_torque_Nm`` (counted in
        :attr:`saturated` when capped)."""
        cfg = self.config
        f = cap_norm(wrench[:3], cfg.max_reference_force_N)
        tau = cap_norm(wrench[3:], cfg.max_reference_torque_Nm)
        if not (np.allclose(f, wrench[:3]) and np.allclose(tau, wrench[3:])):
            self.saturated[hand] += 1
        self.f_ref[hand] = np.concatenate([f, tau])

    def update(self, sensed: mujoco.MjData, sensed_to_controller: RigidPose) -> list[HandWrench]:
        """One period for both hands: the wrist wrench, Λ (after the inertia's update), one
        step of the hand's admittance FMU (its inputs and outputs as vectors, in the FMU's
        order), and the hand task's target and feed-forward from its (r, ṙ). Returns the
        wrist wrenches where they act, in the controller's world (for the stabilizer)."""
        wrenches: list[HandWrench] = []
        turn = sensed_to_controller.rotation
        io = self._io
        for hand in HANDS:
            f_meas, tau_meas = hand_wrench(self.robot, sensed, hand)
            measured = self._measured[hand]  # in place: no array made in the 5 ms loop
            measured[:3] = f_meas
            measured[3:] = tau_meas
            grasp = sensed.site_xpos[self.robot.hands[hand].grasp_site_id]
            wrenches.append(
                HandWrench(
                    sensed_to_controller.transform_point(grasp), turn @ f_meas, turn @ tau_meas
                )
            )
            inputs = self._inputs[hand]
            inputs[io.force] = f_meas
            inputs[io.torque] = tau_meas
            inputs[io.reference] = self.f_ref[hand]
            inputs[io.inertia] = self.inertia.hand(hand)[_UPPER]
            out = self.admittance[hand].step_vector(inputs)
            r, rdot = out[io.offset], out[io.rate]
            self.intent[hand] = rdot[:3]
            target, feedforward, _ = self.reference[hand].target(
                r, rdot, self.stack.grasp_pose(hand)
            )
            self.stack.set_hand(hand, target, feedforward)
        return wrenches

    def blocked(self, pace_m: np.ndarray) -> bool:
        """True if a hand is held back at the end of its reach in the direction of the pace
        (forward, left) m (its reference ran ahead of it: sides.slave.hand_reference)."""
        pace = np.array([pace_m[0], pace_m[1], 0.0])
        return any(
            (d := self.reference[h].blocked_direction) is not None and float(d @ pace) > 0.0
            for h in HANDS
        )

    def close(self) -> None:
        """Release the FMUs."""
        for stepper in self.admittance.values():
            stepper.close()
