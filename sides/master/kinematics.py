"""Forward kinematics of the MHI's handles: poses, Jacobians, manipulability, wrench.

Per arm of :class:`~sides.master.device.MhiModel`: the grip centre's pose
(:func:`handle_pose`), its 6×7 Jacobian (:func:`handle_jacobian`), Yoshikawa's
manipulability measures of it (:func:`translational_manipulability`, the one the base
placement of Fig. 4 maximizes), the orientation error the IK drives to zero
(:func:`orientation_error_rad`), and the operator's wrench at the grip from the
handle's force/torque sensor (:func:`handle_wrench`).

Conventions: SI units; world and base frames right-handed with z up (DESIGN.md §2);
quaternions (w, x, y, z) as in MuJoCo; Jacobian rows are linear velocity, then
angular velocity, both in the world frame; an arm's columns are its joints j1..j7.

Every function that reads ``data`` expects its kinematics to be current: call
:func:`update_kinematics` (or ``mj_forward``/``mj_step``) after changing ``qpos``.
"""

from __future__ import annotations

from typing import Final

import mujoco
import numpy as np
import numpy.typing as npt

from sides.geometry import FloatArray, quat_conjugate, quat_multiply, so3_log
from sides.master.device import Arm, MhiModel

__all__ = [
    "full_manipulability",
    "handle_jacobian",
    "handle_pose",
    "handle_wrench",
    "manipulability",
    "orientation_error_rad",
    "translational_manipulability",
    "update_kinematics",
]

_SPATIAL_DIM: Final[int] = 3
_TWIST_DIM: Final[int] = 6


# ---------------------------------------------------------------------------------------
# Quaternions (w, x, y, z)


def orientation_error_rad(quat_target: npt.ArrayLike, quat: npt.ArrayLike) -> FloatArray:
    """The rotation vector e, in the world frame, that turns ``quat`` into ``quat_target``.

    e = log(q_target ⊗ q⁻¹), so q_target = exp(e) ⊗ q: a rotation about a world axis,
    matching the angular rows of :func:`handle_jacobian` (ω in world frame), which makes
    e the error a differential IK step drives to zero (ė = −J_ω q̇ to first order).
    """
    qt = np.asarray(quat_target, dtype=float)
    qc = np.asarray(quat, dtype=float)
    qt = qt / np.linalg.norm(qt)
    qc = qc / np.linalg.norm(qc)
    return so3_log(quat_multiply(qt, quat_conjugate(qc)))


# ---------------------------------------------------------------------------------------
# Forward kinematics, Jacobian, manipulability


def update_kinematics(model: MhiModel, data: mujoco.MjData) -> None:
    """Recompute what the functions here read after ``qpos`` changed.

    ``mj_kinematics`` (body, site and joint frames) and ``mj_comPos`` (the com-based
    quantities ``mj_jacSite`` uses). Cheaper than ``mj_forward``; no sensors.
    """
    mujoco.mj_kinematics(model.model, data)
    mujoco.mj_comPos(model.model, data)


def handle_pose(model: MhiModel, data: mujoco.MjData, arm: Arm) -> tuple[FloatArray, FloatArray]:
    """The grip centre (site ``handle_<arm>``) in the world frame: (p [m], quat wxyz).

    p = site_xpos, and the quaternion of site_xmat, with w ≥ 0 (q and −q are the same
    rotation; the canonical sign makes poses comparable). This is the end-effector
    pose that the arm's inner position loop drives to x_d of eq. (9) (paper Sec. IV).
    """
    site = model.arms[arm].handle_site_id
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, data.site_xmat[site])
    if quat[0] < 0.0:
        quat = -quat
    return data.site_xpos[site].copy(), quat


def handle_jacobian(model: MhiModel, data: mujoco.MjData, arm: Arm) -> FloatArray:
    """The 6×7 geometric Jacobian of the grip centre w.r.t. the arm's joints j1..j7.

    [ṗ; ω] = J(q)·q̇_arm, both in the world frame: rows 0–2 the linear velocity of the
    site ``handle_<arm>``, rows 3–5 the angular velocity of its frame (``mj_jacSite``,
    the columns of the arm's seven dofs). The base and the other arm are held fixed.
    For a hinge i with axis a_i through anchor o_i, the column is (a_i × (p − o_i); a_i);
    for the slide j3 it is (a_3; 0).
    """
    m = model.model
    jacp = np.zeros((_SPATIAL_DIM, m.nv))
    jacr = np.zeros((_SPATIAL_DIM, m.nv))
    mujoco.mj_jacSite(m, data, jacp, jacr, model.arms[arm].handle_site_id)
    dof = model.arms[arm].dof_adr
    return np.vstack([jacp[:, dof], jacr[:, dof]])


def manipulability(jacobian: npt.ArrayLike) -> float:
    """Yoshikawa's manipulability w = √det(J Jᵀ) of any m×n Jacobian (m ≤ n).

    Computed as the product of J's singular values (det(J Jᵀ) = Π σ_i²), which is the
    volume of the velocity ellipsoid and is 0 exactly when J loses rank (a singular
    posture). For m > n it is 0 (J Jᵀ is rank deficient).
    """
    j = np.atleast_2d(np.asarray(jacobian, dtype=float))
    rows, cols = j.shape
    if rows > cols:
        return 0.0
    return float(np.prod(np.linalg.svd(j, compute_uv=False)))


def translational_manipulability(jacobian: npt.ArrayLike) -> float:
    """w_t = √det(J_p J_pᵀ) of the translational part J_p (first three rows) of a 6×7 J.

    This is the measure the base placement maximizes (paper Sec. IV, Fig. 4: "ideal
    manipulability ... if both end-effectors are located on circles with fixed radius
    r_opt around the shoulder joints"), because:

    - moving the base changes where the handle is relative to the shoulder, i.e. the
      positioning joints' posture; the wrist orientation does not depend on it;
    - the full 6×7 measure multiplies m and rad: its value, and even its maximizer,
      change with the choice of length unit, whereas w_t is a clean volume in m³/s;
    - for this arm (SCARA pair + vertical slide + a wrist whose axes meet at the grip)
      w_t = l1·l2·|sin q2| depends on the radius only, which is what makes the optimal
      set a circle around the shoulder.
    """
    return manipulability(np.asarray(jacobian, dtype=float)[:_SPATIAL_DIM])


def full_manipulability(jacobian: npt.ArrayLike) -> float:
    """w = √det(J Jᵀ) of the whole 6×7 Jacobian (position and orientation, mixed units).

    Reported for diagnostics (it also vanishes at wrist singularities); the base
    placement uses :func:`translational_manipulability` (see there why).
    """
    return manipulability(np.asarray(jacobian, dtype=float)[:_TWIST_DIM])


# ---------------------------------------------------------------------------------------
# Force/torque sensor


def handle_wrench(model: MhiModel, data: mujoco.MjData, arm: Arm) -> tuple[FloatArray, FloatArray]:
    """The wrench the operator applies at the grip centre, world frame: (f [N], τ [N·m]).

    MuJoCo's force/torque sensors on site ``ft_<arm>`` (the handle mount) give the
    force f_s and the torque τ_s (about the site) that the wrist exerts on the handle
    body, in the site frame R. With the handle's mass m, its centre of mass c, gravity g
    and the handle static (its acceleration neglected: it is light and slow), the
    balance of the handle body gives

        f_op   = −R f_s − m g
        τ_op,o = −R τ_s − (c − o) × m g                (about the mount o)
        τ_op,h = τ_op,o − (h − o) × f_op                (about the grip centre h)

    i.e. the sensor reading with the handle's own weight tared. ``data.sensordata`` must
    be current (after ``mj_forward`` or ``mj_step``).
    """
    m, idx = model.model, model.arms[arm]
    rot = data.site_xmat[idx.ft_site_id].reshape(_SPATIAL_DIM, _SPATIAL_DIM)
    f_s = data.sensordata[idx.force_adr : idx.force_adr + _SPATIAL_DIM]
    tau_s = data.sensordata[idx.torque_adr : idx.torque_adr + _SPATIAL_DIM]
    body = idx.handle_body_id
    weight = m.body_mass[body] * m.opt.gravity
    mount = data.site_xpos[idx.ft_site_id]
    com = data.xipos[body]
    grip = data.site_xpos[idx.handle_site_id]
    f_op = -rot @ f_s - weight
    tau_mount = -rot @ tau_s - np.cross(com - mount, weight)
    tau_grip = tau_mount - np.cross(grip - mount, f_op)
    return f_op, tau_grip
