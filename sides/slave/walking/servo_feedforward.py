"""Feed-forward of the swing leg's servo lag (off by default).

The robot's joints are MuJoCo position servos, τ = k_p (u − q) − k_v q̇ (the model file). On
a free limb whose inertia is small against k_v (the swing leg: armature 0.2 kg·m², k_v
1000 N·m·s/rad), that is nearly the first-order lag

    τ_s q̇ + q = u,      τ_s = k_v / k_p        (50 ms for the legs),

so a reference u(t) = q*(t) is followed about τ_s late: at 0.5 s steps the swing foot, 1.9
m/s at its peak, trails its plan by 9 cm and lands 0.14 s late. Sending

    u = q* + τ_s q̇_ff,     q̇_ff = J_leg⁻¹ ν_foot        (J_leg: the 6 × 6 block of the sole's
                                                          Jacobian over the leg's joints)

inverts the lag for the motion of the foot itself. ν_foot is the planned twist of the swing
sole (linear, angular; world), zero at lift-off and touchdown (:mod:`.swing`: minimum jerk),
so the references stay continuous when a foot starts or ends its swing. The leg's whole q̇*
would not do: it also carries the pelvis over the planted foot (at touchdown, a jump of
τ_s q̇* in the references — measured, the landing foot bounced). The stance legs get none:
they carry the body, and the balance stabilizer is tuned on their lag.

Measured, MPC, 0.2 m strides every 0.5 s: the swing foot's largest distance from its plan
9.8 → 1.2 cm (tests/test_servo_feedforward.py), and it lands on time; the CoM trails the plan
by 1.3 cm instead of 3.5; the feet tilt 0.99° instead of 2.76°. But the walks' ZMP margins
(``tests/benchmarks/bench_push.py --skip-push --variant swing-feedforward``) do not improve:
0.2 m @ 0.5 s −0.44 cm (−0.56 without), and at the paper's 0.8 s both generators lose margin
(preview, 0.15 m strides: 3.58 → 1.44 cm; MPC, 0.2 m: 2.26 → 0.48 cm): the MPC's best speed
within the bounds drops from 0.259 to 0.198 m/s, the preview's 0.15 m walk still counts
(0.198 m/s). What then limits the walk is the double support (tests/test_push_recovery.py):
hence off by default.
"""

from __future__ import annotations

import mujoco
import numpy as np
from numpy.typing import ArrayLike
from pydantic import BaseModel, ConfigDict, Field

from sides.geometry import FloatArray

POSITION_GAIN = 0
"""``actuator_gainprm`` index of a position servo's k_p."""
POSITION_BIAS = 1
"""``actuator_biasprm`` index of a position servo's −k_p."""
VELOCITY_BIAS = 2
"""``actuator_biasprm`` index of a position servo's −k_v."""


class SwingFeedforwardConfig(BaseModel):
    """The swing leg's servo feed-forward (module docstring)."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    enabled: bool = Field(
        False,
        description="Walking, the swing leg's servo references lead by τ_s J_leg⁻¹ ν_foot. "
        "Off by default: it makes the swing foot track its plan (0.5 s steps: 9.8 → 1.2 cm), "
        "but both generators lose ZMP margin at the paper's 0.8 s (preview, 0.15 m strides: "
        "3.58 → 1.44 cm; MPC, 0.2 m: 2.26 → 0.48 cm) and the MPC's 0.5 s steps stay outside "
        "the bounds (module docstring).",
    )
    damping: float = Field(
        1e-3,
        gt=0,
        description="λ of the damped inverse (JᵀJ + λ² I)⁻¹ Jᵀ of the leg's Jacobian (a "
        "stretched knee is singular), in the Jacobian's units.",
    )


def servo_lag_s(model: mujoco.MjModel, actuator_ids: ArrayLike) -> FloatArray:
    """τ_s = k_v / k_p (s) of each of the position servos ``actuator_ids``."""
    ids = np.asarray(actuator_ids, dtype=int)
    kp = model.actuator_gainprm[ids, POSITION_GAIN]
    servo = (
        (model.actuator_biastype[ids] == mujoco.mjtBias.mjBIAS_AFFINE)
        & (kp > 0.0)
        & np.isclose(model.actuator_biasprm[ids, POSITION_BIAS], -kp)
    )
    if not np.all(servo):
        bad = ids[~servo].tolist()
        raise ValueError(
            f"servo_lag_s: actuators {bad} are not position servos (gain k_p > 0, bias −k_p q)"
        )
    return -model.actuator_biasprm[ids, VELOCITY_BIAS] / kp


def leg_joint_velocity(jacobian: ArrayLike, twist: ArrayLike, damping: float) -> FloatArray:
    """q̇ = (JᵀJ + λ² I)⁻¹ Jᵀ ν: the leg's joint velocities (n,) that give its sole the twist
    ``twist`` (6,) with the pelvis still; ``jacobian`` (6, n) the sole's (linear; angular)
    Jacobian over the leg's joints, λ = ``damping``."""
    j = np.asarray(jacobian, dtype=float)
    nu = np.asarray(twist, dtype=float)
    if j.ndim != 2 or j.shape[0] != nu.shape[0]:
        raise ValueError(f"leg_joint_velocity: jacobian {j.shape} does not match twist {nu.shape}")
    normal = j.T @ j + damping**2 * np.eye(j.shape[1])
    return np.linalg.solve(normal, j.T @ nu)


def sole_jacobian(
    model: mujoco.MjModel, data: mujoco.MjData, site_id: int, dof_adr: ArrayLike
) -> FloatArray:
    """The (6, n) Jacobian (linear; angular, world) of the site ``site_id`` over the dofs
    ``dof_adr``, at the kinematics of ``data``."""
    linear = np.zeros((3, model.nv))
    angular = np.zeros((3, model.nv))
    mujoco.mj_jacSite(model, data, linear, angular, site_id)
    return np.vstack([linear, angular])[:, np.asarray(dof_adr, dtype=int)]
