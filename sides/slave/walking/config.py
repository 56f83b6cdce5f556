"""The walking's settings: the steps both generators share, then each generator's own.

What each setting does is in its description; why its value, with the measurements, is in
docs/walking-experiments.md.
"""

from __future__ import annotations

import math

from pydantic import BaseModel, ConfigDict, Field

from sides.slave.walking.capture import CaptureStepConfig
from sides.slave.walking.footsteps import StepLimits
from sides.slave.walking.mpc_model import PERIOD_RATIO_TOL, MpcConfig
from sides.slave.walking.preview import DEFAULT_PREVIEW_S, DEFAULT_Q_ZMP, DEFAULT_R_JERK

MPC_SAFETY_MARGIN_M = 0.045
"""How far inside the soles the online generator keeps its (cart-table) ZMP, m: the robot's
measured ZMP is 5–7 cm RMS off the cart-table's while walking (mostly the servos' lag behind
the plan), and 4.5 cm is what keeps the measured one at least 1 cm inside for 0.1–0.2 m steps
(docs/walking-experiments.md#3-three-mass-zmp-in-the-mpc-walkingmpc_multibody_zmp)."""
MPC_RECOVERY_MARGIN_M = 0.015
"""The online generator's margin while its state is reset by a measured CoM off the plan (a
push), and its QP's fallback margin when the 4.5 cm one is infeasible, m: the whole sole less
1.5 cm."""


class PreviewConfig(BaseModel):
    """The planner mode's generator: Kajita's preview control on frozen footprints."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    window_s: float = Field(
        3.2, ge=0, description="Footprints closer than this in time never change, s."
    )
    preview_s: float = Field(DEFAULT_PREVIEW_S, gt=0, description="The preview horizon, s.")
    q_zmp: float = Field(DEFAULT_Q_ZMP, gt=0, description="Q of the preview control.")
    r_jerk: float = Field(DEFAULT_R_JERK, gt=0, description="R of the preview control.")
    second_stage: bool = Field(
        False,
        description="The paper's second stage (:mod:`.second_stage`): the multibody ZMP error "
        "of a three-mass model through a second preview controller; a walk then starts two "
        "previews plus one step after the first request. Off: in MuJoCo the measured ZMP's "
        "margin is not larger with it, the stabilizer and the whole-body tracking dominate the "
        "ZMP error there (docs/walking-experiments.md).",
    )


class MpcGeneratorConfig(BaseModel):
    """The online generator (:mod:`.mpc`): its QP, its feedback from the measured CoM, its
    replanned footprints and the capture step."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    qp: MpcConfig = Field(
        default_factory=lambda: MpcConfig(
            safety_margin_m=MPC_SAFETY_MARGIN_M, fallback_margin_m=MPC_RECOVERY_MARGIN_M
        ),
        description="The QP (its sampling is adapted to the step period: :meth:`sampling`).",
    )
    samples_per_step: int = Field(
        8,
        ge=1,
        description="The QP's sample period is at most P / this (a whole number of control "
        "periods; qp.mpc_period_s at the paper's 0.8 s), its horizon kept: with 0.1 s samples "
        "a 0.4 s step's 0.08 s double support has no sample of its own.",
    )
    feedback_dead_zone_m: float = Field(
        0.02,
        ge=0,
        description="The measured CoM resets the generator's state by what it is off beyond "
        "this, m: the multibody robot's CoM sways ~1 cm about the cart-table's every step, "
        "which must not move the plan; a push moves it more.",
    )
    feedback_dead_zone_m_s: float = Field(
        0.1, ge=0, description="The same for the CoM velocity, m/s."
    )
    feedback_bias_s: float = Field(
        1.0,
        ge=0,
        description="The time constant of the slow estimate of the measured CoM's (and "
        "velocity's) bias from the generator's state, which the dead zones are centred on (the "
        "multibody CoM trails the cart-table's by 2–4 cm while walking: not a push), s; 0: no "
        "bias estimate.",
    )
    recovery_margin_m: float = Field(
        MPC_RECOVERY_MARGIN_M,
        ge=0,
        description="The ZMP's margin inside the soles while the measured CoM resets the "
        "generator's state and for recovery_s after, m.",
    )
    recovery_s: float = Field(
        1.0, ge=0, description="How long the recovery margin holds after the last reset, s."
    )
    window_s: float = Field(
        0.8,
        ge=0,
        description="Footprints planted closer than this in time never change (the swing "
        "foot's target; only the capture step retargets it, after a push); those after it are "
        "replanned every period from the step decision, s.",
    )
    capture_step: CaptureStepConfig = Field(
        default_factory=CaptureStepConfig,
        description="The next footprint beyond window_s moves by a share of the measured DCM "
        "error (:mod:`.capture`): the footstep adaptation a pushed robot steps out with.",
    )
    start_delay_s: float = Field(
        0.8,
        gt=0,
        description="The first footprint is planted this plus one step period after the first "
        "request (it needs no preview, only a double support to shift the CoM), s.",
    )

    def sampling(self, step_period_s: float, control_period_s: float) -> MpcConfig:
        """The QP's settings for the step period P and the control period dt: T_mpc =
        min(qp.mpc_period_s, dt ⌊P / (n dt)⌋) (n = ``samples_per_step``, at least dt), and
        N = ⌈H / T_mpc⌉ samples for the configured horizon H = N₀ T₀."""
        base = self.qp
        horizon = base.n_samples * base.mpc_period_s
        per_step = step_period_s / self.samples_per_step
        whole = max(1, math.floor(per_step / control_period_s + PERIOD_RATIO_TOL))
        period = min(base.mpc_period_s, whole * control_period_s)
        samples = max(base.n_samples, math.ceil(horizon / period - PERIOD_RATIO_TOL))
        return base.model_copy(
            update={
                "control_period_s": control_period_s,
                "mpc_period_s": period,
                "n_samples": samples,
            }
        )


class WalkingConfig(BaseModel):
    """The walking's parameters (paper Sec. III-C; DESIGN.md §8): the steps, then each
    generator's own (``preview``, ``mpc``); the scenario's ``slave.pattern_generator`` says
    which generator runs."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    step_period_s: float = Field(0.8, gt=0, description="P, one step, s (the paper's 0.8 s).")
    double_support_ratio: float = Field(
        0.2, gt=0, lt=1, description="D / P, the share of a step both feet are down."
    )
    step_height_m: float = Field(
        0.05,
        gt=0,
        description="h₀, the swing foot's peak height at single supports of "
        "step_height_single_support_s or longer (the paper's 0.8 s steps), m.",
    )
    step_height_single_support_s: float = Field(
        0.64,
        gt=0,
        description="S₀, the single support (the paper's: 0.8 s × 0.8) below which the swing "
        "foot's peak height shrinks as S²: h = h₀ min(1, (S / S₀)²) (:attr:`swing_height_m`), "
        "which holds its peak vertical acceleration (∝ h / S²) at the paper's, s.",
    )
    min_step_height_m: float = Field(
        0.01,
        gt=0,
        description="The swing foot's peak height never goes below this (floor clearance), m.",
    )
    queue_length: int = Field(4, ge=1, description="Footprints the generator is given ahead.")
    limits: StepLimits = Field(default_factory=StepLimits)
    plan_hand_lean: bool = Field(
        True,
        description="The generator plans the stabilizer's lean against the hands' measured "
        "wrenches (:attr:`.stabilizer.BalanceStabilizer.plan_lean_m`, held over the horizon: "
        "Harada et al. 2007) instead of the stabilizer adding it to the plan's CoM, so that "
        "the plan is the CoM the robot is to have.",
    )
    preview: PreviewConfig = Field(
        default_factory=PreviewConfig, description="The planner mode's generator."
    )
    mpc: MpcGeneratorConfig = Field(
        default_factory=MpcGeneratorConfig, description="The online generator."
    )

    @property
    def single_support_s(self) -> float:
        """S = (1 − D / P) P, s."""
        return (1.0 - self.double_support_ratio) * self.step_period_s

    @property
    def swing_height_m(self) -> float:
        """The swing foot's peak height h = max(h_min, h₀ min(1, (S / S₀)²)), m
        (``step_height_single_support_s``)."""
        scale = min(1.0, (self.single_support_s / self.step_height_single_support_s) ** 2)
        return max(self.min_step_height_m, self.step_height_m * scale)
