"""SO(3) helpers of the orientation features: the error e_R = log(q ⊗ q*⁻¹) and its Jacobian.

With R the current rotation of a frame and R* its target (both frame → world), the error
rotation E = R R*ᵀ is the rotation still to undo, expressed in **world** axes; its quaternion
is q ⊗ q*⁻¹ and

    e_R = log(q ⊗ q*⁻¹) = −log(q* ⊗ q⁻¹)   ∈ ℝ³ (rotation vector, world axes, rad),

taking the quaternion with w ≥ 0 (the shorter rotation, |e_R| ≤ π). Since Ė = [ω]× E for the
world angular velocity ω = J_ω q̇ of the frame, ė_R = J_l⁻¹(e_R) ω, with the left Jacobian of
SO(3) inverted (Barfoot, "State Estimation for Robotics", eq. 7.90 on the left):

    J_l⁻¹(φ) = I − ½ [φ]× + (1/θ² − (1 + cos θ) / (2 θ sin θ)) [φ]×²,    θ = |φ|,

so the task Jacobian is exact at any error (not only near the target, where J_l⁻¹ → I).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
from numpy.typing import ArrayLike

from sides.slave.tasks.state import FloatArray

QUAT_DIM: int = 4
ROT_DIM: int = 3
SMALL_ANGLE_RAD: float = 1e-4
"""Below this θ, J_l⁻¹'s coefficient uses its series 1/12 + θ²/720 (exact to ~1e-17)."""
SMALL_SINE: float = 1e-12
"""Below this |v| (the quaternion's vector part), log q = 2 v / w (exact to ~1e-24)."""
_SERIES_0: float = 1.0 / 12.0
_SERIES_2: float = 1.0 / 720.0


def normalized_quat(quat: ArrayLike) -> FloatArray:
    """``quat`` (w, x, y, z) as a unit float64 array; ValueError if it is not 4 finite numbers
    of non-zero norm."""
    q = np.array(quat, dtype=np.float64).reshape(-1)
    norm = math.sqrt(float(q.dot(q))) if q.shape == (QUAT_DIM,) else 0.0  # np.linalg.norm
    if not math.isfinite(norm) or norm == 0.0:
        raise ValueError(f"a quaternion needs 4 finite numbers, not all zero; got {quat!r}")
    return q / norm


def quat_log(quat: FloatArray, out: FloatArray) -> FloatArray:
    """``out`` ← log(quat): the rotation vector θ u of a unit quaternion (w ≥ 0 taken)."""
    w = float(quat[0])
    sign = 1.0 if w >= 0.0 else -1.0
    w *= sign
    s = math.sqrt(float(quat[1] ** 2 + quat[2] ** 2 + quat[3] ** 2))
    factor = 2.0 / w if s < SMALL_SINE else 2.0 * math.atan2(s, w) / s
    np.multiply(quat[1:], sign * factor, out=out)
    return out


def left_jacobian_inverse(phi: FloatArray, out: FloatArray) -> FloatArray:
    """``out`` (3, 3) ← J_l⁻¹(φ) of the module, with [φ]×² = φ φᵀ − θ² I:

        J_l⁻¹ = c φ φᵀ + (1 − c θ²) I − ½ [φ]×,   c = 1/θ² − (1 + cos θ) / (2 θ sin θ).

    Computed on Python floats and written in one assignment (nine numpy element updates
    cost more than the arithmetic)."""
    theta = math.sqrt(float(phi.dot(phi)))  # = np.linalg.norm(phi), the same bits
    if theta < SMALL_ANGLE_RAD:
        c = _SERIES_0 + _SERIES_2 * theta * theta
    else:
        c = 1.0 / theta**2 - (1.0 + math.cos(theta)) / (2.0 * theta * math.sin(theta))
    x, y, z = float(phi[0]), float(phi[1]), float(phi[2])
    diag = 1.0 - c * theta * theta
    hx, hy, hz = 0.5 * x, 0.5 * y, 0.5 * z
    out[:] = (
        (c * (x * x) + diag, c * (x * y) + hz, c * (x * z) - hy),
        (c * (y * x) - hz, c * (y * y) + diag, c * (y * z) + hx),
        (c * (z * x) + hy, c * (z * y) - hx, c * (z * z) + diag),
    )
    return out


class SiteOrientation:
    """e_R and J_R of one site's orientation (module), with preallocated buffers.

    Attributes:
        site_id: the MuJoCo site.
        target_quat: q* (w, x, y, z), unit, site → world.
    """

    def __init__(self, model: mujoco.MjModel, site_id: int, target_quat: ArrayLike) -> None:
        """For the site ``site_id`` of ``model``, toward ``target_quat``."""
        self.site_id: int = int(site_id)
        self.target_quat: FloatArray = np.zeros(QUAT_DIM)
        self._target_inv = np.zeros(QUAT_DIM)
        self._quat = np.zeros(QUAT_DIM)
        self._err_quat = np.zeros(QUAT_DIM)
        self._phi = np.zeros(ROT_DIM)
        self._jl_inv = np.zeros((ROT_DIM, ROT_DIM))
        self._jacr = np.zeros((ROT_DIM, model.nv))
        self.set_target(target_quat)

    def set_target(self, target_quat: ArrayLike) -> None:
        """q* ← ``target_quat`` (normalized)."""
        self.target_quat[:] = normalized_quat(target_quat)
        mujoco.mju_negQuat(self._target_inv, self.target_quat)

    def site_quat(self, data: mujoco.MjData) -> FloatArray:
        """The site's current quaternion q (a buffer, overwritten on the next call)."""
        mujoco.mju_mat2Quat(self._quat, data.site_xmat[self.site_id])
        return self._quat

    def error(self, data: mujoco.MjData, out: FloatArray) -> FloatArray:
        """``out`` (3,) ← e_R = log(q ⊗ q*⁻¹), world axes, rad."""
        mujoco.mju_mulQuat(self._err_quat, self.site_quat(data), self._target_inv)
        return quat_log(self._err_quat, out)

    @property
    def angular_jacobian(self) -> FloatArray:
        """The buffer (3, nv) of J_ω, for a caller that fills it with its own ``mj_jacSite``
        (with the position rows) before :meth:`jacobian` with ``angular_ready``."""
        return self._jacr

    def jacobian(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        out: FloatArray,
        *,
        angular_ready: bool = False,
    ) -> FloatArray:
        """``out`` (3, nv) ← J_R = J_l⁻¹(e_R) J_ω, J_ω the site's world angular Jacobian
        (``mj_jacSite``, unless ``angular_ready``: :attr:`angular_jacobian` holds it)."""
        if not angular_ready:
            mujoco.mj_jacSite(model, data, None, self._jacr, self.site_id)
        left_jacobian_inverse(self.error(data, self._phi), self._jl_inv)
        np.matmul(self._jl_inv, self._jacr, out=out)
        return out
