"""A person's two hands on their handles, and how the person's body yields to them.

- **Hands.** Each hand wants to be at a fixed offset from the body, given in the body frame
  (:class:`sides.human.config.OperatorConfig`): ``p_want = p_body + R(yaw)·o``,
  ``v_want = v_body + ω_body×R·o``, ``q_want = q_body ⊗ q_o``. The grip is a spring–damper per
  hand toward it, with K and D from the scenario (``stiffness_N_per_m``,
  ``damping_Ns_per_m``):

  ``f = K (p_want − p_handle) + D (v_want − v_handle)``,
  ``τ = K_rot · log(q_want ⊗ q_handle⁻¹) + D_rot (ω_want − ω_handle)``,

  (``ω_want`` is the body's yaw rate about z, so with a body that does not turn the damping
  term is ``−D_rot ω_handle``), each capped in norm at a human limit (``max_force_N``,
  ``max_torque_Nm``), direction kept. The wrench is the one the operator applies at the
  handle, world axes — what ``master/out`` carries (DESIGN.md §2) and what eq. (8) takes as
  f_M after :func:`sides.master.poses.wrench_in_frame`.
- **Yield.** The body yields to the felt wrench, the reaction ``−Σ f`` of its grips, as a
  first-order (damper) compliance on top of the path:

  ``v_body = v_path + f_felt,xy / B_body``,  ``ψ̇_body = ψ̇_path + τ_felt,z / B_yaw``

  with ``τ_felt,z = −Σ (r × f + τ)_z`` about the body's vertical axis (``r = R·o``); the
  compliance velocity is capped at a walking speed. The body
  (:class:`sides.human.operator.Operator`) integrates it as a drift on top of the path. B
  depends on the role: a follower gives way easily (it has no path of its own), a leader
  holds to its path more firmly and comes back to it (:mod:`sides.human.operator`).
- **Stability.** The hands' damping sees the body velocity of the previous step (a one-step
  reaction delay), an explicit scheme that converges when the spectral radius of
  ``diag(1/B_body, 1/B_body, 1/B_yaw)·A`` is below 1, ``A`` the grips' damping seen from the
  body (:meth:`Grips.loop_spectral_radius`; the defaults give about 0.3).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import cast

import numpy as np

from sides.geometry import FloatArray, Quat, Vec3, quat_error, quat_mul, vector_norm
from sides.human.config import ARMS, OperatorConfig

__all__ = ["BodyDamping", "Grip", "Grips", "cap_norm"]

BodyDamping = tuple[float, float]
"""How a body yields to what it feels: (B_body N·s/m, B_yaw N·m·s/rad)."""


def cap_norm(v: FloatArray, limit: float) -> FloatArray:
    """``v`` scaled down so that ``‖v‖ ≤ limit`` (direction kept; unchanged when within)."""
    norm = vector_norm(v)
    return v * (limit / norm) if norm > limit else v


def _capped(v: Vec3, limit: float) -> tuple[Vec3, bool]:
    """``v`` scaled to norm ``limit`` if longer (:func:`cap_norm` on floats), and whether."""
    x, y, z = v
    n = math.sqrt(x * x + y * y + z * z)
    if n > limit:
        k = limit / n
        return (x * k, y * k, z * k), True
    return v, False


@dataclass(eq=False, slots=True)
class Grip:
    """What :meth:`sides.human.operator.Operator.grip` computes in one step, in plain floats
    (per arm in :data:`ARMS` order); :meth:`sides.human.operator.Operator.step` wraps it into
    an :class:`sides.human.operator.OperatorOutput`.

    Attributes:
        wrenches: per arm, force (N) and torque (N·m) at the handle, world axes (6).
        saturated: per arm, whether the force or torque cap was hit.
        body: the body ``(x m, y m, yaw rad)`` on the floor at ``t_s``.
        hand_positions: per arm, where the hand wants to be (world frame, m).
        hand_quats: per arm, the orientation it wants (w, x, y, z; unit up to rounding).
        felt_force_N: ``−Σ f`` (3), world axes.
        felt_yaw_torque_Nm: its moment about the body's vertical axis.
        compliance_velocity: the body's yield ``(ẋ, ẏ, ψ̇)``, m/s and rad/s.
    """

    wrenches: tuple[tuple[float, ...], ...]
    saturated: tuple[bool, ...]
    body: Vec3
    hand_positions: tuple[Vec3, ...]
    hand_quats: tuple[Quat, ...]
    felt_force_N: Vec3
    felt_yaw_torque_Nm: float
    compliance_velocity: Vec3


class Grips:
    """The two hands of one person, spring–dampers toward the poses they want (module
    docstring for the model).

    Args:
        config: the body settings: where the hands want to be, the wrists' K_rot and D_rot,
            the caps, the bodies' damping per role.
    """

    def __init__(self, config: OperatorConfig) -> None:
        self.config = config
        # 3 and 4 floats: the lengths of the config's Vec3 and Quaternion fields
        self._offsets = cast(
            "tuple[Vec3, ...]",
            tuple(tuple(float(v) for v in config.hand_offset_m(arm)) for arm in ARMS),
        )
        self._hand_quats = cast(
            "tuple[Quat, ...]",
            tuple(tuple(float(v) for v in config.hand_quat_in_body(arm)) for arm in ARMS),
        )

    def loop_spectral_radius(self, damping: float, body_damping: BodyDamping) -> float:
        """Spectral radius of ``W·A``, the explicit body–grip iteration of a body that yields
        with ``body_damping`` = (B_body N·s/m, B_yaw N·m·s/rad), for the grips' damping
        D = ``damping`` (N·s/m).

        ``A`` (3×3, symmetric) maps a body velocity change ``(ẋ, ẏ, ψ̇)`` to the change of the
        felt wrench ``(F_x, F_y, τ_z)`` through the grips' damping: per hand with horizontal
        lever ``r = (r_x, r_y)``, ``[[D, 0, −D r_y], [0, D, D r_x], [−D r_y, D r_x,
        D |r|² + D_rot]]``; ``W = diag(1/B_body, 1/B_body, 1/B_yaw)``. Below 1 the one-step
        delay of the body's reaction converges (evaluated at yaw 0; it is invariant to yaw).
        """
        c = self.config
        d, d_rot = damping, c.rotational_damping_Nms_per_rad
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
        b_body, b_yaw = body_damping
        w = np.diag([1.0 / b_body, 1.0 / b_body, 1.0 / b_yaw])
        return float(np.max(np.abs(np.linalg.eigvals(w @ a))))

    def hold(
        self,
        stiffness: float,
        damping: float,
        body_damping: BodyDamping,
        body: Vec3,
        body_velocity: Vec3,
        positions: Sequence[Sequence[float]],
        quats: Sequence[Sequence[float]],
        twists: Sequence[Sequence[float]],
    ) -> Grip:
        """The grips' wrenches on the handles and the body's yield to them, for the scenario's
        K = ``stiffness`` (N/m) and D = ``damping`` (N·s/m) and the body's
        ``body_damping`` = (B_body N·s/m, B_yaw N·m·s/rad) of its role.

        With the body at ``body = (x, y, ψ)`` moving at ``body_velocity = (ẋ, ẏ, ψ̇)``,
        ``R = R_z(ψ)`` and per hand the offset o, ``r = R o``:

            p_want = (x, y, 0) + r,     v_want = v_body + ψ̇ ẑ × r,    q_want = q_z(ψ) ⊗ q_o,
            f = K (p_want − p) + D (v_want − v),
            τ = K_rot log(q_want ⊗ q*) + D_rot (ψ̇ ẑ − ω),

        each capped in norm, for the handles' positions (m), orientations (unit quaternions
        w, x, y, z) and twists (6: m/s, rad/s; world axes), per arm in :data:`ARMS` order.
        Inputs are trusted.
        """
        c = self.config
        k, d = stiffness, damping
        k_rot, d_rot = c.rotational_stiffness_Nm_per_rad, c.rotational_damping_Nms_per_rad
        max_force, max_torque = c.max_force_N, c.max_torque_Nm

        x, y, yaw = body
        vx, vy, yaw_rate = body_velocity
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

        b_body, b_yaw = body_damping
        (cx, cy, _), _ = _capped((felt_x / b_body, felt_y / b_body, 0.0), c.max_body_speed_m_per_s)
        limit = c.max_body_yaw_rate_rad_per_s
        c_yaw = min(max(felt_yaw_torque / b_yaw, -limit), limit)
        compliance: Vec3 = (cx, cy, c_yaw)
        return Grip(
            wrenches=tuple(wrenches),
            saturated=tuple(saturated),
            body=body,
            hand_positions=tuple(hand_positions),
            hand_quats=tuple(hand_quats),
            felt_force_N=(felt_x, felt_y, felt_z),
            felt_yaw_torque_Nm=felt_yaw_torque,
            compliance_velocity=compliance,
        )
