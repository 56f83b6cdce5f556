"""The one typed configuration of the robot site (what the scenario and the model do not set).

The robot's physics (masses, servos, limits) is in ``sides/slave/model/hrp2.xml``;
the hands' damping, the cameras, the collaborator and the link are in the scenario.
Here: the control period, the gains of the Stack of Tasks, the saturation of the
forces received, fall detection.
"""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field

from sides.slave.collaborator import CollaboratorConfig


class TaskGains(BaseModel):
    """λ of ė* = −λ e per task (1/s), highest priority first (paper Sec. III-E)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    feet_per_s: float = Field(100.0, gt=0, description="Both feet (12 rows).")
    com_per_s: float = Field(20.0, gt=0, description="Centre of mass (3 rows).")
    hands_per_s: float = Field(40.0, gt=0, description="Each hand toward its admittance pose.")
    head_per_s: float = Field(10.0, gt=0, description="Head orientation (3 rows).")
    gripper_per_s: float = Field(10.0, gt=0, description="Gripper apertures (2 rows).")
    posture_per_s: float = Field(2.0, gt=0, description="Toward half-sitting (30 rows).")


class SlaveSiteConfig(BaseModel):
    """Everything of the robot site that is neither robot physics nor the scenario."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    control_period_s: float = Field(
        0.005, gt=0, description="The robot's control loop, as on HRP-2 (DESIGN.md §2)."
    )
    gains: TaskGains = Field(default_factory=TaskGains)
    max_reference_force_N: float = Field(
        100.0, gt=0, description="Norm cap of the force received from the master, per hand, N."
    )
    max_reference_torque_Nm: float = Field(
        10.0, gt=0, description="Norm cap of the torque received from the master, per hand, N·m."
    )
    joint_speed_limit_rad_s: float = Field(
        3.0, gt=0, description="Speed limit of every actuated joint in the stack's clamp."
    )
    waist_speed_limit_m_s: float = Field(
        1.0, gt=0, description="Speed limit of the free-floating waist in the stack's clamp."
    )
    waist_rate_limit_rad_s: float = Field(
        2.0, gt=0, description="Angular speed limit of the waist in the stack's clamp."
    )
    fall_waist_height_m: float = Field(
        0.45, gt=0, description="The robot has fallen when its waist is lower than this."
    )
    fall_tilt_rad: float = Field(
        0.6, gt=0, description="…or when its waist is tilted more than this from upright."
    )
    collaborator: CollaboratorConfig = Field(default_factory=CollaboratorConfig)


CONFIG = SlaveSiteConfig()
