"""Eq. (9) of the paper on plain floats, for the master's 1 kHz loop
(:func:`desired_handle_world`: in the world frame, see there why the base pose cancels).

The quaternion helpers on floats it uses are :mod:`sides.geometry`'s; as they, nothing is
validated here.
"""

from __future__ import annotations

from collections.abc import Sequence

from sides.geometry import Quat, Vec3, quat_exp, quat_mul

__all__ = ["desired_handle_world"]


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
    :mod:`sides.geometry` for random base poses.

    Args:
        x_delta: xΔ (6: Δp m, Δr rad), world axes.
        p_s: the received hand position T_S (m, master world frame).
        q_s: its orientation (unit quaternion w, x, y, z).
    """
    dx, dy, dz, rx, ry, rz = x_delta
    return (p_s[0] + dx, p_s[1] + dy, p_s[2] + dz), quat_mul(quat_exp((rx, ry, rz)), q_s)
