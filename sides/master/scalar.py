"""Pose arithmetic on plain floats, for the master's 1 kHz loop.

The formulas are those of :mod:`sides.master.poses` (same conventions: quaternions
``(w, x, y, z)``, Hamilton product, rotation vectors ``r = θ·n``), on tuples of Python
floats instead of numpy arrays: a numpy call on a 3- or 4-vector costs about a
microsecond of interpreter and allocation overhead, a float operation a few tens of
nanoseconds, and the loop does a few hundred of them per tick. Inputs are trusted
(finite, right lengths, unit quaternions where it says so): nothing is validated here,
which is what :mod:`sides.master.poses` is for.

- :func:`quat_mul`, :func:`quat_exp` (= ``so3_exp``), :func:`quat_log` (= ``so3_log``),
  :func:`quat_error` (``log(a ⊗ b*)``);
- :func:`desired_handle_world`: eq. (9) of the paper in the world frame (see there why
  the base pose cancels).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from sides.master.poses import SMALL_ANGLE_RAD

__all__ = [
    "Quat",
    "Vec3",
    "desired_handle_world",
    "quat_error",
    "quat_exp",
    "quat_log",
    "quat_mul",
]

Vec3 = tuple[float, float, float]
"""A 3-vector of floats (position m, rotation vector rad, force N …)."""
Quat = tuple[float, float, float, float]
"""A quaternion (w, x, y, z)."""


def quat_mul(a: Sequence[float], b: Sequence[float]) -> Quat:
    """Hamilton product ``a ⊗ b`` (``R(a ⊗ b) = R(a)·R(b)``: ``b`` is applied first)."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    )


def quat_exp(r: Sequence[float]) -> Quat:
    """``exp(r) = (cos θ/2, sin(θ/2)/θ · r)``, θ = ‖r‖ (the series ``1/2 − θ²/48`` below
    :data:`~sides.master.poses.SMALL_ANGLE_RAD`), as :func:`sides.master.poses.so3_exp`."""
    rx, ry, rz = r
    theta = math.sqrt(rx * rx + ry * ry + rz * rz)
    k = 0.5 - theta * theta / 48.0 if theta < SMALL_ANGLE_RAD else math.sin(0.5 * theta) / theta
    return (math.cos(0.5 * theta), k * rx, k * ry, k * rz)


def quat_log(q: Sequence[float]) -> Vec3:
    """The shortest rotation vector of a quaternion (normalized first), θ ∈ [0, π].

    As :func:`sides.master.poses.so3_log`: the sign with ``w ≥ 0``, ``s = ‖(x, y, z)‖``,
    ``r = 2·atan2(s, w)/s · (x, y, z)``, the series ``(2/w)(1 − s²/(3w²))`` of the factor
    below :data:`~sides.master.poses.SMALL_ANGLE_RAD`.
    """
    w, x, y, z = q
    scale = 1.0 / math.sqrt(w * w + x * x + y * y + z * z)
    if w < 0.0:
        scale = -scale
    w, x, y, z = w * scale, x * scale, y * scale, z * scale
    s = math.sqrt(x * x + y * y + z * z)
    if s < SMALL_ANGLE_RAD:
        factor = (2.0 / w) * (1.0 - s * s / (3.0 * w * w))
    else:
        factor = 2.0 * math.atan2(s, w) / s
    return (factor * x, factor * y, factor * z)


def quat_error(a: Sequence[float], b: Sequence[float]) -> Vec3:
    """``log(a ⊗ b*)``: the rotation vector e, on the parent frame's axes, with
    ``a = exp(e) ⊗ b`` (:func:`quat_log` of the product, in one call: the loop's most
    frequent pair)."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return quat_log(
        (
            aw * bw + ax * bx + ay * by + az * bz,
            -aw * bx + ax * bw - ay * bz + az * by,
            -aw * by + ax * bz + ay * bw - az * bx,
            -aw * bz - ax * by + ay * bx + az * bw,
        )
    )


def desired_handle_world(
    x_delta: Sequence[float], p_s: Sequence[float], q_s: Sequence[float]
) -> tuple[Vec3, Quat]:
    """Eq. (9) in the world frame: ``x_d = T_S ⊕ xΔ``: ``p_d = p_S + Δp``, ``q_d = exp(Δr) ⊗ q_S``.

    The paper's eq. (9), ``x_d = xΔ + (x_S − x_B)``, and its pose form of DESIGN.md §2,
    ``x_d = xΔ_B ⊕ (T_B⁻¹·T_S)`` in the base frame T_B (:func:`sides.master.poses.
    desired_handle_pose`), with the offset xΔ of eq. (8) integrated on world axes and
    rotated into the base frame for the composition, ``xΔ_B = R_Bᵀ xΔ`` (both halves). In
    the world, ``T_B ∘ x_d`` is

        p = p_B + R_B (R_Bᵀ (p_S − p_B) + R_Bᵀ Δp)             = p_S + Δp,
        q = q_B ⊗ exp(R_Bᵀ Δr) ⊗ q_B* ⊗ q_S = exp(Δr) ⊗ q_S      (R exp(r) Rᵀ = exp(R r)),

    so the base pose cancels exactly: computing it this way is the same pose for a tenth
    of the work (no frame changes). The test checks it against the pose arithmetic of
    :mod:`sides.master.poses` for random base poses.

    Args:
        x_delta: xΔ (6: Δp m, Δr rad), world axes.
        p_s: the received hand position T_S (m, master world frame).
        q_s: its orientation (unit quaternion w, x, y, z).
    """
    dx, dy, dz, rx, ry, rz = x_delta
    return (p_s[0] + dx, p_s[1] + dy, p_s[2] + dz), quat_mul(quat_exp((rx, ry, rz)), q_s)
