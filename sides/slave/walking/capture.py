"""Footstep adaptation of the online generator from the measured divergent component of motion.

With its footprints fixed, the MPC (:mod:`.mpc`) cannot step out of a sideways push: the ZMP
is bounded by the planned soles, and a pushed state whose divergent component lies beyond
them is not capturable. The next footprint that is not frozen yet (``mpc.window_s``) is moved
instead, by the measured error of the divergent component of motion (DCM), the capture point
of the linear inverted pendulum (Pratt et al., "Capture point: a step toward humanoid push
recovery", Humanoids 2006; Englsberger et al., "Three-dimensional bipedal walking control
based on divergent component of motion", IEEE T-RO 2015):

    ξ = c + ċ / ω,      ω = √(g / z_c),      ξ̇ = ω (ξ − p) .

For the plan's ZMP p, an error e = ξ_measured − ξ_plan obeys ė = ω e: the robot's DCM stays
off the plan's by e (and more), and a footprint that keeps the plan's DCM-to-foot offset
must move by e e^{ω Δt} (Δt to its touchdown; Englsberger 2015, Sec. IV). That factor
(~30 for the next unfrozen step, 1 s ahead) assumes the ZMP follows the plan; the stiff
whole-body tracking of the real robot pulls the CoM back toward the plan, so the step is
moved by a measured share κ of the error instead (:class:`CaptureStepConfig`). The error is
taken in the feet's frame (forward, lateral: the heading ψ), less the slow bias of the
measured CoM from the plan's (the multibody CoM trails the cart-table's while walking: not a
push), beyond a dead zone δ that the unpushed walk does not leave:

    d = R(ψ)ᵀ (e − b),     Δf = κ ∘ sign(d) max(|d| − δ, 0)        (forward, lateral) .

The online generator (:class:`.mpc_generator.MpcGenerator`) adds Δf to the next unfrozen step
(in the previous footprint's frame) before :func:`.footsteps.clip_step` applies the step
limits, so the lateral spacing stays in [min_width, max_width] on the foot's own side (the
feet never cross); the steps after it follow the moved footprint (they are planned from it).
At mid single support the next unfrozen touchdown is a whole step away (1.1 s with 0.8 s
steps and the 0.8 s frozen window), so the footprint the swing foot is flying to, frozen,
is retargeted too: toward its nominal place plus Δf (clipped likewise), at a bounded speed v
(:attr:`CaptureStepConfig.swing_retarget_m_s`), so that the minimum-jerk swing
(:func:`.swing.swing_pose`), which interpolates toward it, moves by at most v dt per period
instead of jumping. For a sideways push away from the swing foot (the swing foot on the far
side) that brings it in to the narrowest spacing, under the pushed CoM (the
swing foot moves at most v · (the rest of its swing), so the retarget is partial).

Why this rule rather than footprints as QP variables (Herdt et al., "Online walking motion
generation with automatic footstep placement", Adv. Robotics 2010): the next footprint the
QP could move is, at mid single support, a whole step beyond the frozen window, so the swing
target would have to be retargeted outside the QP either way; the rule leaves the QP's shape
(DAQP's fixed sparsity, :mod:`.mpc`) and its 0.1 ms solves untouched; and the pushed robot
is far from the cart-table model (its waist rolls 8–15° about the support sole's edge, its
feet slip 5–10 cm), so what the footprints gain is measured in MuJoCo, not predicted.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike
from pydantic import BaseModel, ConfigDict, Field

from sides.slave.walking.footsteps import in_heading_frame
from sides.slave.walking.preview import XY_DIM, FloatArray, _finite_array
from sides.slave.walking.stabilizer import check_positive


class CaptureStepConfig(BaseModel):
    """The online generator's footstep adaptation (module docstring)."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    lateral_gain: float = Field(
        1.0,
        ge=0,
        description="κ_l, the share of the lateral DCM error (beyond the dead zone) the next "
        "footprints are moved by; 0 (with forward_gain 0): the footprints are never adapted. "
        "Why 1, and the sideways pushes it survives: "
        "docs/walking-experiments.md#the-capture-steps-settings.",
    )
    forward_gain: float = Field(
        0.0,
        ge=0,
        description="κ_f, the same along the heading. 0: forward, the measured CoM resets the "
        "MPC's state instead (mpc.feedback_dead_zone_m), which survives larger forward pushes "
        "than moving the footprints (docs/walking-experiments.md#the-capture-steps-settings).",
    )
    dead_zone_m: float = Field(
        0.10,
        ge=0,
        description="δ, the DCM error (less its bias) below which no footprint moves, m: above "
        "the sideways error of the unpushed walk and of a forward push (which, moving a "
        "footprint, would also hold the forward feedback: feedback_hold_s), and above the "
        "rebound after a push toward the swing foot, which a smaller δ over-steps "
        "(docs/walking-experiments.md#the-capture-steps-settings).",
    )
    feedback_hold_s: float = Field(
        1.0,
        ge=0,
        description="While the capture step moves a footprint sideways, and this long after, "
        "the measured CoM does not reset the MPC's state (along the heading either), s. "
        "After a sideways push the feet slip and roll and the CoM estimate, which takes the "
        "loaded foot on its footprint, jumps by as much forward: resetting the plan to it "
        "chased a phantom (docs/walking-experiments.md#the-capture-steps-settings).",
    )
    swing_retarget_m_s: float = Field(
        0.3,
        ge=0,
        description="The footprint the swing foot is flying to (frozen) moves toward its "
        "nominal place plus the capture step, within the step limits, at most this fast, "
        "m/s (the swing trajectory follows it: no jump); 0: the swing target never moves. "
        "Why 0.3 m/s: docs/walking-experiments.md#the-capture-steps-settings.",
    )

    @property
    def enabled(self) -> bool:
        """True if a footprint may move (a gain is positive)."""
        return self.lateral_gain > 0.0 or self.forward_gain > 0.0


def divergent_component(com_xy: ArrayLike, com_vel_xy: ArrayLike, omega_1_s: float) -> FloatArray:
    """ξ = c + ċ / ω (2,) [m] of the CoM ``com_xy`` [m] and velocity ``com_vel_xy`` [m/s]
    for the pendulum's ω [1/s] (Englsberger 2015, eq. 5)."""
    check_positive(omega_1_s, "omega_1_s")
    com = _finite_array(com_xy, (XY_DIM,), "com_xy")
    vel = _finite_array(com_vel_xy, (XY_DIM,), "com_vel_xy")
    return com + vel / omega_1_s


def capture_step_offset(
    dcm_error_xy_m: ArrayLike,
    heading_rad: float,
    config: CaptureStepConfig,
) -> FloatArray:
    """Δf (forward, lateral) [m] in the heading frame for the DCM error e − b (2, world) [m]:
    κ ∘ sign(d) max(|d| − δ, 0), d = R(ψ)ᵀ (e − b) (module docstring)."""
    error = _finite_array(dcm_error_xy_m, (XY_DIM,), "dcm_error_xy_m")
    if not math.isfinite(heading_rad):
        raise ValueError(f"heading_rad must be finite, got {heading_rad!r}")
    deviation = in_heading_frame(error, heading_rad)
    beyond = np.sign(deviation) * np.maximum(np.abs(deviation) - config.dead_zone_m, 0.0)
    return np.array([config.forward_gain, config.lateral_gain]) * beyond
