"""The one typed configuration of the robot site (what the scenario and the model do not set).

The robot's physics (masses, servos, limits) is in ``sides/slave/model/hrp2.xml``;
the hands' damping, the cameras, the collaborator and the link are in the scenario.
Here: the control period, the gains of the Stack of Tasks, the saturation of the
forces received, fall detection.
"""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field

from sides.slave.collaborator import CollaboratorConfig
from sides.slave.robot import HOLD_HANDS
from sides.slave.walking.config import WalkingConfig
from sides.slave.walking.estimator import ComEstimatorConfig
from sides.slave.walking.stabilizer import StabilizerConfig
from sides.slave.walking.step_decision import StepDecisionConfig

STABILIZER_WRENCH_FILTER_S = 2.0
"""The stabilizer's feed-forward filter T, s. The cart-table from the CoM to the ZMP,
p = c − c̈/ω², has a zero at s = +ω (ω = √(g/z_c) = 3.5 rad/s): no causal compensation of the
hand forces can lower the ZMP's excursion near and above ω without raising it elsewhere
(Bode's sensitivity integral): a compensation fast enough to act on a 0.5 Hz push-pull
(T = 0.6 s, k = 0.5/s) makes its ZMP excursion larger than no stabilizer does. With T = 2 s and
k = 0.1/s the stabilizer acts on what a person holds for seconds, and a push-pull at 0.5 or
1 Hz keeps more margin than without it (the margins measured:
docs/walking-experiments.md#the-stabilizers-speed)."""
STABILIZER_ZMP_GAIN_PER_S = 0.1
"""The stabilizer's ZMP integral gain k, 1/s (see :data:`STABILIZER_WRENCH_FILTER_S`)."""


class TaskGains(BaseModel):
    """λ of ė* = −λ e per task (1/s), highest priority first (paper Sec. III-E)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    feet_per_s: float = Field(100.0, gt=0, description="Both feet (12 rows).")
    com_per_s: float = Field(20.0, gt=0, description="Centre of mass (3 rows).")
    waist_per_s: float = Field(
        20.0,
        gt=0,
        description="Waist and chest orientations (3 rows each): upright, the walking yaw.",
    )
    hand_height_per_s: float = Field(
        20.0, gt=0, description="Each hand's height z_r, z_l while walking (1 row each)."
    )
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
    start_keyframe: str = Field(
        HOLD_HANDS,
        description="The model's keyframe the robot starts in (and the posture task holds). "
        "hold_hands: the collaborator holds the hands at shoulder width, 0.68 m high, where "
        "the arms reach ±0.30 m fore and aft at the hand height the walk holds; from "
        "half_sitting's hanging arms they reach ±0.19 m, less than the body's lag behind the "
        "hands at the operator's pace (about 0.23 m), and walk-together's walk back dragged the "
        "blocked hands (docs/walk-together.md).",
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
    limit_damper_rate_per_s: float = Field(
        10.0,
        gt=0,
        description="Velocity dampers of the joint limits: q̇ ≤ rate · (q_max − q), 1/s (a "
        "joint brakes into its limit with this time constant's inverse; 100/s stopped the "
        "chest within 10 ms and kicked the ZMP out of the feet).",
    )
    joint_range_margins_rad: dict[str, float] = Field(
        default_factory=lambda: {"RARM_JOINT3": 0.15, "LARM_JOINT3": 0.15},
        description="Joints the stack's clamp keeps this far inside the model's range, rad "
        "(both bounds). The elbows: straight (at their upper bound, 0) the arm's Jacobian "
        "loses the direction along the arm, so a hand pulled out to full stretch could not be "
        "drawn back while the body walked on; 0.15 rad (8.6°) from straight it can "
        "(docs/walking-experiments.md#the-elbows-margin).",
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
    hand_damping: float = Field(
        0.02,
        gt=0,
        description="λ of the hands' damped least-squares inverse (W = A weighted units; "
        "sides.slave.sot.pinv): a person can pull a hand to the arm's singularity, where the "
        "exact inverse's velocity grows like 1/σ; 0.7 % off at the hands' smallest σ (0.24).",
    )
    low_task_damping: float = Field(
        0.05,
        gt=0,
        description="λ of the head, gripper and posture tasks' damped inverse: what the "
        "tasks above leave them can be nearly singular (the head with its pitch at a limit).",
    )
    hand_max_position_error_m: float = Field(
        0.02, gt=0, description="Anti-windup: how far the hand reference may run ahead, m."
    )
    hand_max_rotation_error_rad: float = Field(
        0.1, gt=0, description="Anti-windup: how far the hand orientation may run ahead, rad."
    )
    stabilizer: StabilizerConfig = Field(
        default_factory=lambda: StabilizerConfig(
            wrench_filter_time_s=STABILIZER_WRENCH_FILTER_S,
            zmp_integral_gain_per_s=STABILIZER_ZMP_GAIN_PER_S,
        ),
        description="The balance stabilizer on the CoM reference (sides.slave.walking), slow "
        "on purpose: see STABILIZER_WRENCH_FILTER_S.",
    )
    walking: WalkingConfig = Field(
        default_factory=WalkingConfig,
        description="The walking (slave.walking: true; slave.pattern_generator chooses the "
        "generator).",
    )
    step_decision: StepDecisionConfig = Field(
        default_factory=StepDecisionConfig, description="When to step (Sec. III-D)."
    )
    com_estimator: ComEstimatorConfig = Field(
        default_factory=ComEstimatorConfig,
        description="The CoM the online generator starts from, as the robot's sensors give "
        "it (sides.slave.walking.estimator).",
    )
    hand_height_switch_s: float = Field(
        0.4, gt=0, description="How long the hand-height tasks take to switch on or off, s."
    )
    collaborator: CollaboratorConfig = Field(default_factory=CollaboratorConfig)


CONFIG = SlaveSiteConfig()
