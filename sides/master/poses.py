"""Eq. (9) of the paper with poses, and the operator's wrench between frames (master site).

- Eq. (9) (Sec. IV) with poses, as DESIGN.md §2 states it:
  :func:`desired_handle_pose` ``x_d = x_Δ ⊕ (T_B⁻¹·T_S)`` and its inverse
  :func:`offset_between`.
- :func:`wrench_in_frame` / :func:`wrench_to_world`: the operator's wrench into the
  base frame, where eq. (8) takes f_M, and back.

The pose arithmetic itself is :mod:`sides.geometry`.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from sides.geometry import (
    FloatArray,
    Pose,
    quat_conjugate,
    quat_multiply,
    relative,
    so3_exp,
    so3_log,
)
from sides.geometry import as_vector as _vector

__all__ = ["desired_handle_pose", "offset_between", "wrench_in_frame", "wrench_to_world"]

_WRENCH_SIZE = 6


# --------------------------------------------------------------------------------------------
# eq. (9) with poses (DESIGN.md §2, "Poses and eq. (9)")


def desired_handle_pose(x_delta: npt.ArrayLike, T_B: Pose, T_S: Pose) -> Pose:  # noqa: N803
    """Eq. (9) with poses: ``x_d = x_Δ ⊕ (T_B⁻¹·T_S)``, in the base frame.

    The paper (Sec. IV) writes eq. (9) for positions, ``x_d = x_Δ + (x_S − x_B)``: the
    end-effector position x_S received from the slave, taken relative to the mobile base
    x_B, plus the admittance offset x_Δ of eq. (8). With a base that turns and with
    orientations (DESIGN.md §2):

    1. ``T_rel = T_B⁻¹·T_S`` — the received hand pose T_S (master world frame) expressed
       in the base frame T_B (the base pose in the same world frame);
    2. the offset ``x_Δ = (Δp, Δr)`` (6: translation m, rotation vector rad) is expressed
       in the **base frame** — eq. (8) integrates it from f_M rotated into the base frame
       (:func:`wrench_in_frame`) — and composed on top of T_rel:

       ``p_d = p_rel + Δp``,  ``q_d = exp(Δr) ⊗ q_rel``.

    The rotation is composed on the **left**: Δr turns the hand about axes fixed in the base
    frame (about the hand's point), which is the frame f_M's torque and so Δr live in. (A
    right composition ``q_rel ⊗ exp(Δr)`` would read Δr in the hand's own frame.) Rotation
    vectors are never added or subtracted.

    Returns:
        The desired handle pose ``x_d`` in the base frame (the input of the arm's inner
        position loop); ``compose(T_B, x_d)`` is the same pose in the world frame.
    """
    xd = _vector(x_delta, _WRENCH_SIZE, "x_delta")
    rel = relative(T_B, T_S)
    return Pose(rel.position + xd[:3], quat_multiply(so3_exp(xd[3:]), rel.quat))


def offset_between(T_desired: Pose, T_B: Pose, T_S: Pose) -> FloatArray:  # noqa: N803
    """The inverse of :func:`desired_handle_pose`: the offset x_Δ (6, base frame) such that
    ``desired_handle_pose(x_Δ, T_B, T_S)`` is ``T_desired`` (a base-frame pose).

    ``Δp = p_d − p_rel``, ``Δr = log(q_d ⊗ q_rel*)`` with ``T_rel = T_B⁻¹·T_S`` — the shortest
    rotation vector, so the round trip is exact for ``‖Δr‖ < π``. Useful to start eq. (8)
    from the handle's actual pose, without a jump.
    """
    rel = relative(T_B, T_S)
    d_rot = so3_log(quat_multiply(T_desired.quat, quat_conjugate(rel.quat)))
    return np.concatenate([T_desired.position - rel.position, d_rot])


def wrench_in_frame(f_world: npt.ArrayLike, frame: Pose) -> FloatArray:
    """A wrench (force N, torque N·m; 6) given on world axes, on the axes of ``frame``.

    ``f_B = R_Bᵀ f``, ``τ_B = R_Bᵀ τ``: only the axes change; the torque stays about the same
    point (the handle), not about the frame's origin. This is how the operator's wrench at the
    handle becomes the f_M of eq. (8) in the base frame (paper Sec. IV, DESIGN.md §2).
    """
    f = _vector(f_world, _WRENCH_SIZE, "f_world")
    rt = frame.rotation.T
    return np.concatenate([rt @ f[:3], rt @ f[3:]])


def wrench_to_world(f_frame: npt.ArrayLike, frame: Pose) -> FloatArray:
    """The inverse of :func:`wrench_in_frame`: ``f = R_B f_B``, ``τ = R_B τ_B``."""
    f = _vector(f_frame, _WRENCH_SIZE, "f_frame")
    r = frame.rotation
    return np.concatenate([r @ f[:3], r @ f[3:]])
