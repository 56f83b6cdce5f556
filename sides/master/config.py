"""The one typed configuration of the master site (what the scenario does not set).

The device's physics (masses, limits, the arms' kinematics) is in the MJCF model
(``sides/master/model/mhi.xml``); the operator's grip and walk, the admittance of
eq. (8) and the link are in the scenario. What remains — servo gains, the IK's
step, the base controller, the guard on received poses,
telemetry — is here, with documented defaults.
"""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field

from sides.human.operator import OperatorConfig
from sides.master.link_guard import HandPoseGuardConfig


class JointServoConfig(BaseModel):
    """The arms' inner position loop: τ = Kp (q_d − q) − Kd q̇ + τ_bias, clipped to the motors.

    τ_bias is MuJoCo's ``qfrc_bias`` (gravity and velocity terms), so the loop is a
    computed-gravity PD; gains per joint j1..j7 (rad or m for the slide j3).
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    kp: tuple[float, float, float, float, float, float, float] = Field(
        (4000.0, 3000.0, 20000.0, 200.0, 200.0, 200.0, 100.0),
        description="Stiffness per joint, N·m/rad (N/m for j3).",
    )
    kd: tuple[float, float, float, float, float, float, float] = Field(
        (120.0, 90.0, 600.0, 4.0, 4.0, 4.0, 2.0),
        description="Damping per joint, N·m·s/rad (N·s/m for j3).",
    )


class IkLoopConfig(BaseModel):
    """The inverse kinematics of the 1 kHz loop: one damped least-squares step per tick.

    Warm-started from the last tick's desired posture and linearised at the simulated one
    (:class:`sides.master.inner_loop.TrackingIk`): Δq = Jᵀ(J Jᵀ + λ²I)⁻¹ e plus the pull
    k (q_home − q_d) projected on the task's null space, the joints at a limit frozen.
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    damping: float = Field(
        1e-2, gt=0, description="λ of the damped least squares (m and rad mixed, as J's rows)."
    )
    null_gain: float = Field(
        0.1,
        gt=0,
        le=1,
        description="Share k of the distance to the posture home closed per tick in the null "
        "space of the task (0.1 per 1 ms: a 10 ms time constant).",
    )
    max_step_rad: float = Field(
        0.3, gt=0, description="Largest change of one joint per tick, rad (m for the slide j3)."
    )
    track_orientation: bool = Field(
        True, description="Track the handle orientation of eq. (9) too (else position only)."
    )


class BaseConfig(BaseModel):
    """The base's PD toward the placement of Fig. 4, and its limits (below the motors')."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    kp_per_s: float = Field(3.0, gt=0, description="Translational gain, 1/s.")
    kd: float = Field(0.2, ge=0, description="Translational damping (on the velocity), 1.")
    kp_yaw_per_s: float = Field(3.0, gt=0, description="Yaw gain, 1/s.")
    kd_yaw: float = Field(0.2, ge=0, description="Yaw damping, 1.")
    max_speed_m_s: float = Field(0.45, gt=0, description="Speed limit, m/s.")
    max_accel_m_s2: float = Field(1.0, gt=0, description="Acceleration limit, m/s².")
    max_yaw_rate_rad_s: float = Field(0.7, gt=0, description="Yaw rate limit, rad/s.")
    max_yaw_accel_rad_s2: float = Field(1.5, gt=0, description="Yaw acceleration limit, rad/s².")


class MasterSiteConfig(BaseModel):
    """Everything of the master site that is not physics of the device nor the scenario."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    servo: JointServoConfig = Field(default_factory=JointServoConfig)
    ik: IkLoopConfig = Field(default_factory=IkLoopConfig)
    base: BaseConfig = Field(default_factory=BaseConfig)
    operator: OperatorConfig = Field(default_factory=OperatorConfig)
    guard: HandPoseGuardConfig = Field(default_factory=HandPoseGuardConfig)
    settle_s: float = Field(
        0.5, ge=0, description="Physics run before t = 0 so the device rests in its posture."
    )


CONFIG = MasterSiteConfig()
