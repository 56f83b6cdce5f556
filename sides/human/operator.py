"""A simulated person with two spring–damper arms: the operator at the master site (paper
Sec. V; Fig. 6 leader, Fig. 7 follower), and the collaborator at the robot site.

The paper's operator walks in Munich holding the two handles of the mobile haptic
interface (Sec. IV); the collaborator in Tsukuba holds the robot's hands
(:mod:`sides.slave.collaborator` builds one from its scenario block). Here that person
is a pure, deterministic model (no MuJoCo), in parts:

- **Body.** A planar body ``(x, y, yaw)`` on the floor (z = 0) that walks the scenario
  path (``master.operator.path``, DESIGN.md §3): piecewise linear in position and in yaw
  between waypoints, held before the first and after the last
  (:class:`sides.human.path.PlanarPath`).
- **Hands.** A spring–damper per hand toward where it wants to be, a fixed offset from the
  body (:class:`sides.human.config.OperatorConfig`), capped at a human limit
  (:mod:`sides.human.grip`, which states the model).
- **Roles** (``role``). Either body yields to the felt wrench, the reaction of its grips,
  with the compliance velocity ``c = f_felt / B`` of :mod:`sides.human.grip`, integrated as
  a drift ``d += c·h`` on top of the path, so ``body = path(t) + d``. ``follower`` (Fig. 6's
  collaborator, Fig. 7's operator): the path is where it stands, B is low (``B_body``), it
  goes where it is guided. ``leader``: it walks its path and pulls the partner along, but it
  is a person and not a rail: it gives way to what holds it back, through the larger
  ``B_lead``, and comes back to its path once let go, ``ḋ = f_felt / B_lead − d / T_return``.
  The paper (Sec. V-B) names this reaction as what keeps the robot's body from oscillating
  when the collaborator leads: "the human collaborator on site notices oscillations caused
  by the walking pattern generator more quickly and reacts immediately". The operator's
  same reaction acts through the link's round trip (Fig. 6). The drift is kept when the role
  changes by an event, so the change is continuous. The hands' damping sees the body
  velocity of the previous step (a one-step reaction delay); :meth:`Operator.configure`
  checks that this explicit scheme converges.
- **Head and grippers.** The head orientation and gripper references sent to the robot
  (:mod:`sides.human.references`).

``Operator.step(t_s, h_s, handles)`` evaluates all of this at ``t_s`` for the handles'
current poses and twists and advances the body state to ``t_s + h_s``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Literal

import numpy as np
import numpy.typing as npt

from sides.geometry import FloatArray, Pose, Vec3, wrap_angle
from sides.human.config import ARMS, Arm, OperatorConfig, OperatorParameters
from sides.human.grip import Grip, Grips, cap_norm
from sides.human.path import PlanarPath
from sides.human.references import HeadAndGrippers, OperatorOutput

__all__ = [
    "ARMS",
    "Arm",
    "Grip",
    "Operator",
    "OperatorConfig",
    "OperatorOutput",
    "OperatorParameters",
    "PlanarPath",
    "cap_norm",
]

_TWIST_SIZE = 6
#: Spectral radius of the explicit body–grip iteration at or above which it diverges.
_STABILITY_LIMIT = 1.0


class Operator(HeadAndGrippers):
    """The simulated operator (module docstring for the model).

    Args:
        config: the body settings (:class:`OperatorConfig`).
        scenario_operator: the scenario's ``master.operator`` block
            (:class:`sides.scenario.Operator`): role, K, D, path, gripper, head.

    The body starts on the path (at its first waypoint's pose, or wherever the path is at the
    first step's time), with no drift.
    """

    def __init__(self, config: OperatorConfig, scenario_operator: OperatorParameters) -> None:
        super().__init__()
        self.config = config
        self._drift: Vec3 = (0.0, 0.0, 0.0)  # (x m, y m, yaw rad) on top of the path, world
        self._compliance: Vec3 = (0.0, 0.0, 0.0)  # last compliance velocity (ẋ, ẏ, ψ̇)
        self._grips = Grips(config)
        self.configure(scenario_operator)

    # -- run-time parameters -------------------------------------------------------------------

    def configure(self, scenario_operator: OperatorParameters) -> None:
        """Take (new) scenario parameters: role, K, D, path, gripper and head references.

        Called at start and after every scenario event that touches ``master.operator``; the
        body's drift is kept, so a role change is continuous.

        Raises:
            ValueError: a follower whose explicit body–grip loop would not converge (the
                grips' damping too large for B_body / B_yaw; the message names the values).
        """
        op = scenario_operator
        self.role: Literal["leader", "follower"] = op.role
        self.stiffness_N_per_m = float(op.stiffness_N_per_m)
        self.damping_Ns_per_m = float(op.damping_Ns_per_m)
        self.path = PlanarPath(op.path)
        # How the body yields in this role, and how fast it comes back to its path (a leader
        # does; a follower's path is where it stands, nothing to come back to): decided here,
        # where the role changes, not in the 1 kHz grip.
        c = self.config
        self._body_damping = c.body_damping(self.role)
        self._return_rate_per_s = 1.0 / c.leader_return_time_s if self.role == "leader" else 0.0
        self.set_gripper(float(op.gripper.right), float(op.gripper.left))
        self.set_head(float(op.head.yaw_rad), float(op.head.pitch_rad))
        radius = self.loop_spectral_radius()
        if radius >= _STABILITY_LIMIT:
            b_body, b_yaw = self._body_damping
            raise ValueError(
                f"{self.role} operator: damping_Ns_per_m={self.damping_Ns_per_m:g} and "
                f"rotational_damping_Nms_per_rad={c.rotational_damping_Nms_per_rad:g} are too "
                f"large for the {self.role}'s body damping {b_body:g} N·s/m and yaw damping "
                f"{b_yaw:g} N·m·s/rad (spectral radius {radius:.3g} of the body-grip loop, "
                "must be < 1): raise the body damping or lower the grip damping"
            )

    def loop_spectral_radius(self) -> float:
        """Spectral radius of the body's explicit body–grip iteration with the current grip
        damping and the role's body damping
        (:meth:`sides.human.grip.Grips.loop_spectral_radius`); below 1 the one-step delay of
        the body's reaction converges."""
        return self._grips.loop_spectral_radius(self.damping_Ns_per_m, self._body_damping)

    # -- state -----------------------------------------------------------------------------

    def path_pose(self, t_s: float) -> Pose:
        """The intended path's pose at ``t_s`` (without the body's drift)."""
        return self.path.pose(t_s)

    def path_velocity(self, t_s: float) -> FloatArray:
        """The intended path's ``(ẋ m/s, ẏ m/s, ψ̇ rad/s)`` at ``t_s``."""
        return np.array(self.path.velocity(t_s))

    def body_pose(self, t_s: float) -> Pose:
        """The body pose at ``t_s``: the path pose plus the drift accumulated so far."""
        x, y, yaw = self.path.planar(t_s)
        return Pose.from_planar(
            x + self._drift[0], y + self._drift[1], wrap_angle(yaw + self._drift[2])
        )

    @property
    def drift(self) -> FloatArray:
        """The body's accumulated drift from the path ``(x m, y m, yaw rad)``."""
        return np.array(self._drift)

    # -- the step ------------------------------------------------------------------------------

    def step(
        self,
        t_s: float,
        h_s: float,
        handles: Mapping[Arm, tuple[Pose, npt.ArrayLike]],
    ) -> OperatorOutput:
        """Evaluate the operator at ``t_s`` and advance its body to ``t_s + h_s``.

        Args:
            t_s: the time of the step's start, s.
            h_s: the step, s (≥ 0; the site's physics step).
            handles: per arm, the handle's pose (world frame) and twist (6: linear velocity m/s,
                angular velocity rad/s, world axes). Both arms are required.

        Returns:
            The wrenches, head and gripper references and body pose at ``t_s``.

        Raises:
            ValueError: a negative step or a twist of the wrong length.
            KeyError: an arm missing from ``handles``.
        """
        hands = []
        for arm in ARMS:
            if arm not in handles:
                raise KeyError(f"no handle state for the {arm} arm")
            handle, twist_raw = handles[arm]
            twist = np.asarray(twist_raw, dtype=np.float64)
            if twist.shape != (_TWIST_SIZE,):
                raise ValueError(f"{arm} handle twist must have shape (6,), got {twist.shape}")
            hands.append((handle.position.tolist(), handle.quat.tolist(), twist.tolist()))
        positions, quats, twists = zip(*hands, strict=True)
        grip = self.grip(t_s, h_s, positions, quats, twists)
        body = Pose.from_planar(*grip.body)
        wrenches = {arm: np.array(grip.wrenches[i]) for i, arm in enumerate(ARMS)}
        targets = {
            arm: Pose(np.array(grip.hand_positions[i]), np.array(grip.hand_quats[i]))
            for i, arm in enumerate(ARMS)
        }
        saturated = dict(zip(ARMS, grip.saturated, strict=True))
        felt_force = np.array(grip.felt_force_N)
        felt_yaw_torque = grip.felt_yaw_torque_Nm
        compliance = np.array(grip.compliance_velocity)
        return OperatorOutput(
            t_s=t_s,
            wrenches=wrenches,
            head_quat=self.head_quat(body.yaw_rad),
            gripper=dict(self.gripper),
            body=body,
            hand_targets=targets,
            felt_force_N=felt_force,
            felt_yaw_torque_Nm=felt_yaw_torque,
            compliance_velocity=compliance,
            saturated=saturated,
        )

    def grip(
        self,
        t_s: float,
        h_s: float,
        positions: Sequence[Sequence[float]],
        quats: Sequence[Sequence[float]],
        twists: Sequence[Sequence[float]],
    ) -> Grip:
        """:meth:`step` on plain floats (the site's 1 kHz loop).

        Evaluates the grips (:meth:`sides.human.grip.Grips.hold`) at ``t_s`` for the handles'
        positions (m), orientations (unit quaternions w, x, y, z) and twists (6: m/s, rad/s;
        world axes), per arm in :data:`ARMS` order, with the body at ``path(t_s) + d`` moving
        at ``v_path(t_s) + c`` (``c`` the compliance velocity of the previous step), and
        advances the body's drift to ``t_s + h_s``: ``d += c·h`` with this step's ``c``.
        Inputs are trusted (:meth:`step` checks them).

        Raises:
            ValueError: a negative step.
        """
        if h_s < 0.0:
            raise ValueError(f"h_s must be >= 0, got {h_s!r}")
        x_path, y_path, yaw_path, vx_path, vy_path, yaw_rate_path = self.path.state(t_s)
        drift_x, drift_y, drift_yaw = self._drift
        comp_x, comp_y, comp_yaw = self._compliance
        grip = self._grips.hold(
            self.stiffness_N_per_m,
            self.damping_Ns_per_m,
            self._body_damping,
            (x_path + drift_x, y_path + drift_y, wrap_angle(yaw_path + drift_yaw)),
            (vx_path + comp_x, vy_path + comp_y, yaw_rate_path + comp_yaw),
            positions,
            quats,
            twists,
        )
        # back to the path: ḋ = f_felt / B − d / T_return (no return for a follower)
        rate = self._return_rate_per_s
        cx, cy, c_yaw = grip.compliance_velocity
        compliance = (cx - drift_x * rate, cy - drift_y * rate, c_yaw - drift_yaw * rate)
        grip.compliance_velocity = compliance
        self._compliance = compliance
        self._drift = (
            drift_x + compliance[0] * h_s,
            drift_y + compliance[1] * h_s,
            drift_yaw + compliance[2] * h_s,
        )
        return grip
