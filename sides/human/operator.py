"""A simulated person with two spring–damper arms: the operator at the master site (paper
Sec. V; Fig. 6 leader, Fig. 7 follower), and the collaborator at the robot site.

The paper's operator walks in Munich holding the two handles of the mobile haptic
interface (Sec. IV); the collaborator in Tsukuba holds the robot's hands
(:mod:`sides.slave.collaborator` builds one from its scenario block). Here that person
is a pure, deterministic model (no MuJoCo):

- **Body.** A planar body ``(x, y, yaw)`` on the floor (z = 0) that walks the scenario
  path (``master.operator.path``, DESIGN.md §3): piecewise linear in position and in yaw
  between waypoints, held before the first and after the last (:class:`PlanarPath`).
- **Hands.** Each hand wants to be at a fixed offset from the body, given in the body frame
  (:class:`OperatorConfig`): ``p_want = p_body + R(yaw)·o``, ``v_want = v_body + ω_body×R·o``,
  ``q_want = q_body ⊗ q_o``. The grip is a spring–damper per hand toward it, with K and D
  from the scenario (``stiffness_N_per_m``, ``damping_Ns_per_m``):

  ``f = K (p_want − p_handle) + D (v_want − v_handle)``,
  ``τ = K_rot · log(q_want ⊗ q_handle⁻¹) + D_rot (ω_want − ω_handle)``,

  (``ω_want`` is the body's yaw rate about z, so with a body that does not turn the damping
  term is ``−D_rot ω_handle``), each capped in norm at a human limit (``max_force_N``,
  ``max_torque_Nm``), direction kept. The wrench is the one the operator applies at the
  handle, world axes — what ``master/out`` carries (DESIGN.md §2) and what eq. (8) takes as
  f_M after :func:`sides.master.poses.wrench_in_frame`.
- **Roles** (``role``). ``leader`` (Fig. 6): the body follows the path whatever it feels and
  pulls the robot along. ``follower`` (Fig. 7): the body yields to the felt wrench, the
  reaction ``−Σ f`` of its grips, as a first-order (damper) compliance on top of the path:

  ``v_body = v_path + f_felt,xy / B_body``,  ``ψ̇_body = ψ̇_path + τ_felt,z / B_yaw``

  with ``τ_felt,z = −Σ (r × f + τ)_z`` about the body's vertical axis (``r = R·o``); the
  compliance velocity is capped at a walking speed. It integrates as a drift
  ``d += c·h`` on top of the path, so ``body = path(t) + d``: a leader keeps ``d`` constant
  (zero from the start), which also makes a role change by an event continuous.
  The hands' damping sees the body velocity of the previous step (a one-step reaction
  delay), an explicit scheme that converges when the spectral radius of
  ``diag(1/B_body, 1/B_body, 1/B_yaw)·A`` is below 1, ``A`` the grips' damping seen from the
  body (:meth:`Operator.configure` checks it; the defaults give about 0.3).
- **Head.** ``q_head = q_z(ψ_body + head.yaw_rad) ⊗ q_y(head.pitch_rad)`` in the world frame
  (positive pitch looks down): the head reference sent to the robot.
- **Grippers.** The aperture references of ``master.operator.gripper``; scenario events set
  them (:meth:`Operator.set_gripper`, or :meth:`Operator.configure` with the new scenario
  block), and every step reads the current ones.

``Operator.step(t_s, h_s, handles)`` evaluates all of this at ``t_s`` for the handles'
current poses and twists and advances the body state to ``t_s + h_s``.
"""

from __future__ import annotations

import math
from bisect import bisect_right
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal, Protocol, cast

import numpy as np
import numpy.typing as npt
from pydantic import BaseModel, ConfigDict, Field

from sides.bus.messages import IDENTITY, ArmReference, MasterOut, Quaternion
from sides.geometry import (
    FloatArray,
    Pose,
    Quat,
    Vec3,
    quat_canonical,
    quat_error,
    quat_from_yaw_pitch,
    quat_mul,
    vector_norm,
    wrap_angle,
)

if TYPE_CHECKING:
    from sides.scenario import Gripper, Head, PathPoint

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

Arm = Literal["right", "left"]
"""One of the two arms (haptic handles)."""

ARMS: tuple[Arm, ...] = ("right", "left")
"""The arms, in the order ``master/out`` lists them."""


class OperatorParameters(Protocol):
    """What :class:`Operator` reads of its scenario block: ``master.operator``
    (:class:`sides.scenario.Operator`), or the collaborator's seen as one."""

    role: Literal["leader", "follower"]
    stiffness_N_per_m: float
    damping_Ns_per_m: float
    path: list[PathPoint]
    gripper: Gripper
    head: Head


_TWIST_SIZE = 6
#: Spectral radius of the explicit body–grip iteration at or above which it diverges.
_STABILITY_LIMIT = 1.0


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
    max_body_speed_m_per_s: float = Field(
        1.0, gt=0, description="Cap of the follower's compliance speed (a walking pace), m/s."
    )
    max_body_yaw_rate_rad_per_s: float = Field(
        1.0, gt=0, description="Cap of the follower's compliance yaw rate, rad/s."
    )

    def hand_offset_m(self, arm: Arm) -> FloatArray:
        """The wanted hand position of ``arm`` in the body frame, m."""
        return np.array(self.right_hand_offset_m if arm == "right" else self.left_hand_offset_m)

    def hand_quat_in_body(self, arm: Arm) -> FloatArray:
        """The wanted hand orientation of ``arm`` in the body frame."""
        q = self.right_hand_quat_in_body if arm == "right" else self.left_hand_quat_in_body
        return np.array(q)


def cap_norm(v: FloatArray, limit: float) -> FloatArray:
    """``v`` scaled down so that ``‖v‖ ≤ limit`` (direction kept; unchanged when within)."""
    norm = vector_norm(v)
    return v * (limit / norm) if norm > limit else v


class PlanarPath:
    """A person's intended path: waypoints (t, x, y, yaw), world frame (DESIGN.md §3).

    Between waypoints i and i+1 position and yaw are linear in t; before the first waypoint
    and after the last the pose is held (velocity 0). Yaw goes the short way round: each
    segment turns by ``wrap(yaw₁ − yaw₀) ∈ (−π, π]``, so 3.0 → −3.0 rad turns +0.28 rad
    through ±π (a larger turn needs intermediate waypoints). At a waypoint's time the
    segment that starts there applies.
    """

    def __init__(self, points: Sequence[PathPoint]) -> None:
        if not points:
            raise ValueError("a path needs at least one waypoint")
        self.t_s = [float(p.t) for p in points]
        if any(b <= a for a, b in zip(self.t_s, self.t_s[1:], strict=False)):
            raise ValueError(f"waypoint times must be strictly increasing, got {self.t_s}")
        self.x_m = [float(p.x) for p in points]
        self.y_m = [float(p.y) for p in points]
        unwrapped = [float(points[0].yaw)]
        for p in points[1:]:
            unwrapped.append(unwrapped[-1] + wrap_angle(float(p.yaw) - unwrapped[-1]))
        self.yaw_unwrapped_rad = unwrapped

    def _segment(self, t_s: float) -> int | None:
        """Index i of the segment [t_i, t_i+1) holding ``t_s``, None when the pose is held."""
        i = bisect_right(self.t_s, t_s)
        if i == 0 or i == len(self.t_s):
            return None
        return i - 1

    def planar(self, t_s: float) -> tuple[float, float, float]:
        """``(x m, y m, yaw rad)`` at ``t_s``; yaw wrapped into (−π, π]."""
        i = self._segment(t_s)
        if i is None:
            j = 0 if t_s < self.t_s[0] else -1
            return self.x_m[j], self.y_m[j], wrap_angle(self.yaw_unwrapped_rad[j])
        a = (t_s - self.t_s[i]) / (self.t_s[i + 1] - self.t_s[i])
        x = self.x_m[i] + a * (self.x_m[i + 1] - self.x_m[i])
        y = self.y_m[i] + a * (self.y_m[i + 1] - self.y_m[i])
        yaw0, yaw1 = self.yaw_unwrapped_rad[i], self.yaw_unwrapped_rad[i + 1]
        return x, y, wrap_angle(yaw0 + a * (yaw1 - yaw0))

    def velocity(self, t_s: float) -> tuple[float, float, float]:
        """``(ẋ m/s, ẏ m/s, ψ̇ rad/s)`` at ``t_s`` (piecewise constant)."""
        i = self._segment(t_s)
        if i is None:
            return 0.0, 0.0, 0.0
        dt = self.t_s[i + 1] - self.t_s[i]
        return (
            (self.x_m[i + 1] - self.x_m[i]) / dt,
            (self.y_m[i + 1] - self.y_m[i]) / dt,
            (self.yaw_unwrapped_rad[i + 1] - self.yaw_unwrapped_rad[i]) / dt,
        )

    def state(self, t_s: float) -> tuple[float, float, float, float, float, float]:
        """:meth:`planar` and :meth:`velocity` at ``t_s`` from one segment search:
        ``(x, y, yaw, ẋ, ẏ, ψ̇)``."""
        i = self._segment(t_s)
        if i is None:
            j = 0 if t_s < self.t_s[0] else -1
            return self.x_m[j], self.y_m[j], wrap_angle(self.yaw_unwrapped_rad[j]), 0.0, 0.0, 0.0
        dt = self.t_s[i + 1] - self.t_s[i]
        a = (t_s - self.t_s[i]) / dt
        dx, dy = self.x_m[i + 1] - self.x_m[i], self.y_m[i + 1] - self.y_m[i]
        yaw0, dyaw = (
            self.yaw_unwrapped_rad[i],
            self.yaw_unwrapped_rad[i + 1] - self.yaw_unwrapped_rad[i],
        )
        return (
            self.x_m[i] + a * dx,
            self.y_m[i] + a * dy,
            wrap_angle(yaw0 + a * dyaw),
            dx / dt,
            dy / dt,
            dyaw / dt,
        )

    def pose(self, t_s: float) -> Pose:
        """The path pose at ``t_s`` on the floor (z = 0)."""
        return Pose.from_planar(*self.planar(t_s))


def _wrench_tuple(w: FloatArray) -> tuple[float, float, float, float, float, float]:
    return (float(w[0]), float(w[1]), float(w[2]), float(w[3]), float(w[4]), float(w[5]))


@dataclass(frozen=True, eq=False)
class OperatorOutput:
    """What the operator does in one step (:meth:`Operator.step`), all at time ``t_s``.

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


@dataclass(eq=False, slots=True)
class Grip:
    """What :meth:`Operator.grip` computes in one step, in plain floats (per arm in
    :data:`ARMS` order); :meth:`Operator.step` wraps it into an :class:`OperatorOutput`.

    Attributes:
        wrenches: per arm, force (N) and torque (N·m) at the handle, world axes (6).
        saturated: per arm, whether the force or torque cap was hit.
        body: the body ``(x m, y m, yaw rad)`` on the floor at ``t_s``.
        hand_positions: per arm, where the hand wants to be (world frame, m).
        hand_quats: per arm, the orientation it wants (w, x, y, z; unit up to rounding).
        felt_force_N: ``−Σ f`` (3), world axes.
        felt_yaw_torque_Nm: its moment about the body's vertical axis.
        compliance_velocity: the follower's yield ``(ẋ, ẏ, ψ̇)``, m/s and rad/s.
    """

    wrenches: tuple[tuple[float, ...], ...]
    saturated: tuple[bool, ...]
    body: Vec3
    hand_positions: tuple[Vec3, ...]
    hand_quats: tuple[Quat, ...]
    felt_force_N: Vec3
    felt_yaw_torque_Nm: float
    compliance_velocity: Vec3


def _capped(v: Vec3, limit: float) -> tuple[Vec3, bool]:
    """``v`` scaled to norm ``limit`` if longer (:func:`cap_norm` on floats), and whether."""
    x, y, z = v
    n = math.sqrt(x * x + y * y + z * z)
    if n > limit:
        k = limit / n
        return (x * k, y * k, z * k), True
    return v, False


class Operator:
    """The simulated operator (module docstring for the model).

    Args:
        config: the body settings (:class:`OperatorConfig`).
        scenario_operator: the scenario's ``master.operator`` block
            (:class:`sides.scenario.Operator`): role, K, D, path, gripper, head.

    The body starts on the path (at its first waypoint's pose, or wherever the path is at the
    first step's time), with no drift.
    """

    def __init__(self, config: OperatorConfig, scenario_operator: OperatorParameters) -> None:
        self.config = config
        self._drift: Vec3 = (0.0, 0.0, 0.0)  # (x m, y m, yaw rad) on top of the path, world
        self._compliance: Vec3 = (0.0, 0.0, 0.0)  # last compliance velocity (ẋ, ẏ, ψ̇)
        # 3 and 4 floats: the lengths of the config's Vec3 and Quaternion fields
        self._offsets = cast(
            "tuple[Vec3, ...]",
            tuple(tuple(float(v) for v in config.hand_offset_m(arm)) for arm in ARMS),
        )
        self._hand_quats = cast(
            "tuple[Quat, ...]",
            tuple(tuple(float(v) for v in config.hand_quat_in_body(arm)) for arm in ARMS),
        )
        self.gripper: dict[Arm, float] = {"right": 1.0, "left": 1.0}
        self.head_yaw_rad = 0.0
        self.head_pitch_rad = 0.0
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
        self.set_gripper(float(op.gripper.right), float(op.gripper.left))
        self.set_head(float(op.head.yaw_rad), float(op.head.pitch_rad))
        if self.role == "follower":
            radius = self.loop_spectral_radius()
            if radius >= _STABILITY_LIMIT:
                c = self.config
                raise ValueError(
                    f"follower operator: damping_Ns_per_m={self.damping_Ns_per_m:g} and "
                    f"rotational_damping_Nms_per_rad={c.rotational_damping_Nms_per_rad:g} are "
                    f"too large for body_damping_Ns_per_m={c.body_damping_Ns_per_m:g} and "
                    f"body_yaw_damping_Nms_per_rad={c.body_yaw_damping_Nms_per_rad:g} (spectral "
                    f"radius {radius:.3g} of the body-grip loop, must be < 1): raise the body "
                    "damping or lower the grip damping"
                )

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

    def loop_spectral_radius(self) -> float:
        """Spectral radius of ``W·A``, the follower's explicit body–grip iteration.

        ``A`` (3×3, symmetric) maps a body velocity change ``(ẋ, ẏ, ψ̇)`` to the change of the
        felt wrench ``(F_x, F_y, τ_z)`` through the grips' damping: per hand with horizontal
        lever ``r = (r_x, r_y)``, ``[[D, 0, −D r_y], [0, D, D r_x], [−D r_y, D r_x,
        D |r|² + D_rot]]``; ``W = diag(1/B_body, 1/B_body, 1/B_yaw)``. Below 1 the one-step
        delay of the body's reaction converges (evaluated at yaw 0; it is invariant to yaw).
        """
        c = self.config
        d, d_rot = self.damping_Ns_per_m, c.rotational_damping_Nms_per_rad
        a = np.zeros((3, 3))
        for arm in ARMS:
            rx, ry, _ = c.hand_offset_m(arm)
            a += np.array(
                [
                    [d, 0.0, -d * ry],
                    [0.0, d, d * rx],
                    [-d * ry, d * rx, d * (rx * rx + ry * ry) + d_rot],
                ]
            )
        b_body, b_yaw = c.body_damping_Ns_per_m, c.body_yaw_damping_Nms_per_rad
        w = np.diag([1.0 / b_body, 1.0 / b_body, 1.0 / b_yaw])
        return float(np.max(np.abs(np.linalg.eigvals(w @ a))))

    # -- state -----------------------------------------------------------------------------

    def path_pose(self, t_s: float) -> Pose:
        """The intended path's pose at ``t_s`` (without the follower's drift)."""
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
        """The follower's accumulated drift from the path ``(x m, y m, yaw rad)``."""
        return np.array(self._drift)

    def head_quat(self, body_yaw_rad: float) -> FloatArray:
        """``q_z(ψ_body + head yaw) ⊗ q_y(head pitch)``, world frame."""
        return quat_from_yaw_pitch(body_yaw_rad + self.head_yaw_rad, self.head_pitch_rad)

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
        """:meth:`step` on plain floats (the site's 1 kHz loop; the module docstring's model).

        Evaluates the grips at ``t_s`` for the handles' positions (m), orientations
        (unit quaternions w, x, y, z) and twists (6: m/s, rad/s; world axes), per arm in
        :data:`ARMS` order, and advances the body's drift to ``t_s + h_s``. Inputs are
        trusted (:meth:`step` checks them). With the body at ``(x, y, ψ)``, ``R = R_z(ψ)``
        and per hand the offset o, ``r = R o``:

            p_want = (x, y, 0) + r,     v_want = v_body + ψ̇ ẑ × r,    q_want = q_z(ψ) ⊗ q_o,
            f = K (p_want − p) + D (v_want − v),
            τ = K_rot log(q_want ⊗ q*) + D_rot (ψ̇ ẑ − ω),

        each capped in norm, and for a follower the compliance of the felt wrench.

        Raises:
            ValueError: a negative step.
        """
        if h_s < 0.0:
            raise ValueError(f"h_s must be >= 0, got {h_s!r}")
        c = self.config
        k, d = self.stiffness_N_per_m, self.damping_Ns_per_m
        k_rot, d_rot = c.rotational_stiffness_Nm_per_rad, c.rotational_damping_Nms_per_rad
        max_force, max_torque = c.max_force_N, c.max_torque_Nm

        x_path, y_path, yaw_path, vx_path, vy_path, yaw_rate_path = self.path.state(t_s)
        drift_x, drift_y, drift_yaw = self._drift
        x, y, yaw = x_path + drift_x, y_path + drift_y, wrap_angle(yaw_path + drift_yaw)
        comp_x, comp_y, comp_yaw = self._compliance
        vx, vy, yaw_rate = vx_path + comp_x, vy_path + comp_y, yaw_rate_path + comp_yaw
        cos_yaw, sin_yaw = math.cos(yaw), math.sin(yaw)
        q_body = (math.cos(0.5 * yaw), 0.0, 0.0, math.sin(0.5 * yaw))

        wrenches: list[tuple[float, ...]] = []
        saturated: list[bool] = []
        hand_positions: list[Vec3] = []
        hand_quats: list[Quat] = []
        felt_x = felt_y = felt_z = felt_yaw_torque = 0.0
        for i in range(len(ARMS)):
            ox, oy, oz = self._offsets[i]
            lx, ly, lz = cos_yaw * ox - sin_yaw * oy, sin_yaw * ox + cos_yaw * oy, oz
            p_want = (x + lx, y + ly, lz)
            q_want = quat_mul(q_body, self._hand_quats[i])
            px, py, pz = positions[i]
            hvx, hvy, hvz, wx, wy, wz = twists[i]
            # v_want = v_body + ω×r with ω = ψ̇ ẑ: (−ψ̇ r_y, ψ̇ r_x, 0)
            force = (
                k * (p_want[0] - px) + d * (vx - yaw_rate * ly - hvx),
                k * (p_want[1] - py) + d * (vy + yaw_rate * lx - hvy),
                k * (p_want[2] - pz) + d * (0.0 - hvz),
            )
            rx, ry, rz = quat_error(q_want, quats[i])
            torque = (
                k_rot * rx + d_rot * (0.0 - wx),
                k_rot * ry + d_rot * (0.0 - wy),
                k_rot * rz + d_rot * (yaw_rate - wz),
            )
            force, force_capped = _capped(force, max_force)
            torque, torque_capped = _capped(torque, max_torque)
            wrenches.append(force + torque)
            saturated.append(force_capped or torque_capped)
            hand_positions.append(p_want)
            hand_quats.append(q_want)
            felt_x -= force[0]
            felt_y -= force[1]
            felt_z -= force[2]
            # (r × f)_z = r_x f_y − r_y f_x
            felt_yaw_torque -= lx * force[1] - ly * force[0] + torque[2]

        compliance: Vec3 = (0.0, 0.0, 0.0)
        if self.role == "follower":
            (cx, cy, _), _ = _capped(
                (felt_x / c.body_damping_Ns_per_m, felt_y / c.body_damping_Ns_per_m, 0.0),
                c.max_body_speed_m_per_s,
            )
            limit = c.max_body_yaw_rate_rad_per_s
            c_yaw = min(max(felt_yaw_torque / c.body_yaw_damping_Nms_per_rad, -limit), limit)
            compliance = (cx, cy, c_yaw)
        self._compliance = compliance
        self._drift = (
            drift_x + compliance[0] * h_s,
            drift_y + compliance[1] * h_s,
            drift_yaw + compliance[2] * h_s,
        )
        return Grip(
            wrenches=tuple(wrenches),
            saturated=tuple(saturated),
            body=(x, y, yaw),
            hand_positions=tuple(hand_positions),
            hand_quats=tuple(hand_quats),
            felt_force_N=(felt_x, felt_y, felt_z),
            felt_yaw_torque_Nm=felt_yaw_torque,
            compliance_velocity=compliance,
        )
